"""Switching functions of the registered transition events as CasADi expressions, shared by simulation and fitting.

Each event of :mod:`gaitladder.model.events` fires on the upward zero
crossing of its switching function ``g``. :func:`switching_expression` builds
``g`` for one phase's equations from symbolic (SX or MX) ``q``, ``q'``,
``q''``; :func:`switching_function` wraps it as ``(q, qd, tau) -> g``.
"""
from __future__ import annotations

import casadi as ca

from gaitladder.model.events import COP_REACHES_MTP, HEEL_STRIKE, TOE_OFF, new_contact


def ground_height_m(model) -> float:
    """Height of the ground, m: that of the root pivot for a pinned root (it stands on the ground), else 0."""
    return float(model.root_origin_m[1]) if model.root == "pinned" else 0.0


def world_point(eq, q, segment: str, local_m):
    """World position (2,) in m of the point ``local_m`` (m, the segment's local frame) of ``segment``.

    ``joint + R(angle) @ local`` (see :mod:`gaitladder.conventions`), with the
    joint's position and the segment angle from ``eq``.
    """
    pts = eq.points_fn(q)
    joint = pts[:, eq.point_names.index(f"{segment}.joint")]
    ang = eq.angles_fn(q)[eq.model.segment_names.index(segment)]
    c, s = ca.cos(ang), ca.sin(ang)
    x, y = float(local_m[0]), float(local_m[1])
    return ca.vertcat(joint[0] + c * x - s * y, joint[1] + s * x + c * y)


def _landmark(eq, q, segment: str, point: str):
    return eq.points_fn(q)[:, eq.point_names.index(f"{segment}.{point}")]


def _cop_reaches_mtp(eq, transition, q, qd, qdd):
    """``M_cop - (x_mtp - x_root) F_y`` (N*m): ``(x_cop - x_mtp) F_y``, > 0 once the COP is ahead of the MTP."""
    model = eq.model
    fc = model.foot_contact
    out = eq.outputs_fn(q, qd, qdd)
    mtp_name = next((k for k, v in model.segment(fc.segment).points_m.items() if tuple(v) == tuple(fc.mtp_m)), None)
    mtp = _landmark(eq, q, fc.segment, mtp_name) if mtp_name else world_point(eq, q, fc.segment, fc.mtp_m)
    return out[2] - (mtp[0] - model.root_origin_m[0]) * out[1]


def _heel_strike(eq, transition, q, qd, qdd):
    """``-(y - ground)`` (m) of the landmark that becomes a contact: reaches 0 from below as it touches down."""
    c = new_contact(eq.model, transition)
    return ground_height_m(eq.model) - _landmark(eq, q, c.segment, c.point)[1]


def _toe_off(eq, transition, q, qd, qdd):
    raise ValueError(f"event {TOE_OFF} needs the vertical reaction at a contact, which the derived equations "
                     f"of {eq.model.name} do not provide yet")


_BUILDERS = {COP_REACHES_MTP: _cop_reaches_mtp, HEEL_STRIKE: _heel_strike, TOE_OFF: _toe_off}


def switching_expression(eq, transition, q, qd, qdd):
    """The switching function ``g`` of ``transition`` (leaving ``eq.phase``) as a CasADi expression.

    Parameters
    ----------
    eq : PhaseEquations
        The equations of ``transition.from_phase``.
    transition : Transition
    q, qd, qdd : casadi SX or MX, shape (n,)
        Free angles (rad), rates (rad/s), accelerations (rad/s^2).

    Returns
    -------
    casadi SX or MX, scalar
        ``g``; the transition fires where ``g`` crosses zero upwards. Units per event
        (see :data:`gaitladder.model.events.EVENTS`).
    """
    if transition.from_phase != eq.phase:
        raise ValueError(f"transition {transition.from_phase} -> {transition.to_phase} does not leave phase {eq.phase}")
    return _BUILDERS[transition.event](eq, transition, q, qd, qdd)


def switching_function(eq, transition) -> ca.Function:
    """``(q, qd, tau) -> g`` of :func:`switching_expression`, accelerations from ``eq.accel_fn`` (MX)."""
    n, m = eq.n, len(eq.moment_joints)
    q, qd, tau = ca.MX.sym("q", n), ca.MX.sym("qd", n), ca.MX.sym("tau", m)
    qdd = eq.accel_fn(q, qd, tau)
    return ca.Function(f"switch_{transition.event}", [q, qd, tau],
                       [switching_expression(eq, transition, q, qd, qdd)])
