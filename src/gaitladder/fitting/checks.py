"""What makes a fit a success: the checks (convergence, re-simulation, unilateral GRF, friction, COP in the held-flat foot, heel and foot, tracking) and their bounds.

A fit is called a success only when every check passes (:func:`fit_checks`); the failure names every check
that failed, in order. The bounds are stated here once. Each is checked on the re-simulation, sampled every
1 ms, so it also holds between the optimiser's points, where the transcription's constraints do not reach.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from gaitladder.conventions import FRICTION_COEFFICIENT
from gaitladder.fitting.options import RESIM_TOLERANCE_DEG

UNILATERAL_TOLERANCE_BW_PCT = 0.5
"""The vertical GRF may dip this far below zero (% body weight) between the optimiser's points: the fit
holds it >= 0 at every point, and between points the re-simulation's cubic moments may undershoot."""
FRICTION_SLACK_BW_PCT = 2.0
"""How far (% BW) the horizontal GRF may pass the friction cone ``mu F_y`` between the optimiser's points, where
the fit holds it inside: a force, not a ratio, so that a brief unloading (Winter's 2009 markers: F_y 40 -> 12 %
BW within 9 ms, a ratio of 0.865 between two points) is not read as sliding; near lift-off both forces vanish."""
COP_TOLERANCE_M = 2e-3
"""The COP may pass the heel or the MTP of the held-flat foot by this much (m) between the optimiser's
points (a shoe's sole compresses by several mm)."""
TRACKING_BOUND_DEG = 5.0
"""Largest RMS angle error (deg) of any tracked segment (every segment but the stance foot) for a fit to
count as a tracking of its reference: past it the motion is another stride than the one measured. Models
2-5 track the paper's and the lab trials' strides within 2 deg, Model 1 (one rigid leg) within ~4.5 deg."""


@dataclass(frozen=True)
class FitCheck:
    """One check of a fit.

    Attributes
    ----------
    name : str
        ``converged``, ``resimulation``, ``unilateral_grf``, ``friction``, ``cop_in_foot``,
        ``heel_above_ground``, ``foot_upright`` or ``tracking``.
    passed : bool
    value : float
        The measured figure (unit in ``unit``; NaN where it cannot be measured).
    bound : float
        The bound it is held to (same unit).
    unit : str
    text : str
        One line: what was measured against what.
    """

    name: str
    passed: bool
    value: float
    bound: float
    unit: str
    text: str

    def to_dict(self) -> dict:
        return {"name": self.name, "passed": self.passed, "value": self.value, "bound": self.bound,
                "unit": self.unit, "text": self.text}


def tracked_segments(model, options) -> tuple:
    """The tracked segments: every segment but the stance foot (unless the fit tracks it too)."""
    foot = model.foot_contact.segment if model.foot_contact is not None else None
    return tuple(s for s in model.segment_names if options.track_stance_foot or s != foot)


def fit_checks(*, model, options, converged: bool, status: str, resim, angle_rms_deg: dict,
               tracked: bool = True) -> tuple:
    """Every check of a fit, in order; a success needs all of them to pass.

    Parameters
    ----------
    model : ModelDescription
    options : FitOptions
    converged : bool
        Whether the optimiser converged; ``status`` is IPOPT's status.
    resim : Resimulation
    angle_rms_deg : dict of str to float
        Each segment's angle RMS against the reference (deg).
    tracked : bool
        Whether the fit tracks a reference (False for a prediction: no tracking bound).
    """
    sim = resim.simulation
    bw = float(model.total_mass_kg * model.gravity_mps2)
    checks = [FitCheck("converged", bool(converged), float("nan"), float("nan"), "",
                       f"the optimiser {'converged' if converged else 'did not converge'} ({status})")]
    ran = resim.failed is None and sim.success
    checks.append(FitCheck(
        "resimulation", bool(ran and resim.deviation_deg <= RESIM_TOLERANCE_DEG), resim.deviation_deg,
        RESIM_TOLERANCE_DEG, "deg", (f"re-simulation ({resim.describe()})" if ran else
                                     f"the re-simulation failed: {resim.failed or sim.message}")))
    warn = {w.code: w for w in sim.warnings}
    low = warn.get("negative_vertical_grf")
    low_pct = 100.0 * low.value / bw if low is not None and low.value is not None else 0.0
    checks.append(FitCheck(
        "unilateral_grf", low_pct >= -UNILATERAL_TOLERANCE_BW_PCT, low_pct, -UNILATERAL_TOLERANCE_BW_PCT, "% BW",
        "the vertical GRF stays >= 0" if low is None else
        f"the vertical GRF reaches {low_pct:.3g} % BW from t = {low.time_s:.3f} s (the model pulls on the ground)"))
    excess = friction_excess_bw_pct(sim, bw)
    checks.append(FitCheck(
        "friction", excess <= FRICTION_SLACK_BW_PCT, excess, FRICTION_SLACK_BW_PCT, "% BW",
        f"the horizontal GRF stays within the friction cone ({FRICTION_COEFFICIENT:g} F_y)" if excess <= 0 else
        f"the horizontal GRF passes the friction cone ({FRICTION_COEFFICIENT:g} F_y) by up to {excess:.3g} % BW"))
    if model.foot_contact is not None:
        cop = warn.get("cop_outside_foot")
        past_m = float(cop.value) if cop is not None and cop.value is not None else 0.0
        checks.append(FitCheck(
            "cop_in_foot", past_m <= COP_TOLERANCE_M, 1e3 * past_m, 1e3 * COP_TOLERANCE_M, "mm",
            "the COP stays between heel and MTP while the foot is held flat" if cop is None else
            f"the COP leaves the held-flat foot by {1e3 * past_m:.3g} mm from t = {cop.time_s:.3f} s"))
        heel = warn.get("heel_below_ground")
        checks.append(FitCheck("heel_above_ground", heel is None, float(heel.value) if heel else 0.0, 1.0, "mm",
                               "the heel stays above the ground" if heel is None else heel.text))
        foot = warn.get("foot_past_vertical")
        checks.append(FitCheck("foot_upright", foot is None, float(foot.value) if foot else float("nan"), -90.0,
                               "deg", "the stance foot stays above vertical" if foot is None else foot.text))
    if tracked:
        rms = {s: angle_rms_deg.get(s, float("nan")) for s in tracked_segments(model, options)}
        # An unmeasured segment (NaN) is the worst of all: it fails the check, never passes it.
        worst = max(rms, key=lambda s: math.inf if math.isnan(rms[s]) else rms[s])
        value = rms[worst]
        checks.append(FitCheck(
            "tracking", bool(math.isfinite(value) and value <= TRACKING_BOUND_DEG), value, TRACKING_BOUND_DEG, "deg",
            f"worst tracked segment {worst}: angle RMS {value:.3g} deg"))
    return tuple(checks)


def friction_excess_bw_pct(sim, body_weight_n: float) -> float:
    """Largest ``|F_x| - mu max(F_y, 0)`` over the samples, % BW (<= 0: inside the friction cone throughout)."""
    fy, fx = sim.grf_n[:, 1], sim.grf_n[:, 0]
    if fy.size == 0:
        return 0.0
    return float(np.max(np.abs(fx) - FRICTION_COEFFICIENT * np.maximum(fy, 0.0)) / body_weight_n * 100.0)


def failure_message(checks: tuple) -> str | None:
    """Every failed check's line, in order, joined by "; " (None when all passed)."""
    failed = [c for c in checks if not c.passed]
    return None if not failed else "; ".join(c.text for c in failed)
