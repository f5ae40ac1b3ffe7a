"""Forward kinematics of any description: world positions of joints, centres of mass and landmarks from segment angles.

One definition, generic over the algebra of the angles: floats and numpy
arrays (any shape, broadcast), CasADi SX/MX, or sympy expressions. A point
``v`` of a segment (local frame, see :mod:`gaitladder.conventions`) is at
``joint + R(angle) v`` in the world; each joint is its parent's joint plus the
parent's rotated ``joint_position_in_parent_m``; the root's joint is at
``root_m`` (the pinned origin, or the free root coordinates).

The derivation (:mod:`gaitladder.dynamics.lagrange`), Newton-Euler inverse
dynamics, drawing, exports and marker fitting all call :func:`forward_kinematics`.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Mapping

import numpy as np


def _lib(x):
    """The module whose cos/sin apply to ``x``: casadi, sympy or numpy (plain numbers and arrays)."""
    mod = type(x).__module__
    if mod.startswith("casadi"):
        import casadi
        return casadi
    if mod.startswith("sympy"):
        import sympy
        return sympy
    return np


def _is_zero(x) -> bool:
    return isinstance(x, (int, float)) and x == 0.0


def _mul(a, b):
    # Keep structural zeros out of symbolic expressions (sympy drops them itself; CasADi MX would not).
    if _is_zero(a) or _is_zero(b):
        return 0.0
    return a * b


def _add(a, b):
    if _is_zero(a):
        return b
    if _is_zero(b):
        return a
    return a + b


def _sub(a, b):
    if _is_zero(b):
        return a
    if _is_zero(a):
        return -b
    return a - b


def rotate(angle, vec) -> tuple:
    """World components (x, y) of the local vector ``vec`` (2 entries) turned anticlockwise by ``angle`` (rad)."""
    if _is_zero(vec[0]) and _is_zero(vec[1]):
        return (0.0, 0.0)
    if isinstance(angle, (int, float)):  # a locked angle: plain floats mix with every algebra
        c, s = math.cos(angle), math.sin(angle)
    else:
        lib = _lib(angle)
        c, s = lib.cos(angle), lib.sin(angle)
    return (_sub(_mul(c, vec[0]), _mul(s, vec[1])), _add(_mul(s, vec[0]), _mul(c, vec[1])))


@dataclass(frozen=True)
class Pose:
    """World positions (m) of every joint, centre of mass and landmark; each an (x, y) pair of the input algebra.

    Attributes
    ----------
    joints, coms : mapping of segment name to (x, y)
        Each segment's inboard joint and centre of mass.
    landmarks : mapping of segment name to mapping of landmark to (x, y)
    """

    joints: Mapping
    coms: Mapping
    landmarks: Mapping

    def named(self) -> dict:
        """``"<segment>.joint"``, ``"<segment>.com"``, ``"<segment>.<landmark>"`` -> (x, y), in tree order."""
        out = {}
        for seg in self.joints:
            out[f"{seg}.joint"] = self.joints[seg]
            out[f"{seg}.com"] = self.coms[seg]
            for label, xy in self.landmarks[seg].items():
                out[f"{seg}.{label}"] = xy
        return out


def forward_kinematics(model, angles: Mapping, *, root_m=None, geometry=None) -> Pose:
    """World positions of the joints, centres of mass and landmarks of ``model``.

    Parameters
    ----------
    model : ModelDescription
    angles : mapping of segment name to angle (rad)
        Every segment's absolute angle: floats, numpy arrays (shape (N,) or any
        broadcastable shape), CasADi or sympy expressions.
    root_m : (2,) pair, optional
        World position of the root joint, m (default: the geometry's root origin).
    geometry : gaitladder.dynamics.parameters.Geometry, optional
        Where the numbers come from (default: the description's own); pass
        :func:`~gaitladder.dynamics.parameters.symbolic_geometry` to keep them symbolic.

    Returns
    -------
    Pose
        Positions in m, each an (x, y) pair shaped like the angles.
    """
    if geometry is None:
        from gaitladder.dynamics.parameters import numeric_geometry
        geometry = numeric_geometry(model)
    origin = geometry.origin if root_m is None else (root_m[0], root_m[1])
    joints, coms, landmarks = {}, {}, {}
    for s in model.segments:
        if s.parent is None:
            joint = origin
        else:
            px, py = joints[s.parent]
            dx, dy = rotate(angles[s.parent], geometry.joint(s.name))
            joint = (_add(px, dx), _add(py, dy))
        joints[s.name] = joint
        th = angles[s.name]
        cx, cy = rotate(th, geometry.com(s.name))
        coms[s.name] = (_add(joint[0], cx), _add(joint[1], cy))
        marks = {}
        for label in s.points_m:
            vx, vy = rotate(th, geometry.point(s.name, label))
            marks[label] = (_add(joint[0], vx), _add(joint[1], vy))
        landmarks[s.name] = marks
    return Pose(joints=joints, coms=coms, landmarks=landmarks)


def world_points(model, angles_rad, *, root_m=None) -> dict:
    """Numeric world points of ``model`` for angle samples: ``"<segment>.<point>"`` -> array (..., 2), m.

    Parameters
    ----------
    angles_rad : array_like, shape (S,) or (N, S)
        Every segment's angle (rad), in ``model.segment_names`` order.
    root_m : array_like, shape (2,) or (N, 2), optional
        Root joint positions, m (default ``model.root_origin_m``).
    """
    a = np.asarray(angles_rad, dtype=float)
    angles = {name: a[..., i] for i, name in enumerate(model.segment_names)}
    root = None if root_m is None else (np.asarray(root_m, dtype=float)[..., 0], np.asarray(root_m, dtype=float)[..., 1])
    pose = forward_kinematics(model, angles, root_m=root)
    shape = a.shape[:-1]
    return {k: np.stack([np.broadcast_to(np.asarray(x, dtype=float), shape),
                         np.broadcast_to(np.asarray(y, dtype=float), shape)], axis=-1)
            for k, (x, y) in pose.named().items()}


__all__ = ["Pose", "forward_kinematics", "rotate", "world_points"]
