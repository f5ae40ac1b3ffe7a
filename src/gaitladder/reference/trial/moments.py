"""A trial's sagittal joint moments from its markers and plates: Winter's bottom-up inverse dynamics of each leg, in Winter's signs.

The gait lab's computation (Winter 2009, *Biomechanics and Motor Control of Human Movement*,
4th ed., ch. 5): each leg is a foot -> shank -> thigh link-segment chain whose joints are the
trial's own joint centres (:mod:`gaitladder.reference.trial.joint_centres`, projected on the
sagittal plane; the foot from the ankle centre to the toe marker, Winter's lateral malleolus to
head of metatarsal II), whose masses and moments of inertia are Winter's (Table 4.1) for the
subject's mass and height (:func:`gaitladder.model.anthropometry.winter_anthropometry`), whose
centres of mass lie at Winter's fractions of each frame's joint-to-joint line, and which is
loaded by that foot's own plate GRF at its centre of pressure (zero in swing). The markers
are already low-passed (:mod:`gaitladder.reference.trial.lowpass`); the accelerations are the
second derivatives of cubic splines through the filtered positions and segment angles, so
positions, velocities and accelerations are one consistent curve.
"""
from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from gaitladder.conventions import GRAVITY_MPS2, model_moment_to_winter
from gaitladder.dynamics.leg_chain import SegmentMotion, leg_chain_inverse_dynamics
from gaitladder.model.anthropometry import WINTER_TABLE, winter_anthropometry

#: The leg's segments distal first: (segment, proximal point, distal point, proximal joint).
LEG_SEGMENTS = (("foot", "ankle", "toe", "ankle"), ("shank", "knee", "ankle", "knee"),
                ("thigh", "hip", "knee", "hip"))
#: Each joint's moment column (Winter: + extensor / plantarflexor) and the project joint whose child is the
#: distal segment of that joint, as in a leg that hangs from the hip (:data:`gaitladder.conventions.ANATOMICAL_SIGN`).
MOMENT_COLUMNS = {"ankle": ("ankle_plantarflexor_moment_Nm_per_kg", "swing_ankle"),
                  "knee": ("knee_extensor_moment_Nm_per_kg", "swing_knee"),
                  "hip": ("hip_extensor_moment_Nm_per_kg", "swing_hip")}

NOTE = ("joint moments (hip/knee extensor, ankle plantarflexor, N*m/kg, Winter's signs) of each leg by "
        "bottom-up 2-D Newton-Euler inverse dynamics (Winter 2009, ch. 5): foot (ankle centre -> toe marker), "
        "shank, thigh between the sagittal joint centres; Winter's Table 4.1 masses, centres of mass and radii "
        "of gyration for the subject's mass and height; the foot's own plate GRF at its COP (zero in swing); "
        "accelerations from cubic-spline derivatives of the low-passed markers; empty where that foot is in "
        "stance on no plate. Lab-stored moments are not used")


def _angle(proximal, distal):
    """Unwrapped anticlockwise angle (rad) of the proximal -> distal line, (N, 2) each."""
    v = distal - proximal
    return np.unwrap(np.arctan2(v[:, 1], v[:, 0]))


def leg_moments_nm(*, time_s, points_m, grf_n, cop_m, mass_kg, height_m, gravity_mps2=GRAVITY_MPS2) -> dict:
    """One leg's net joint moments (N*m, Winter's signs) from its sagittal points and its foot's ground load.

    Parameters
    ----------
    time_s : ndarray, shape (N,)
        Sample times, s (increasing).
    points_m : dict of str to ndarray, shape (N, 2)
        ``hip``, ``knee``, ``ankle`` joint centres and the ``toe`` marker, (forward, up) m.
    grf_n : ndarray, shape (N, 2)
        The foot's GRF on the body (forward, up), N; 0 in swing, NaN where unknown.
    cop_m : ndarray, shape (N, 2)
        Its centre of pressure (forward, up), m; NaN is allowed where the GRF is zero or unknown.
    mass_kg, height_m : float
        The subject (Winter's segment parameters are scaled to them).
    gravity_mps2 : float

    Returns
    -------
    dict
        Moment column name (e.g. ``ankle_plantarflexor_moment_Nm_per_kg``) -> (N,) moment in N*m
        (not yet per kg), + extensor / plantarflexor; NaN where the GRF is unknown.
    """
    t = np.asarray(time_s, dtype=float)
    anthro = winter_anthropometry(mass_kg=float(mass_kg), height_m=float(height_m))
    segments = []
    for name, prox, dist, _ in LEG_SEGMENTS:
        p, d = points_m[prox], points_m[dist]
        com = p + WINTER_TABLE[name][1] * (d - p)
        params = anthro.segments[name]
        segments.append(SegmentMotion(
            name=name, mass_kg=params.mass_kg, inertia_kgm2=params.inertia_kgm2, proximal_m=p, com_m=com,
            com_acceleration_mps2=CubicSpline(t, com, axis=0)(t, 2),
            angular_acceleration_rps2=CubicSpline(t, _angle(p, d))(t, 2)))
    grf = np.asarray(grf_n, dtype=float)
    unloaded = np.all(grf == 0.0, axis=1)
    cop_known = np.all(np.isfinite(cop_m), axis=1)
    known = np.all(np.isfinite(grf), axis=1) & (unloaded | cop_known)
    # Where the foot carries no load its COP is undefined and irrelevant: any finite point gives the same moments.
    cop = np.where((unloaded | ~cop_known)[:, None], points_m["ankle"], cop_m)
    result = leg_chain_inverse_dynamics(segments, joints=[j for *_, j in LEG_SEGMENTS],
                                        grf_n=np.where(known[:, None], grf, 0.0), cop_m=cop,
                                        gravity_mps2=gravity_mps2)
    out = {}
    for joint, (column, project_joint) in MOMENT_COLUMNS.items():
        m = model_moment_to_winter(project_joint, result.moment(joint))
        out[column] = np.where(known, m, np.nan)
    return out


__all__ = ["leg_moments_nm", "LEG_SEGMENTS", "MOMENT_COLUMNS", "NOTE"]
