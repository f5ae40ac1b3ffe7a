"""Physical-plausibility warnings of a simulation: negative vertical GRF, COP off the foot, heel through the ground, foot past vertical."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitladder.conventions import DEG_PER_RAD
from gaitladder.simulation.events import ground_height_m

HEEL_DEPTH_TOLERANCE_M = 1e-3
"""The heel counts as below the ground once it is more than 1 mm under it.

After heel rise the foot starts flat and at rest (angle exactly 0), so an
ankle moment that keeps the heel *on* the ground lets the foot angle wander by
integration noise around zero (e.g. +3.6e-4 deg, a 1 um dip of the heel 0.2 m
behind the MTP, in the paper's Model 5 fit). 1 mm is far above that noise and
below what matters physically (a shoe's sole compresses by several mm).
"""

COP_TOLERANCE_M = 1e-6
"""The COP counts as off the held-flat foot once it is 1 um past the heel or the MTP (numerical slack only)."""

CODES = {
    "negative_vertical_grf": "value: most negative vertical GRF, N",
    "cop_outside_foot": "value: largest distance of the COP outside heel..MTP, m",
    "heel_below_ground": "value: greatest depth of the heel below the ground, mm",
    "foot_past_vertical": "value: most negative stance foot angle, deg",
}
"""Warning code -> what its ``value`` is (and its unit)."""


@dataclass(frozen=True)
class SimWarning:
    """One physical warning: ``str(w)`` is the line printed by the CLI and stored in summary/fit files.

    Attributes
    ----------
    code : str
        One of :data:`CODES`.
    time_s : float
        First time the condition holds, s.
    text : str
        The human-readable line.
    value : float or None
        The worst value of the condition; its unit is given in :data:`CODES`.
    """

    code: str
    time_s: float
    text: str
    value: float | None = None

    def __str__(self) -> str:
        return self.text


def physical_warnings(model, t, grf, cop, on_ground, foot_locked, angles, heel_y_m) -> tuple[SimWarning, ...]:
    """The warnings of one sampled simulation.

    Parameters
    ----------
    model : ModelDescription
    t : (N,) s
    grf : (N, 2) N
    cop : (N,) m (NaN where undefined)
    on_ground : (N,) bool
        Whether the body touches the ground (a pinned root or a phase with contacts): the GRF check applies.
    foot_locked : (N,) bool
        Whether the stance foot (``foot_contact.segment``) is locked at each sample.
    angles : (N, S) rad, every segment
    heel_y_m : (N,) m or None
        World height of the stance heel (``foot_contact.heel_m``); None without a foot contact.
    """
    out = []
    neg = np.flatnonzero(np.asarray(on_ground, dtype=bool) & (grf[:, 1] < 0))
    if neg.size:
        out.append(SimWarning("negative_vertical_grf", float(t[neg[0]]),
                              f"vertical GRF is negative from t = {t[neg[0]]:.3f} s: the foot would lift off",
                              float(np.min(grf[:, 1]))))
    fc = model.foot_contact
    if fc is None:
        return tuple(out)
    locked = np.asarray(foot_locked, dtype=bool)
    out += _cop_warning(model, t, cop, locked)
    depth_m = ground_height_m(model) - heel_y_m
    below = np.flatnonzero(~locked & (depth_m > HEEL_DEPTH_TOLERANCE_M))
    if below.size:
        worst_mm = float(np.max(depth_m[~locked]) * 1e3)
        # Free about the MTP the model has no heel contact to stop the foot, so the result is unphysical.
        out.append(SimWarning("heel_below_ground", float(t[below[0]]),
                              f"the heel goes below the ground (up to {worst_mm:.1f} mm) from t = {t[below[0]]:.3f} s: "
                              "the model has no heel contact after heel rise", worst_mm))
    foot = angles[:, model.segment_names.index(fc.segment)]
    turned = np.flatnonzero(~locked & (foot < -np.pi / 2))
    if turned.size:
        out.append(SimWarning("foot_past_vertical", float(t[turned[0]]),
                              f"the stance foot turns past vertical (angle < -90 deg) from t = {t[turned[0]]:.3f} s",
                              float(np.min(foot[~locked]) * DEG_PER_RAD)))
    return tuple(out)


def _cop_warning(model, t, cop, locked):
    fc = model.foot_contact
    ox = model.root_origin_m[0]
    heel_x, mtp_x = ox + fc.heel_m[0], ox + fc.mtp_m[0]
    with np.errstate(invalid="ignore"):
        past = np.fmax(heel_x - cop, cop - mtp_x)
    bad = np.flatnonzero(locked & (past > COP_TOLERANCE_M))
    if not bad.size:
        return []
    return [SimWarning("cop_outside_foot", float(t[bad[0]]),
                       f"COP leaves the foot (heel..MTP) while it is held flat, first at t = {t[bad[0]]:.3f} s",
                       float(np.nanmax(past[locked])))]
