"""FitResult (a fitted model and its checks) and the re-simulation that makes one from a solution."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gaitladder.dynamics.actuation import MomentSchedule, node_times
from gaitladder.fitting.checks import failure_message, fit_checks
from gaitladder.fitting.cost import tracking_metrics
from gaitladder.fitting.options import RESIM_TOLERANCE_DEG, FitOptions
from gaitladder.model.description import ModelDescription
from gaitladder.reference.gait_table import ModelReference
from gaitladder.fitting.resimulation import resimulate
from gaitladder.simulation.simulator import InitialState, SimulationResult
from gaitladder.simulation.warnings import SimWarning


def fit_warning(code: str, text: str, *, time_s: float = float("nan"), value: float | None = None) -> SimWarning:
    """A fit's own warning as a ``SimWarning`` (``code``, ``time_s`` s, ``text``, ``value``)."""
    return SimWarning(code, time_s, text, value)


@dataclass(frozen=True)
class FitResult:
    """A fitted model and its checks.

    Attributes
    ----------
    model : ModelDescription
    reference : ModelReference
    options : FitOptions
    initial : InitialState
        Fitted initial angles (rad) and velocities (rad/s).
    moments : MomentSchedule
        Fitted moment nodes (N*m).
    simulation : SimulationResult
        The plain simulator's run of ``initial`` and ``moments`` (all metrics are computed on it).
    optimiser_t_s : ndarray, shape (P,)
        Mesh times of the optimiser's trajectory, s.
    optimiser_angles_rad : ndarray, shape (P, S)
        The optimiser's segment angles at the mesh times.
    angle_rms_deg, velocity_rms_dps : dict of str to float
        RMS error of each segment's angle (deg) / angular velocity (deg/s) against the reference.
    moment_rms_nm : dict of str to float
        RMS difference of each joint moment from the reference (Winter's) moment, N*m.
    grf_rms_bw_pct : dict of str to float
        RMS error of the GRF components ``x`` and ``y`` against the reference, % body weight.
    cost : float
        The optimiser's cost (dimensionless).
    status : str
        IPOPT's return status string of the final solve (as in ``fit.json``'s ``solver_status``).
    success : bool
        Whether every check of a success passed (``checks``): the final solve converged (the same rule for every
        method), the re-simulation reproduces the fit within ``RESIM_TOLERANCE_DEG``, the vertical GRF is
        unilateral, the friction bounded, the COP inside the held-flat foot, the heel above the ground and the
        tracking within ``TRACKING_BOUND_DEG`` (:mod:`gaitladder.fitting.checks`).
    message : str
        One line saying what happened (converged, or why not).
    iterations : int
        IPOPT iterations summed over all solves (the foot-flat stage included).
    wall_time_s : float
    resim_max_deviation_deg : float
        Largest angle difference (deg) between the optimiser's trajectory and the re-simulation.
    switch_time_s : float or None
        The optimiser's first switch (heel-rise) time, s.
    heel_rise_time_s : float or None
        The re-simulation's heel-rise event time, s.
    start_costs : tuple of float
        Cost of each trial point of the global stage (forward simulation; inf where it failed).
    phase_held : str or None
        The phase held throughout, when the fit was asked to hold one.
    warnings : tuple of str
        The re-simulation's warnings and the fit's own, as text (``fit.json``'s ``warnings``).
    switch_times_s : tuple of float
        The optimiser's switch times, one per phase transition, s.
    warning_details : tuple
        The same warnings as structured objects (``SimWarning``: code, time, text, value);
        ``str()`` of each is the entry of ``warnings``.
    checks : tuple of FitCheck
        Every check of a success, passed or not (:func:`gaitladder.fitting.checks.fit_checks`).
    resimulation : str
        How the fit was re-simulated (single or multiple shooting, and why), one line.
    resim_segment_starts_s : tuple of float
        Start of each re-simulation segment, s (``(0.0,)``: single shooting).
    growth_rate_per_s : float
        The open-loop growth rate of the dynamics along the fit, 1/s (NaN when single shooting sufficed).
    single_shooting_deviation_deg : float
        The single-shooting re-simulation's deviation, deg (equal to ``resim_max_deviation_deg`` when used).
    resim_segment_states : tuple of (float, str, InitialState)
        Each re-simulation segment's start time (s), phase and state: what re-runs ``simulation``.
    """

    model: ModelDescription
    reference: ModelReference
    options: FitOptions
    initial: InitialState
    moments: MomentSchedule
    simulation: SimulationResult
    optimiser_t_s: np.ndarray
    optimiser_angles_rad: np.ndarray
    angle_rms_deg: dict
    velocity_rms_dps: dict
    moment_rms_nm: dict
    grf_rms_bw_pct: dict
    cost: float
    status: str
    success: bool
    iterations: int
    wall_time_s: float
    resim_max_deviation_deg: float
    switch_time_s: float | None
    heel_rise_time_s: float | None
    start_costs: tuple
    phase_held: str | None
    warnings: tuple = field(default_factory=tuple)
    message: str = ""
    switch_times_s: tuple = field(default_factory=tuple)
    warning_details: tuple = field(default_factory=tuple)
    checks: tuple = field(default_factory=tuple)
    resimulation: str = ""
    resim_segment_starts_s: tuple = (0.0,)
    growth_rate_per_s: float = float("nan")
    single_shooting_deviation_deg: float = float("nan")
    resim_segment_states: tuple = ()

    @property
    def failed_checks(self) -> tuple:
        """The names of the checks that failed."""
        return tuple(c.name for c in self.checks if not c.passed)


@dataclass(frozen=True)
class Solution:
    """What a transcription hands to the driver: the fitted variables and the optimiser's trajectory.

    ``t_s`` (P,) s and ``angles_rad`` (P, S) rad: the optimiser's trajectory; ``nodes_nm`` (K, m) N*m;
    ``switch_times_s`` s, one per transition; ``guess``: the solution as a :class:`Guess`, to start a finer mesh
    from.
    """

    initial: InitialState
    nodes_nm: np.ndarray
    t_s: np.ndarray
    angles_rad: np.ndarray
    switch_times_s: tuple
    cost: float
    status: str
    success: bool
    iterations: int
    start_costs: tuple
    guess: object = None


WARNING_CHECKS = {"negative_vertical_grf": "unilateral_grf", "cop_outside_foot": "cop_in_foot"}
"""The re-simulation's warning codes that a check of a success tests with a tolerance of its own."""


def finish(model, reference, opts, sol: Solution, wall_s: float, phase_held: str | None, *,
           tracked: bool = True) -> FitResult:
    """Re-simulate ``sol`` with the plain simulator, measure it and run every check of a success.

    The re-simulation is single shooting, else multiple shooting from the fit's own states
    (:func:`gaitladder.fitting.resimulation.resimulate`); the metrics are computed on it. ``tracked``: False for a
    prediction (nothing tracked: no tracking bound). A fit is a success only when every check of
    :func:`gaitladder.fitting.checks.fit_checks` passes.
    """
    moments = MomentSchedule(joints=model.moment_joints, times_s=node_times(reference.duration_s, opts.n_nodes),
                             nodes_nm=sol.nodes_nm)
    if sol.guess is None:  # rates by differences of the angles start segments off the fit (1 deg on a compass)
        raise ValueError("finish needs the solution's own trajectory (Solution.guess: angles and rates at its points)")
    guess = sol.guess
    resim = resimulate(model, moments=moments, guess=guess, duration_s=reference.duration_s, phase_held=phase_held,
                       tolerance_deg=RESIM_TOLERANCE_DEG)
    sim = resim.simulation
    warnings = list(sim.warnings)
    sim_ok = bool(resim.failed is None and sim.success and sim.t_s.size >= 2
                  and abs(float(sim.t_s[-1]) - reference.duration_s) < 1e-9)
    deviation = resim.deviation_deg if sim_ok else float("inf")
    if not sim_ok:
        warnings.append(fit_warning("resimulation_failed", "the re-simulation of the fitted variables failed: "
                                    f"{resim.failed or getattr(sim, 'message', 'it stopped early')}"))
    elif resim.mode != "single shooting":
        warnings.append(fit_warning("multiple_shooting", f"re-simulated by {resim.describe()}",
                                    value=resim.growth_rate_per_s))
    if sim_ok and deviation > RESIM_TOLERANCE_DEG:
        warnings.append(fit_warning(
            "resimulation_deviates", f"re-simulation deviates from the optimiser's trajectory by {deviation:.3f} deg "
            f"(> {RESIM_TOLERANCE_DEG} deg; {resim.describe()}): refine the mesh (n_intervals)", time_s=resim.at_s,
            value=deviation))
    if not sol.success:
        warnings.append(fit_warning("not_converged", f"the optimiser did not converge: {sol.status}"))
    metrics = tracking_metrics(sim, reference) if sim_ok else _nan_metrics(model)
    checks = fit_checks(model=model, options=opts, converged=sol.success, status=sol.status, resim=resim,
                        angle_rms_deg=metrics["angle_rms_deg"], tracked=tracked)
    # A physical warning within its check's tolerance (the GRF a hair below zero, the COP a fraction of a mm past
    # the MTP between the optimiser's points) is not news: only those whose check failed are said.
    passed = {c.name for c in checks if c.passed}
    warnings = [w for w in warnings if WARNING_CHECKS.get(w.code) not in passed]
    failed = failure_message(checks)
    success = failed is None
    message = f"converged ({sol.status}); every check passed" if success else f"not a success: {failed}"
    return FitResult(
        model=model, reference=reference, options=opts, initial=sol.initial, moments=moments, simulation=sim,
        optimiser_t_s=sol.t_s, optimiser_angles_rad=sol.angles_rad, cost=sol.cost, status=sol.status,
        success=success, message=message, iterations=sol.iterations, wall_time_s=wall_s,
        resim_max_deviation_deg=deviation, switch_time_s=sol.switch_times_s[0] if sol.switch_times_s else None,
        switch_times_s=tuple(sol.switch_times_s), heel_rise_time_s=sim.heel_rise_time_s(),
        start_costs=sol.start_costs, phase_held=phase_held, warnings=tuple(str(w) for w in warnings),
        warning_details=tuple(warnings), checks=checks, resimulation=resim.describe(),
        resim_segment_starts_s=resim.segment_starts_s, growth_rate_per_s=resim.growth_rate_per_s,
        single_shooting_deviation_deg=resim.single_shooting_deviation_deg,
        resim_segment_states=resim.segment_states, **metrics)


def _nan_metrics(model) -> dict:
    nan = float("nan")
    return {"angle_rms_deg": {s: nan for s in model.segment_names},
            "velocity_rms_dps": {s: nan for s in model.segment_names},
            "moment_rms_nm": {j: nan for j in model.moment_joints}, "grf_rms_bw_pct": {"x": nan, "y": nan}}
