"""Bottom-up 2-D Newton-Euler inverse dynamics of one open leg chain (foot, shank, thigh) loaded by a GRF at its centre of pressure.

This is the gait lab's formulation (Winter 2009, *Biomechanics and Motor Control of Human
Movement*, 4th ed., ch. 5, "link-segment model"): each segment's free-body diagram is
solved from the ground up, the foot first with the measured ground reaction force
applied at the measured centre of pressure, then the shank with the reaction of the
ankle, then the thigh with the reaction of the knee. The kinematics are given per
sample (joint and centre-of-mass positions and accelerations, angular accelerations),
so segment lengths may vary from frame to frame as marker-based ones do, and the COP
may travel along the foot: neither fits :func:`gaitladder.dynamics.inverse.inverse_dynamics`,
whose segments are rigid descriptions with fixed landmarks (it is this module's
independent check in the tests).

Signs follow :mod:`gaitladder.conventions`: +x forward, +y up, anticlockwise moments;
each joint's moment is the one the proximal segment exerts on the distal one.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitladder.conventions import GRAVITY_MPS2


@dataclass(frozen=True, kw_only=True)
class SegmentMotion:
    """One segment's inertia and motion over ``N`` samples.

    Attributes
    ----------
    name : str
    mass_kg : float
    inertia_kgm2 : float
        About the centre of mass (sagittal axis).
    proximal_m : ndarray, shape (N, 2)
        The proximal joint (ankle for the foot, knee for the shank, hip for the thigh), m.
    com_m : ndarray, shape (N, 2)
        Centre of mass, m.
    com_acceleration_mps2 : ndarray, shape (N, 2)
        Centre-of-mass acceleration, m/s^2.
    angular_acceleration_rps2 : ndarray, shape (N,)
        Of the segment (anticlockwise +), rad/s^2.
    """

    name: str
    mass_kg: float
    inertia_kgm2: float
    proximal_m: np.ndarray
    com_m: np.ndarray
    com_acceleration_mps2: np.ndarray
    angular_acceleration_rps2: np.ndarray


@dataclass(frozen=True)
class LegChainResult:
    """Joint loads of a leg chain over ``N`` samples.

    Attributes
    ----------
    joints : tuple of str
        The proximal joint of each segment, distal first (e.g. ``("ankle", "knee", "hip")``).
    moments_nm : ndarray, shape (N, J)
        Moment (N*m, anticlockwise +) the proximal segment exerts on the distal one at each joint.
    forces_n : ndarray, shape (N, J, 2)
        Force (N) the proximal segment exerts on the distal one at each joint.
    """

    joints: tuple
    moments_nm: np.ndarray
    forces_n: np.ndarray

    def moment(self, joint: str) -> np.ndarray:
        """The (N,) moment (N*m) at ``joint``."""
        return self.moments_nm[:, self.joints.index(joint)]


def _cross(r, f):
    return r[:, 0] * f[:, 1] - r[:, 1] * f[:, 0]


def leg_chain_inverse_dynamics(segments, *, joints, grf_n, cop_m,
                               gravity_mps2: float = GRAVITY_MPS2) -> LegChainResult:
    """Net joint forces and moments of an open chain, distal segment first, loaded at its tip by the ground.

    For each segment, with ``F_d``, ``M_d`` the load on it at its distal end (the GRF at the COP for
    the foot; minus the next distal segment's proximal load otherwise) and ``c`` its centre of mass:
    ``F_p = m (a_c + g) - F_d`` and ``M_p = I alpha - M_d - (d - c) x F_d - (p - c) x F_p``
    (Winter 2009, ch. 5, in vector form).

    Parameters
    ----------
    segments : sequence of SegmentMotion
        Distal first (foot, shank, thigh); each one's proximal joint is the next one's distal end.
    joints : sequence of str
        The name of each segment's proximal joint, same order.
    grf_n : array_like, shape (N, 2)
        Ground reaction force on the foot (forward, up), N; zero in swing.
    cop_m : array_like, shape (N, 2)
        Where it acts (the centre of pressure, on the floor), m; any finite point where the GRF is zero.
    gravity_mps2 : float
        Magnitude of gravity (acting in -y), m/s^2.

    Returns
    -------
    LegChainResult
    """
    grf = np.asarray(grf_n, dtype=float)
    cop = np.asarray(cop_m, dtype=float)
    if len(joints) != len(segments):
        raise ValueError(f"{len(segments)} segments need as many joint names, got {len(joints)}")
    g_up = np.array([0.0, gravity_mps2])
    f_d, point, m_d = grf, cop, np.zeros(grf.shape[0])
    moments, forces = [], []
    for s in segments:
        c = s.com_m
        f_p = s.mass_kg * (s.com_acceleration_mps2 + g_up) - f_d
        m_p = (s.inertia_kgm2 * s.angular_acceleration_rps2 - m_d - _cross(point - c, f_d)
               - _cross(s.proximal_m - c, f_p))
        moments.append(m_p)
        forces.append(f_p)
        # Newton's third law: the next segment feels minus this load at this segment's proximal joint.
        f_d, point, m_d = -f_p, s.proximal_m, -m_p
    return LegChainResult(joints=tuple(joints), moments_nm=np.column_stack(moments), forces_n=np.stack(forces, axis=1))


__all__ = ["SegmentMotion", "LegChainResult", "leg_chain_inverse_dynamics"]
