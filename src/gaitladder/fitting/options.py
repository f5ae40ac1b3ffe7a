"""Fit options: the method and weighting names, FitOptions, and the swept default moment weights."""
from __future__ import annotations

from dataclasses import dataclass

from gaitladder.model.description import ModelDescription

METHODS = ("collocation", "shooting")
WEIGHTINGS = ("uniform", "progressive")
MAX_INTERVALS = 240
"""Finest mesh the automatic refinement goes to (intervals over the window)."""
RESIM_TOLERANCE_DEG = 0.1
"""Largest allowed angle deviation (deg) between the optimiser's trajectory and its re-simulation."""
DEFAULT_MOMENT_WEIGHTS = {"model1": 1.0e6, "model2": 1.0, "model3": 1.0, "model4": 1.0, "model5": 1.0}
"""Per-model moment weights used by ``reproduce`` and ``fit`` on Winter's reference (from
``benchmarks/moment_weight_sweep.py``)."""
WINTER_ONLY_MOMENT_WEIGHTS = ("model1",)
"""Models whose swept weight holds the moments at Winter's mean and so applies to Winter's reference only.

Model 1's 1e6 holds its hip moment at Winter's, because the paper found that Winter's mean hip
moment is the one Model 1's kinematics need (it keeps the HAT vertical). A subject's hip moment
(inverse dynamics of the lab's segments, or the model's own of a non-vertical trunk) is not
what the model's kinematics need, so held at it Model 1 does not track (12 deg RMS on a lab
trial); on any other reference these models take the ordinary weight, 1.0."""


@dataclass(frozen=True, kw_only=True)
class FitOptions:
    """Options of a tracking fit (see :mod:`gaitladder.fitting` for the cost).

    Attributes
    ----------
    method : {"collocation", "shooting"}
    seed : int
        Seed of the multi-start perturbations.
    starts : int
        Trial points of the global stage (>= 1): trial 1 is the unperturbed initial
        guess, the others seeded perturbations of its moment nodes; each is scored
        by a forward simulation with the solver's own cost.
    refine : int
        How many of the best trial points the local solver starts from.
    n_nodes : int
        Moment nodes per joint (the paper: 21).
    n_intervals : int
        Mesh intervals over the whole window (split between phases by duration).
    moment_weight : float or None
        Weight of the pull towards the reference moments (dimensionless); None:
        the model's swept default (:func:`default_moment_weight`), recorded in
        the result's options.
    hyperextension_weight : float
        Weight of the knee-hyperextension penalty (dimensionless, per (0.5 deg)^2).
    weighting : {"uniform", "progressive"}
    tol : float
        IPOPT tolerance of the final solve.
    max_iter : int
    perturbation : float
        Size of the multi-start perturbation, as a fraction of each quantity's scale.
    refine_mesh : bool
        Double the mesh and solve again while the re-simulation deviates more than
        ``RESIM_TOLERANCE_DEG`` (up to ``MAX_INTERVALS``).
    track_stance_foot : bool
        Whether the stance foot angle is a tracking target. Off by default: the
        foot is held flat in foot flat while Winter's joint angles put it at
        about -5 deg there (see docs/reference.md), so tracking it would only reward an
        early heel rise; its RMS is still reported.
    """

    method: str = "collocation"
    seed: int = 0
    starts: int = 16
    refine: int = 1
    n_nodes: int = 21
    n_intervals: int = 60
    moment_weight: float | None = None
    hyperextension_weight: float = 100.0
    weighting: str = "uniform"
    tol: float = 1e-8
    max_iter: int = 3000
    perturbation: float = 0.05
    track_stance_foot: bool = False
    refine_mesh: bool = True

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"unknown method {self.method!r}; choose collocation (default) or shooting")
        if self.weighting not in WEIGHTINGS:
            raise ValueError(f"unknown weighting {self.weighting!r}; choose uniform or progressive")
        if not (isinstance(self.starts, int) and self.starts >= 1):
            raise ValueError(f"starts must be an integer >= 1, got {self.starts!r}")
        if not (isinstance(self.refine, int) and 1 <= self.refine):
            raise ValueError(f"refine must be an integer >= 1, got {self.refine!r}")
        if not (isinstance(self.n_nodes, int) and self.n_nodes >= 4):
            raise ValueError(f"n_nodes must be an integer >= 4, got {self.n_nodes!r}")
        if (self.moment_weight is not None and self.moment_weight < 0) or self.hyperextension_weight < 0:
            raise ValueError("weights must be >= 0")


INVERSE_DYNAMICS_MOMENT_WEIGHT = 0.0
"""Default moment weight on a subject's reference whose moments are the model's own inverse dynamics.

A gait trial without joint moments (a recording without force plates, or a table without moment
columns; a C3D trial with plates has the lab's own inverse dynamics,
:mod:`gaitladder.reference.trial.moments`, and takes the ordinary weight 1.0) has as reference moments
the model's inverse dynamics of the reference kinematics with the stance foot flat for the whole window
(:func:`gaitladder.reference.gait_table.model_reference`). They add nothing the angle tracking does not
already ask for, and after heel rise they are the moments of the wrong contact: on the s2mLab trial
without its moments (4 starts) Model 4 tracked its worst segment to 3.25 deg RMS with weight 1.0 and to
0.00 deg with 0; Model 2 to 2.03 and 0.38 deg."""


def default_moment_weight(model: ModelDescription, reference=None) -> float:
    """The moment weight chosen for a paper model by the sweep; 1.0 for a user's own description.

    Parameters
    ----------
    model : ModelDescription
    reference : ModelReference, optional
        The reference of the fit; when it is not Winter's 1991 table, a model of
        :data:`WINTER_ONLY_MOMENT_WEIGHTS` takes the ordinary weight 1.0, and every model
        takes :data:`INVERSE_DYNAMICS_MOMENT_WEIGHT` when the reference's moments are the
        model's own inverse dynamics (none measured). None: Winter's.
    """
    if reference is not None and not reference.is_winter:
        if getattr(reference, "moments_source", "table") == "inverse dynamics" and reference.header is not None:
            return INVERSE_DYNAMICS_MOMENT_WEIGHT
        if model.name in WINTER_ONLY_MOMENT_WEIGHTS:
            return 1.0
    return DEFAULT_MOMENT_WEIGHTS.get(model.name, 1.0)
