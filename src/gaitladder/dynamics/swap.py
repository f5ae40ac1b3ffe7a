"""The left-right swap map of a half-stride model: relabel the legs' segments and moments, and move the free root to the other foot.

A half-stride model (Model 6) simulates the stance leg from its heel strike to
the swing leg's heel strike; by left-right symmetry the second half of the
stride is the first with the legs' roles exchanged. The swap is a relabelling
of one physical configuration, so it changes no energy and no contact:

* segment angles are absolute (:mod:`gaitladder.conventions`: the rotation
  from upright standing, whichever end of the segment is its joint), so the
  partners of ``ModelDescription.swap_pairs`` simply exchange angles and rates;
* the free root joint is the root segment's local origin (Model 6: the stance
  MTP); after the swap it is the same landmark of the partner segment (the
  swing MTP), so ``root_x``, ``root_y`` and their rates become that point's
  world position and velocity;
* a joint moment acts on the joint's child; a joint whose child and parent
  swap into a joint where they are parent and child (the stance ankle, child
  shank, vs the swing ankle, child foot) changes sign.

The map is an involution: applied twice it gives back the state (tested).
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

from gaitladder.model.description import swapped_name


def root_landmark(model) -> str:
    """The landmark of the root segment at its local origin (the root joint), which its swap partner also has.

    Raises ValueError when the root has no landmark at its origin or its partner lacks it.
    """
    root = model.segments[0]
    name = next((k for k, v in root.points_m.items() if math.hypot(*v) < 1e-12), None)
    partner = model.segment(swapped_name(model, root.name))
    if name is None or name not in partner.points_m:
        raise ValueError(f"model {model.name}: the swap moves the root to the landmark of {partner.name} at the "
                         f"root's origin; give {root.name} a landmark at (0, 0) that {partner.name} also has")
    return name


def moment_swap(model) -> tuple[np.ndarray, np.ndarray]:
    """``(index, sign)`` (m,) each: after the swap, moment ``k`` is ``sign[k] * tau[index[k]]`` (``moment_joints`` order)."""
    joints = model.moment_joints
    by_pair = {}
    for s in model.segments:
        if s.actuated:
            by_pair[frozenset((s.name, s.parent))] = s
    index, sign = [], []
    for s in model.segments:
        if not s.actuated:
            continue
        child, parent = swapped_name(model, s.name), swapped_name(model, s.parent)
        other = by_pair.get(frozenset((child, parent)))
        if other is None:
            raise ValueError(f"model {model.name}: joint {s.joint} has no partner joint after the swap")
        index.append(joints.index(other.joint))
        sign.append(1.0 if other.name == child else -1.0)
    return np.array(index, dtype=int), np.array(sign)


def swap_moments(model, tau) -> np.ndarray:
    """Moments (..., m), N*m, relabelled through the swap (last axis in ``model.moment_joints`` order)."""
    index, sign = moment_swap(model)
    tau = np.asarray(tau, dtype=float)
    return tau[..., index] * sign


_FUNCTIONS: dict = {}


def swap_function_p(eq_from, eq_to) -> ca.Function:
    """``(q, qd, p) -> (q_swapped, qd_swapped)``: the state of ``eq_from``'s phase relabelled into ``eq_to``'s coordinates.

    SX, shared by every subject of the structure (``p`` the parameter vector of
    :mod:`gaitladder.dynamics.parameters`); for the fit's periodicity constraint
    and the simulator's swap transition. Rad, rad/s; m, m/s for the root.
    """
    key = (eq_from.structure_key, eq_to.structure_key)
    hit = _FUNCTIONS.get(key)
    if hit is not None:
        return hit
    model = eq_from.model
    n, P = eq_from.n, len(eq_from.parameter_names)
    q, qd, p = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("p", P)
    partner = swapped_name(model, model.segments[0].name)
    point = eq_from.points_p(q, p)[:, eq_from.point_names.index(f"{partner}.{root_landmark(model)}")]
    velocity = ca.jtimes(point, q, qd)
    q_new, qd_new = [], []
    for c in eq_to.coordinates:
        if c == "root_x":
            q_new.append(point[0]), qd_new.append(velocity[0])
        elif c == "root_y":
            q_new.append(point[1]), qd_new.append(velocity[1])
        else:
            i = eq_from.coordinates.index(swapped_name(model, c))
            q_new.append(q[i]), qd_new.append(qd[i])
    fn = ca.Function("swap_state_p", [q, qd, p], [ca.vertcat(*q_new), ca.vertcat(*qd_new)],
                     ["q", "qd", "p"], ["q_swapped", "qd_swapped"])
    _FUNCTIONS[key] = fn
    return fn


def swap_state(eq_from, eq_to, q, qd) -> tuple[np.ndarray, np.ndarray]:
    """The state ``(q, qd)`` (n,) of ``eq_from`` relabelled through the swap into ``eq_to``'s coordinates (subject bound)."""
    qs, qds = swap_function_p(eq_from, eq_to)(q, qd, eq_from.params)
    return np.asarray(qs, dtype=float).ravel(), np.asarray(qds, dtype=float).ravel()


def swap_angles(model, angles) -> np.ndarray:
    """Segment angles or rates (..., S) in ``model.segment_names`` order, exchanged between swap partners."""
    names = model.segment_names
    index = [names.index(swapped_name(model, s)) for s in names]
    return np.asarray(angles, dtype=float)[..., index]


__all__ = ["root_landmark", "moment_swap", "swap_moments", "swap_function_p", "swap_state", "swap_angles"]
