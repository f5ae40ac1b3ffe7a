"""Sign conventions, units and the map between anatomical joint angles and segment angles: stated once, used everywhere.

Frame and gravity
-----------------
Planar sagittal model. +x is the walking direction, +y is up, gravity is
``GRAVITY_MPS2`` (9.81 m/s^2) acting in -y. Rotations and moments are
anticlockwise-positive (right-hand rule about +z, out of the page when the
subject walks to the right).

Generalised coordinates
-----------------------
Every generalised coordinate is an *absolute segment angle* (rad inside the
code, deg in files): the anticlockwise rotation of the segment from its pose in
upright standing (all segments vertical, foot flat). So with the HAT vertical a
thigh's angle equals hip flexion, a flat foot has angle 0, and a heel that rises
about the metatarsal head gives the stance foot a *negative* angle.

Points of a segment are given in its *local frame*: coordinates in the standing
pose relative to the segment's own inboard joint (the joint nearer the stance
contact). In the world a point is ``joint + R(angle) @ local``.

Joint moments
-------------
A joint moment (N*m) acts anticlockwise-positive on the *child* segment (the
segment further from the stance contact in the model tree) and equal and
opposite on the parent.

Contact forces
--------------
A contact pins a landmark's world position (rows ``Phi(q)`` of its x and y)
and enters the equations as ``M q'' + Phi_q^T lambda = f``. The force (N) of
the ground *on the body* at the contact is ``-lambda`` for its rows
(:func:`contact_force_from_multiplier`); the ground reaction force (GRF) is
always this force of the ground on the body.

Winter's clinical conventions
-----------------------------
Winter reports hip/knee flexion and ankle dorsiflexion (deg) and extensor /
plantarflexor moments (N*m/kg, + extensor / plantarflexor). Every Winter moment
is positive in the direction that *decreases* its angle. For a joint whose
relative angle ``angle(child) - angle(parent)`` equals ``s`` times Winter's
angle (``s`` = +1 or -1, :data:`ANATOMICAL_SIGN`), the project moment is
``-s`` times Winter's moment times body mass.
"""
from __future__ import annotations

import math

GRAVITY_MPS2 = 9.81
"""Magnitude of gravitational acceleration (m/s^2), acting in -y."""

DEG_PER_RAD = 180.0 / math.pi

FRICTION_COEFFICIENT = 0.8
"""Coulomb bound |F_x| <= mu F_y of the ground reaction force at every contact (dimensionless): a shoe on a lab
floor (0.6-1.0). Every fit holds it, and a fit's checks test it."""

#: Segment names used by every model and output.
SEGMENT_NAMES = (
    "stance_leg", "stance_foot", "stance_shank", "stance_thigh", "hat",
    "swing_thigh", "swing_shank", "swing_foot",
)
#: Joint names used by every model and output.
JOINT_NAMES = (
    "stance_ankle", "stance_knee", "stance_hip", "swing_hip", "swing_knee", "swing_ankle",
)

#: For each joint: (Winter angle it measures, s) with
#: ``angle(child) - angle(parent) = s * winter_angle``.
ANATOMICAL_SIGN = {
    "stance_ankle": ("ankle_dorsiflexion", -1.0),  # child shank, parent foot
    "stance_knee": ("knee_flexion", +1.0),         # child thigh, parent shank
    "stance_hip": ("hip_flexion", -1.0),           # child HAT, parent thigh/leg
    "swing_hip": ("hip_flexion", +1.0),            # child swing thigh, parent HAT
    "swing_knee": ("knee_flexion", -1.0),          # child swing shank, parent thigh
    "swing_ankle": ("ankle_dorsiflexion", +1.0),   # child swing foot, parent shank
}


def winter_moment_to_model(joint: str, winter_moment_nm: float) -> float:
    """Convert a Winter moment (N*m, + extensor/plantarflexor) to the project convention (N*m on the child)."""
    return -ANATOMICAL_SIGN[joint][1] * winter_moment_nm


def model_moment_to_winter(joint: str, model_moment_nm: float) -> float:
    """Convert a project moment (N*m, anticlockwise on the child) to Winter's (+ extensor/plantarflexor)."""
    return -ANATOMICAL_SIGN[joint][1] * model_moment_nm


def segment_angles_from_joint_angles(hip_flexion, knee_flexion, ankle_dorsiflexion, hat=0.0):
    """Segment angles of one leg from its joint angles (any consistent angle unit, arrays broadcast).

    With the HAT at angle ``hat``: thigh = hat + hip flexion; shank = thigh -
    knee flexion; foot = shank + ankle dorsiflexion. Holds for the stance and the
    swing leg alike, since these are rotations of rigid bodies.

    Returns
    -------
    dict with keys ``thigh``, ``shank``, ``foot``.
    """
    thigh = hat + hip_flexion
    shank = thigh - knee_flexion
    foot = shank + ankle_dorsiflexion
    return {"thigh": thigh, "shank": shank, "foot": foot}


def joint_angles_from_segment_angles(hat, thigh, shank, foot=None):
    """Inverse of :func:`segment_angles_from_joint_angles`: hip/knee flexion and ankle dorsiflexion."""
    out = {"hip_flexion": thigh - hat, "knee_flexion": thigh - shank}
    if foot is not None:
        out["ankle_dorsiflexion"] = foot - shank
    return out


def contact_force_from_multiplier(multiplier_n):
    """The ground's force on the body (N) of a contact row from its multiplier in ``M q'' + Phi_q^T lambda = f``."""
    return -multiplier_n
