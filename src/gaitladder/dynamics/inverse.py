"""Newton-Euler inverse dynamics of any model description: joint forces and moments, GRF and COP from segment kinematics.

This is the project's independent cross-check of :mod:`gaitladder.dynamics.lagrange`: it
uses numpy only (no sympy, no CasADi, no energy or mass matrix); only the
positions come from the shared :mod:`gaitladder.dynamics.kinematics`.
From every segment's absolute angle, angular velocity and angular acceleration
it computes the tree kinematics (joint and centre-of-mass accelerations), then
walks the tree from the leaves to the root, solving each segment's free-body
diagram for the force and moment its parent (for the root: the ground) exerts
on it. Signs follow :mod:`gaitladder.conventions`: a joint moment acts
anticlockwise-positive on the child segment.

The root is pivoted on the ground at ``model.root_origin_m``. In a phase that
locks the root (a flat foot) the ground exerts a moment about that point,
which locates the centre of pressure. In a phase where the root is free (a
pivot), the ground can exert no moment: the computed ground moment is then the
residual of the trajectory's consistency with the pivot (zero, up to rounding,
for a trajectory the model can perform; non-zero for measured kinematics).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from gaitladder.dynamics.kinematics import forward_kinematics
from gaitladder.model.description import ModelDescription

LOCK_TOLERANCE_RAD = 1e-9
"""How far (rad, rad/s, rad/s^2) a locked segment's angle, rate and acceleration may be from its lock."""


@dataclass(frozen=True)
class InverseDynamicsResult:
    """Joint loads of a model over ``N`` samples, from Newton-Euler inverse dynamics.

    Attributes
    ----------
    model : ModelDescription
    phase : tuple of str, length N
        The phase of each sample.
    moments_nm : ndarray, shape (N, m)
        Actuated joint moments (N*m), anticlockwise-positive on the child, in
        ``model.moment_joints`` order.
    segment_moments_nm : ndarray, shape (N, S)
        The moment (N*m) each segment receives from its parent at its inboard
        joint, in ``model.segment_names`` order; column 0 (the root) is the
        ground moment about the root origin. Non-zero entries at unactuated
        non-root joints are residuals of inconsistent kinematics.
    joint_forces_n : ndarray, shape (N, S, 2)
        Force (x, y; N) each segment receives from its parent at its inboard
        joint; for the root, from the ground (the GRF).
    grf_n : ndarray, shape (N, 2)
        Ground reaction force on the body (x, y), N.
    ground_moment_nm : ndarray, shape (N,)
        Moment of the ground on the root about the root joint (``model.root_origin_m``, or ``root_m``) (N*m,
        anticlockwise +). A reaction when the root is locked; the pivot
        residual when it is free.
    cop_x_m : ndarray, shape (N,)
        Centre of pressure (m): where the GRF's line of action crosses the
        ground ``y = 0``, ``x0 + (ground_moment - y0 grf_x) / grf_y`` with
        ``(x0, y0)`` the root joint (``root_origin_m``, on the ground, or ``root_m``); NaN where
        ``|grf_y|`` is below 1e-9 of body weight.
    com_accelerations_mps2 : ndarray, shape (N, S, 2)
        Each segment's centre-of-mass acceleration (x, y), m/s^2.
    """

    model: ModelDescription
    phase: tuple
    moments_nm: np.ndarray
    segment_moments_nm: np.ndarray
    joint_forces_n: np.ndarray
    grf_n: np.ndarray
    ground_moment_nm: np.ndarray
    cop_x_m: np.ndarray
    com_accelerations_mps2: np.ndarray


def _stacked(xy, n: int) -> np.ndarray:
    """An (x, y) pair of scalars or (N,) arrays as an (N, 2) array."""
    return np.stack([np.broadcast_to(np.asarray(c, dtype=float), (n,)) for c in xy], axis=-1)


def _cross(r: np.ndarray, f: np.ndarray) -> np.ndarray:
    """z component of the planar cross product r x f, for (N, 2) arrays."""
    return r[:, 0] * f[:, 1] - r[:, 1] * f[:, 0]


def _perp(v: np.ndarray) -> np.ndarray:
    """k x v for (N, 2) v: the rotation of v by +90 degrees."""
    return np.stack([-v[:, 1], v[:, 0]], axis=-1)


def _pairs(name: str, values, n: int) -> np.ndarray:
    """``values`` as (n, 2) samples of (x, y); a single (2,) pair is repeated."""
    arr = np.asarray(values, dtype=float)
    if arr.shape == (2,):
        arr = np.broadcast_to(arr, (n, 2))
    if arr.shape != (n, 2) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite with shape ({n}, 2) or (2,), got {np.shape(values)}")
    return arr


def _external_loads(model, pose, forces, n: int) -> dict:
    """segment -> [(landmark world positions (n, 2), force (n, 2))] of the given landmark forces."""
    loads = {}
    for name, value in (forces or {}).items():
        seg, _, label = name.partition(".")
        if seg not in pose.landmarks or label not in pose.landmarks[seg]:
            raise ValueError(f"external force at {name!r}: {model.name} has no such landmark; give "
                             "'<segment>.<landmark>'")
        loads.setdefault(seg, []).append((_stacked(pose.landmarks[seg][label], n),
                                          _pairs(f"external force at {name}", value, n)))
    return loads


def _as_samples(name: str, values, n_segments: int) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != n_segments:
        raise ValueError(f"{name} must have shape (N, {n_segments}) or ({n_segments},) "
                         f"(one column per segment), got {np.shape(values)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return arr


def _phases(model: ModelDescription, phase, n: int) -> tuple:
    phases = (phase,) * n if isinstance(phase, str) else tuple(phase)
    if len(phases) != n:
        raise ValueError(f"phase must be one name or one per sample ({n}), got {len(phases)}")
    root = model.segments[0].name
    for name in set(phases):
        locked = model.phase(name).locked_rad  # raises, listing the phases, when unknown
        others = sorted(set(locked) - {root})
        if others:
            raise ValueError(f"phase {name!r} of {model.name} locks {', '.join(others)}: inverse dynamics "
                             "supports phases that lock only the root segment")
    return phases


def _check_locks(model, phases, theta, omega, alpha):
    names = model.segment_names
    for name in set(phases):
        rows = np.array([p == name for p in phases])
        for seg, lock in model.phase(name).locked_rad.items():
            j = names.index(seg)
            for label, values, target in (("angle", theta, lock), ("angular velocity", omega, 0.0),
                                          ("angular acceleration", alpha, 0.0)):
                err = np.max(np.abs(values[rows, j] - target))
                if err > LOCK_TOLERANCE_RAD:
                    raise ValueError(
                        f"{seg} is locked at {lock:g} rad in phase {name!r} but its {label} differs from "
                        f"{target:g} by {err:.3g}; give the locked values or use a phase that frees {seg}")


def inverse_dynamics(model: ModelDescription, angles_rad, velocities_rps, accelerations_rps2, *,
                     phase: str | Sequence[str], root_m=None, root_acceleration_mps2=None,
                     external_forces_n=None) -> InverseDynamicsResult:
    """Joint reaction forces and moments, GRF and COP of ``model`` moving as given.

    Parameters
    ----------
    model : ModelDescription
        Any description (its root pivots on the ground at ``root_origin_m``).
    angles_rad : array_like, shape (N, S) or (S,)
        Absolute angle of every segment (rad), in ``model.segment_names`` order.
    velocities_rps : array_like, shape (N, S) or (S,)
        Their angular velocities, rad/s.
    accelerations_rps2 : array_like, shape (N, S) or (S,)
        Their angular accelerations, rad/s^2.
    phase : str or sequence of str (N,)
        The phase of all samples, or of each sample (e.g. ``SimulationResult.phase``).
        Segments the phase locks must sit at their locked angle, at rest. Only
        phases that lock nothing or only the root are supported.
    root_m, root_acceleration_mps2 : array_like, shape (N, 2) or (2,), optional
        World position (m) and acceleration (m/s^2) of the root joint; default
        ``model.root_origin_m`` at rest (a pinned root). Give them for a free base.
    external_forces_n : mapping of ``"<segment>.<landmark>"`` to array_like (N, 2) or (2,), optional
        Forces (N) acting on the body at landmarks, e.g. the contact forces of a
        contact phase. The root's load (``grf_n``, ``ground_moment_nm``) is then
        what the root joint must supply on top of them: zero, up to rounding, for
        a free base whose contacts carry the whole load.

    Returns
    -------
    InverseDynamicsResult
        Every array has a leading sample axis of length ``N`` (1 for 1-D input).

    Raises
    ------
    ValueError
        On wrong shapes, non-finite values, an unknown or unsupported phase,
        or kinematics that violate the phase's locks.
    """
    segs = model.segments
    names = model.segment_names
    theta = _as_samples("angles_rad", angles_rad, len(segs))
    omega = _as_samples("velocities_rps", velocities_rps, len(segs))
    alpha = _as_samples("accelerations_rps2", accelerations_rps2, len(segs))
    if not theta.shape == omega.shape == alpha.shape:
        raise ValueError(f"angles, velocities and accelerations need the same shape, got "
                         f"{theta.shape}, {omega.shape}, {alpha.shape}")
    n = theta.shape[0]
    phases = _phases(model, phase, n)
    _check_locks(model, phases, theta, omega, alpha)
    index = {s.name: i for i, s in enumerate(segs)}
    g_up = np.array([0.0, model.gravity_mps2])  # -gravity: m (a - g_vec) = m (a + g_up)

    # Positions from the one forward kinematics; accelerations by the rigid-body rule, root to leaves:
    # a_point = a_joint + alpha k x r - omega^2 r, with r the point relative to the segment's joint.
    root_xy = None if root_m is None else _pairs("root_m", root_m, n)
    pose = forward_kinematics(model, {nm: theta[:, i] for i, nm in enumerate(names)},
                              root_m=None if root_xy is None else (root_xy[:, 0], root_xy[:, 1]))
    joint_pos = {k: _stacked(v, n) for k, v in pose.joints.items()}
    com_pos = {k: _stacked(v, n) for k, v in pose.coms.items()}
    root_acc = (np.zeros((n, 2)) if root_acceleration_mps2 is None
                else _pairs("root_acceleration_mps2", root_acceleration_mps2, n))
    loads = _external_loads(model, pose, external_forces_n, n)
    joint_acc, com_acc = {}, {}
    for i, s in enumerate(segs):
        if s.parent is None:
            a = root_acc  # pinned: the root joint is fixed in the world (zero)
        else:
            k = index[s.parent]
            r = joint_pos[s.name] - joint_pos[s.parent]
            a = joint_acc[s.parent] + alpha[:, k, None] * _perp(r) - omega[:, k, None] ** 2 * r
        joint_acc[s.name] = a
        r = com_pos[s.name] - joint_pos[s.name]
        com_acc[s.name] = a + alpha[:, i, None] * _perp(r) - omega[:, i, None] ** 2 * r

    # Backward pass (leaves to root) over each segment's free-body diagram:
    #   m a = F_in - sum F_child + m g_vec
    #   I alpha = M_in - sum M_child + (p_in - c) x F_in - sum (p_child - c) x F_child   (about the COM c)
    children = {s.name: [c for c in segs if c.parent == s.name] for s in segs}
    force, moment = {}, {}
    for i in reversed(range(len(segs))):
        s = segs[i]
        c = com_pos[s.name]
        f_in = s.mass_kg * (com_acc[s.name] + g_up)
        m_in = s.inertia_kgm2 * alpha[:, i]
        for point, f_ext in loads.get(s.name, ()):
            f_in = f_in - f_ext
            m_in = m_in - _cross(point - c, f_ext)
        for ch in children[s.name]:
            f_in = f_in + force[ch.name]
            m_in = m_in + moment[ch.name] + _cross(joint_pos[ch.name] - c, force[ch.name])
        m_in = m_in - _cross(joint_pos[s.name] - c, f_in)
        force[s.name], moment[s.name] = f_in, m_in

    root = segs[0].name
    grf = force[root]
    ground_moment = moment[root]
    bw = model.total_mass_kg * model.gravity_mps2
    with np.errstate(divide="ignore", invalid="ignore"):
        cop = np.where(np.abs(grf[:, 1]) > 1e-9 * max(bw, 1e-300), ground_moment / grf[:, 1], np.nan)
    if root_xy is None:
        cop = cop + model.root_origin_m[0]
    else:  # the moment is about the root joint at (x0, y0): the GRF's line crosses y = 0 at x0 + (M - y0 F_x) / F_y
        with np.errstate(divide="ignore", invalid="ignore"):
            cop = cop + root_xy[:, 0] - root_xy[:, 1] * grf[:, 0] / grf[:, 1]
    seg_moments = np.column_stack([moment[nm] for nm in names])
    actuated = [i for i, s in enumerate(segs) if s.actuated]
    return InverseDynamicsResult(
        model=model, phase=phases, moments_nm=seg_moments[:, actuated], segment_moments_nm=seg_moments,
        joint_forces_n=np.stack([force[nm] for nm in names], axis=1), grf_n=grf,
        ground_moment_nm=ground_moment, cop_x_m=cop,
        com_accelerations_mps2=np.stack([com_acc[nm] for nm in names], axis=1))


def inverse_dynamics_of_simulation(result) -> InverseDynamicsResult:
    """Inverse dynamics of a :class:`gaitladder.simulation.simulator.SimulationResult` (its angles, rates and accelerations).

    Parameters
    ----------
    result : SimulationResult

    Returns
    -------
    InverseDynamicsResult
        Its ``moments_nm`` should equal ``result.moments_nm`` and its ``grf_n``
        ``result.grf_n``: the cross-check of the Lagrange equations.
    """
    return inverse_dynamics(result.model, result.angles_rad, result.velocities_rps,
                            result.accelerations_rps2, phase=result.phase)


__all__ = ["InverseDynamicsResult", "inverse_dynamics", "inverse_dynamics_of_simulation", "LOCK_TOLERANCE_RAD"]
