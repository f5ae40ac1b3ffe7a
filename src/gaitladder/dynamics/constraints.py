"""Holonomic ground contacts with Lagrange multipliers: constraint rows, the KKT solve, contact forces, COP and drift residuals.

A phase's ``contacts`` pin landmarks to the ground. Their world positions
(from :mod:`gaitladder.dynamics.kinematics`) give constraint rows ``Phi(q)``
and the equations of motion become

    M q'' + Phi_q^T lambda = f,        Phi_q q'' = -(d/dt Phi_q) q',

solved for ``q''`` and ``lambda`` together (one KKT system, numerically; never a
symbolic inverse). A rigid impact onto the contacts (a new contact at touch-down)
is the same system at velocity level. The force of the ground on the body at each contact
follows from ``lambda`` by :func:`gaitladder.conventions.contact_force_from_multiplier`.

Rows: the first contact on a segment pins its x and y. A second contact on
the same rigid segment pins only its y: on level ground its x is implied by
the first contact and the segment's rigidity, so an x row would make the KKT
matrix singular. The horizontal share between the two is statically
indeterminate; it is all reported at the segment's first contact. A third
contact on one segment is refused (fully redundant).

No Baumgarte stabilisation and no projection are built in: the rows hold at
acceleration level, so positions and velocities drift only by integration
error (~1e-11 m over a 0.36 s stance at the project's tolerances, see
``tests/test_dynamics_constraints.py``); stabilisation terms would exchange
energy with the constraint and spoil the energy balance that is the physics
check of a zero-moment run. :func:`constraint_residuals` measures the drift.
"""
from __future__ import annotations

import casadi as ca

from gaitladder.conventions import contact_force_from_multiplier
from gaitladder.dynamics.linalg import ldl_factor, ldl_substitute


def contact_rows(model, phase: str) -> tuple:
    """The constraint rows of ``phase``: ``(contact index, segment, point, axis)`` with axis ``"x"`` or ``"y"``."""
    contacts = tuple(getattr(model.phase(phase), "contacts", ()))
    rows, per_segment = [], {}
    for i, c in enumerate(contacts):
        count = per_segment.get(c.segment, 0)
        if count >= 2:
            raise ValueError(f"model {model.name}, phase {phase}: segment {c.segment} has more than two contacts; "
                             "a third pin on one rigid segment is redundant, remove it")
        axes = ("x", "y") if count == 0 else ("y",)
        rows += [(i, c.segment, c.point, ax) for ax in axes]
        per_segment[c.segment] = count + 1
    return tuple(rows)


def contact_names(model, phase: str) -> tuple:
    """``"<segment>.<point>"`` of each contact of ``phase``, in order."""
    return tuple(f"{c.segment}.{c.point}" for c in getattr(model.phase(phase), "contacts", ()))


def contact_output_names(model, phase: str) -> tuple:
    """Rows of ``contact_outputs``: per contact its GRF (N) and COP x (m), then the totals and the overall COP x."""
    out = []
    for name in contact_names(model, phase):
        out += [f"{name}.grf_x_N", f"{name}.grf_y_N", f"{name}.cop_x_m"]
    return tuple(out) + ("grf_x_N", "grf_y_N", "cop_x_m")


def multiplier_names(model, phase: str) -> tuple:
    """Names of ``lambda`` (N): ``"<segment>.<point>.<axis>"`` per row."""
    return tuple(f"{seg}.{pt}.{ax}" for _, seg, pt, ax in contact_rows(model, phase))


def contact_functions(model, phase: str, pose, q, qd, tau, p, mass, forcing) -> dict:
    """CasADi functions of a contact phase (``p`` last); ``mass`` (n, n) and ``forcing`` (n,) are SX in q, qd, tau, p.

    Returns
    -------
    dict of str to casadi.Function
        ``contact_implicit_p(q, qd, qdd, tau, lam, p)`` -> (n + r,): ``[M q'' + Phi_q^T lam - f; Phi_q q'' + (d/dt Phi_q) q']``;
        ``contact_kkt_p(q, qd, tau, p)`` -> ``(qdd (n,), lam (r,))`` by a QR solve of the KKT matrix (MX);
        ``contact_kkt_sx_p`` the same as straight-line SX (LDL^T of M and of the Schur complement), for C code;
        ``contact_outputs_p(q, qd, tau, p)`` -> rows of :func:`contact_output_names`;
        ``constraint_residuals_p(q, qd, anchors, p)`` -> ``(position (2C,), velocity (2C,))``, m and m/s,
        of every contact against its ground point ``anchors`` (2C,: x0, y0, x1, y1, ...);
        ``contact_impact_p(q, qd_minus, p)`` -> ``(qd_plus (n,), impulse (2C,))``: a rigid, perfectly plastic
        impact onto the phase's contacts (``M (q'+ - q'-) + Phi_q^T Lam = 0``, ``Phi_q q'+ = 0``) and the ground's
        impulse on the body at each contact (N*s; x0, y0, x1, y1, ...).
    """
    rows = contact_rows(model, phase)
    contacts = getattr(model.phase(phase), "contacts", ())
    n, r = q.shape[0], len(rows)
    points = [pose.landmarks[c.segment][c.point] for c in contacts]
    phi = ca.vertcat(*[points[i][0 if ax == "x" else 1] for i, _, _, ax in rows])
    jac = ca.jacobian(phi, q)  # (r, n)
    gamma = -ca.jtimes(ca.mtimes(jac, qd), q, qd)  # Phi_q q'' = gamma
    qdd, lam = ca.SX.sym("qdd", n), ca.SX.sym("lam", r)
    residual = ca.vertcat(ca.mtimes(mass, qdd) + ca.mtimes(jac.T, lam) - forcing, ca.mtimes(jac, qdd) - gamma)
    out = {"contact_implicit_p": ca.Function("contact_implicit_p", [q, qd, qdd, tau, lam, p], [residual],
                                             ["q", "qd", "qdd", "tau", "lam", "p"], ["residual"])}
    parts = ca.Function("kkt_parts", [q, qd, tau, p], [mass, forcing, jac, gamma])

    # Straight-line SX: q'' = M^-1 (f - J^T lam), (J M^-1 J^T) lam = J M^-1 f - gamma.
    factors = ldl_factor(mass)
    a0 = ldl_substitute(factors, forcing)
    y = ca.horzcat(*[ldl_substitute(factors, jac[k, :].T) for k in range(r)])
    schur = ca.mtimes(jac, y)
    lam_sx = ldl_substitute(ldl_factor(schur), ca.mtimes(jac, a0) - gamma)
    qdd_sx = a0 - ca.mtimes(y, lam_sx)
    out["contact_kkt_sx_p"] = ca.Function("contact_kkt_sx_p", [q, qd, tau, p], [qdd_sx, lam_sx],
                                          ["q", "qd", "tau", "p"], ["qdd", "lam"])

    # Rigid (plastic) impact onto the contacts: M (q'+ - q'-) + Phi_q^T Lam = 0, Phi_q q'+ = 0 (Lam in N*s).
    qd_minus = ca.SX.sym("qd_minus", n)
    lam_imp = ldl_substitute(ldl_factor(schur), ca.mtimes(jac, qd_minus))
    impulses = _contact_forces(rows, len(contacts), lam_imp)
    out["contact_impact_p"] = ca.Function(
        "contact_impact_p", [q, qd_minus, p], [qd_minus - ca.mtimes(y, lam_imp), ca.vertcat(*sum(impulses, []))],
        ["q", "qd_minus", "p"], ["qd_plus", "impulse"])

    mq, mqd, mtau, mp = (ca.MX.sym(k, v.shape[0]) for k, v in (("q", q), ("qd", qd), ("tau", tau), ("p", p)))
    m_mx, f_mx, j_mx, g_mx = parts(mq, mqd, mtau, mp)
    kkt = ca.vertcat(ca.horzcat(m_mx, j_mx.T), ca.horzcat(j_mx, ca.MX(r, r)))
    sol = ca.solve(kkt, ca.vertcat(f_mx, g_mx), "qr")
    out["contact_kkt_p"] = ca.Function("contact_kkt_p", [mq, mqd, mtau, mp], [sol[:n], sol[n:]],
                                       ["q", "qd", "tau", "p"], ["qdd", "lam"])

    forces = _contact_forces(rows, len(contacts), lam_sx)
    rows_out, fy_total, moment = [], 0, 0
    for (fx, fy), (px, _) in zip(forces, points):
        rows_out += [fx, fy, px]
        fy_total, moment = fy_total + fy, moment + px * fy
    total = [sum(f[0] for f in forces), fy_total, moment / fy_total]  # COP: vertical-force-weighted contact x
    out["contact_outputs_p"] = ca.Function("contact_outputs_p", [q, qd, tau, p], [ca.vertcat(*rows_out, *total)],
                                           ["q", "qd", "tau", "p"], ["out"])

    anchors = ca.SX.sym("anchors", 2 * len(contacts))
    pos = ca.vertcat(*[ca.vertcat(x, y_) for x, y_ in points])
    out["constraint_residuals_p"] = ca.Function(
        "constraint_residuals_p", [q, qd, anchors, p], [pos - anchors, ca.jtimes(pos, q, qd)],
        ["q", "qd", "anchors", "p"], ["position", "velocity"])
    return out


def _contact_forces(rows, count: int, lam) -> list:
    """The ground's force (x, y; N) on the body at each contact from the multipliers of its rows."""
    forces = [[ca.SX(0), ca.SX(0)] for _ in range(count)]
    for k, (i, _, _, ax) in enumerate(rows):
        forces[i][0 if ax == "x" else 1] = contact_force_from_multiplier(lam[k])
    return forces


__all__ = ["contact_rows", "contact_names", "contact_output_names", "multiplier_names", "contact_functions"]
