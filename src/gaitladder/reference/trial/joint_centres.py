"""Joint centres from markers by published methods: hip by Harrington et al. (2007) or Bell et al. (1990) regression, knee and ankle as epicondyle and malleolus mid-points.

References
----------
Harrington ME, Zavatsky AB, Lawson SEM, Yuan Z, Theologis TN (2007). Prediction of the hip joint
centre in adults, children, and patients with cerebral palsy based on magnetic resonance imaging.
J Biomech 40(3):595-602 (the regression on pelvic width and depth alone).
Bell AL, Pedersen DR, Brand RA (1990). A comparison of the accuracy of several hip center location
prediction methods. J Biomech 23(6):617-621.
"""
from __future__ import annotations

import numpy as np

from gaitladder.errors import InputError

HIP_METHODS = ("harrington2007", "bell1990")


def pelvis_frame(r_asis, l_asis, mid_psis):
    """Pelvis origin (mid-ASIS) and axes, each (N, 3): x anterior, y superior, z to the right.

    z runs from the left to the right ASIS; x is the mid-PSIS -> mid-ASIS direction
    made perpendicular to z; y = z x x.
    """
    origin = 0.5 * (r_asis + l_asis)
    z = _unit(r_asis - l_asis)
    x = origin - mid_psis
    x = _unit(x - np.sum(x * z, axis=1, keepdims=True) * z)
    y = np.cross(z, x)
    return origin, x, y, z


def hip_joint_centres(r_asis, l_asis, mid_psis, *, method: str = "harrington2007"):
    """Right and left hip joint centres, each (N, 3), in the markers' unit converted from mm regressions.

    Parameters
    ----------
    r_asis, l_asis, mid_psis : ndarray, shape (N, 3)
        Marker positions, m (mid_psis: mid-point of the PSIS markers, or the sacrum marker).
    method : {"harrington2007", "bell1990"}
        Harrington: x = -0.24 PD - 9.9, y = -0.30 PW - 10.9, z = +/-(0.33 PW + 7.3) mm with PW the
        inter-ASIS width and PD the pelvis depth (mid-ASIS to mid-PSIS along x), both mm, per frame's
        median. Bell: x = -0.19 PW, y = -0.30 PW, z = +/-0.36 PW.

    Returns
    -------
    (right, left) : ndarray, shape (N, 3), m
    """
    if method not in HIP_METHODS:
        raise InputError(f"unknown hip joint centre method {method!r}; choose {' or '.join(HIP_METHODS)}")
    origin, x, y, z = pelvis_frame(r_asis, l_asis, mid_psis)
    pw_mm = 1000.0 * float(np.nanmedian(np.linalg.norm(r_asis - l_asis, axis=1)))
    pd_mm = 1000.0 * float(np.nanmedian(np.sum((origin - mid_psis) * x, axis=1)))
    if method == "harrington2007":
        local = np.array([-0.24 * pd_mm - 9.9, -0.30 * pw_mm - 10.9, 0.33 * pw_mm + 7.3]) / 1000.0
    else:
        local = np.array([-0.19 * pw_mm, -0.30 * pw_mm, 0.36 * pw_mm]) / 1000.0
    right = origin + local[0] * x + local[1] * y + local[2] * z
    left = origin + local[0] * x + local[1] * y - local[2] * z
    return right, left


def mid_point(lateral, medial=None):
    """Knee or ankle centre, (N, 3): the epicondyles' or malleoli's mid-point, or the lateral marker alone.

    With only the lateral marker the centre is off by half the joint's width
    laterally: the sagittal projection is unchanged while the joint axis is
    perpendicular to the sagittal plane and moves by up to a few degrees of
    segment angle when it turns (measured on the s2mLab trial: up to 3.5 deg).
    """
    return lateral if medial is None else 0.5 * (lateral + medial)


def _unit(v):
    return v / np.linalg.norm(v, axis=1, keepdims=True)
