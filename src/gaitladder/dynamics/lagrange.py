"""Equations of motion of any model description: Lagrange's equations derived symbolically (sympy), compiled to CasADi functions.

For a model and one of its phases the generalised coordinates ``q`` (rad) are
the free segment angles (see :mod:`gaitladder.conventions`); locked segments
keep their phase angle. The derivation gives ``M(q) q'' = f(q, q', tau)`` with
``tau`` the joint moments (N*m) in ``model.moment_joints`` order, and the
kinematic outputs used everywhere: ground reaction force (N), the moment about
the root origin that locates the centre of pressure, centre of mass (m),
kinetic and potential energy (J).

Two forms are compiled (issue 2):

* the implicit residual ``M(q) q'' - f`` for optimisers, and
* explicit accelerations by a *numerical* linear solve of ``M q'' = f``
  (never a symbolic inverse).

Derivations are cached per (description, phase), so each is done once per
process.
"""
from __future__ import annotations

from dataclasses import dataclass
import functools
import json
import weakref

import casadi as ca
import numpy as np
import sympy as sp

from gaitladder.model.description import ModelDescription


@dataclass(frozen=True)
class PhaseEquations:
    """Derived and compiled equations of one model in one phase.

    Attributes
    ----------
    model : ModelDescription
    phase : str
    coordinates : tuple of str
        Free segments, whose angles (rad) form ``q`` in this order; ``n = len(coordinates)``.
    moment_joints : tuple of str
        Joints whose moments (N*m) form ``tau``; ``m = len(moment_joints)``.
    q, qd, qdd, tau : sympy symbols
        The symbols of the derivation (for printing).
    mass_matrix : sympy.Matrix, (n, n)
        ``M(q)``, kg*m^2.
    forcing : sympy.Matrix, (n,)
        ``f(q, q', tau)``, N*m: generalised forces minus velocity and gravity terms.
    implicit : casadi.Function
        ``(q, qd, qdd, tau) -> M q'' - f`` (n,).
    mass_fn, forcing_fn : casadi.Function
        ``q -> M`` and ``(q, qd, tau) -> f``.
    accel_fn : casadi.Function
        ``(q, qd, tau) -> q''`` by a numerical QR solve (an MX linear-solve node).
    outputs_fn : casadi.Function
        ``(q, qd, qdd) -> [grf_x_N, grf_y_N, cop_moment_Nm, com_x_m, com_y_m, kinetic_J, potential_J]``.
    angles_fn : casadi.Function
        ``q -> all segment angles`` (rad), in ``model.segment_names`` order.
    points_fn : casadi.Function
        ``q -> (2, P)`` world positions (m) of every joint, centre of mass and landmark, named by ``point_names``.
    point_names : tuple of str
        ``"<segment>.<point>"``; ``<point>`` is ``joint``, ``com`` or a landmark name.
    """

    model: ModelDescription
    phase: str
    coordinates: tuple
    moment_joints: tuple
    implicit: ca.Function
    mass_fn: ca.Function
    forcing_fn: ca.Function
    accel_fn: ca.Function
    outputs_fn: ca.Function
    angles_fn: ca.Function
    points_fn: ca.Function
    point_names: tuple

    @property
    def n(self) -> int:
        return len(self.coordinates)

    @functools.cached_property
    def _symbolic(self) -> dict:
        # Derived on demand: a derivation loaded from the disk cache has only the compiled functions.
        return _lagrange(self.model, self.phase)

    @property
    def q(self) -> tuple:
        return self._symbolic["q"]

    @property
    def qd(self) -> tuple:
        return self._symbolic["qd"]

    @property
    def qdd(self) -> tuple:
        return self._symbolic["qdd"]

    @property
    def tau(self) -> tuple:
        return self._symbolic["tau"]

    @property
    def mass_matrix(self) -> sp.Matrix:
        return self._symbolic["mass"]

    @property
    def forcing(self) -> sp.Matrix:
        return self._symbolic["forcing"]

    def accelerations(self, q, qd, tau) -> np.ndarray:
        """Generalised accelerations (rad/s^2), shape (n,), from ``M q'' = f`` by a numerical solve."""
        m = np.asarray(self.mass_fn(q))
        f = np.asarray(self.forcing_fn(q, qd, tau)).ravel()
        return np.linalg.solve(m, f)

    @functools.cached_property
    def accel_sx_fn(self) -> ca.Function:
        """``(q, qd, tau) -> q''`` (rad/s^2) as one straight-line SX function, for compiling to C.

        The same numerical solve of ``M q'' = f`` as :attr:`accel_fn`, written
        out as the operations of an LDL^T factorisation of ``M`` done at every
        call (never a symbolic inverse). ``M`` is symmetric positive definite
        (it is twice the kinetic energy form), so no pivoting is needed; the
        result agrees with ``accel_fn`` to rounding.
        """
        n, m = self.n, len(self.moment_joints)
        q, qd, tau = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("tau", m)
        qdd = ldl_solve(self.mass_fn(q), self.forcing_fn(q, qd, tau))
        return ca.Function("accelerations_sx", [q, qd, tau], [qdd], ["q", "qd", "tau"], ["qdd"])


def ldl_solve(a, b):
    """Solve ``a x = b`` for a symmetric positive definite CasADi ``a`` (n, n) by LDL^T, as expressions of its entries.

    Returns the (n, 1) solution. The factorisation is the textbook one (no
    pivoting: ``a`` must be positive definite, as a mass matrix is); what is
    built is the sequence of arithmetic of the factorisation and the two
    triangular solves, evaluated numerically whenever the expression is.
    """
    n = a.shape[0]
    if n == 0:
        return ca.SX(0, 1) if isinstance(a, ca.SX) else ca.MX(0, 1)
    low = [[None] * n for _ in range(n)]
    diag = [None] * n
    for j in range(n):
        d = a[j, j]
        for k in range(j):
            d = d - low[j][k] * low[j][k] * diag[k]
        diag[j] = d
        for i in range(j + 1, n):
            s = a[i, j]
            for k in range(j):
                s = s - low[i][k] * low[j][k] * diag[k]
            low[i][j] = s / d
    z = [None] * n
    for i in range(n):
        s = b[i]
        for k in range(i):
            s = s - low[i][k] * z[k]
        z[i] = s
    x = [None] * n
    for i in reversed(range(n)):
        s = z[i] / diag[i]
        for k in range(i + 1, n):
            s = s - low[k][i] * x[k]
        x[i] = s
    return ca.vertcat(*x)


def derive(model: ModelDescription, phase: str) -> PhaseEquations:
    """Derive (once per process) and compile the equations of ``model`` in ``phase``.

    Memoised twice: on the description object itself (a dictionary look-up, for
    hot loops) and on its content (a JSON dump, so equal descriptions share one
    derivation, and the disk cache).
    """
    hit = _BY_OBJECT.get((id(model), phase))
    if hit is not None and hit[0]() is model:
        return hit[1]
    model.phase(phase)  # raises with the list of phases when unknown
    key = json.dumps(model.to_dict(), sort_keys=True)
    eq = _derive_cached(key, phase, _Holder(model))
    for k in [k for k, (ref, _) in _BY_OBJECT.items() if ref() is None]:
        del _BY_OBJECT[k]
    _BY_OBJECT[(id(model), phase)] = (weakref.ref(model), eq)
    return eq


_BY_OBJECT: dict = {}
"""(id(model), phase) -> (weak reference to the model, PhaseEquations)."""


class _Holder:
    """Carries the model through the lru_cache without taking part in the key."""

    def __init__(self, model):
        self.model = model

    def __hash__(self):
        return 0

    def __eq__(self, other):
        return True


@functools.lru_cache(maxsize=64)
def _derive_cached(key: str, phase: str, holder: _Holder) -> PhaseEquations:
    path = _cache_path(key, phase)
    if path is not None and path.is_file():
        try:
            return _load(holder.model, phase, path)
        except Exception:  # a stale or damaged cache entry is rebuilt, never trusted
            pass
    eq = _derive(holder.model, phase)
    if path is not None:
        _save(eq, path)
    return eq


_FUNCTIONS = ("implicit", "mass_fn", "forcing_fn", "accel_fn", "outputs_fn", "angles_fn", "points_fn")
CACHE_ENV = "GAITLADDER_CACHE_DIR"
"""Directory of cached derivations and compiled code (default ``$XDG_CACHE_HOME/gaitladder``); ``off`` disables."""


def cache_dir():
    """The cache directory (``GAITLADDER_CACHE_DIR``, else ``$XDG_CACHE_HOME/gaitladder``); None when set to ``off``."""
    import os
    from pathlib import Path
    base = os.environ.get(CACHE_ENV)
    if base == "off":
        return None
    return Path(base) if base else Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "gaitladder"


def _cache_path(key: str, phase: str):
    import hashlib
    from pathlib import Path
    from gaitladder import __version__
    root = cache_dir()
    if root is None:
        return None
    source = hashlib.sha256(Path(__file__).read_bytes()).hexdigest()  # a changed derivation never reads old entries
    digest = hashlib.sha256("|".join([key, phase, __version__, ca.__version__, sp.__version__, source]).encode())
    digest = digest.hexdigest()
    return root / f"derive-{digest[:32]}.json"


def _save(eq: PhaseEquations, path) -> None:
    """Store the compiled functions (best effort: an unwritable cache only costs the next derivation)."""
    import os
    import tempfile
    data = {name: getattr(eq, name).serialize() for name in _FUNCTIONS}
    data.update(coordinates=list(eq.coordinates), moment_joints=list(eq.moment_joints),
                point_names=list(eq.point_names))
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "w") as fh:
            json.dump(data, fh)
        os.replace(tmp, path)
    except OSError:
        pass


def _load(model: ModelDescription, phase: str, path) -> PhaseEquations:
    data = json.loads(path.read_text())
    if tuple(data["coordinates"]) != model.free_segments(phase) or tuple(data["moment_joints"]) != model.moment_joints:
        raise ValueError("cache entry does not match the model")
    funcs = {name: ca.Function.deserialize(data[name]) for name in _FUNCTIONS}
    return PhaseEquations(model=model, phase=phase, coordinates=tuple(data["coordinates"]),
                          moment_joints=tuple(data["moment_joints"]), point_names=tuple(data["point_names"]), **funcs)


def _sym(prefix, names):
    return tuple(sp.Symbol(f"{prefix}_{n}", real=True) for n in names)


def _chains(model: ModelDescription):
    """For each segment k: list of (ancestor a, vector in a's frame from a's joint toward k's COM), root first."""
    by_name = {s.name: s for s in model.segments}
    chains = {}
    for s in model.segments:
        path = []
        child = s
        while child.parent is not None:
            path.append((child.parent, child.joint_position_in_parent_m))
            child = by_name[child.parent]
        chains[s.name] = list(reversed(path)) + [(s.name, s.com_m)]
    return chains


def _lagrange(model: ModelDescription, phase: str) -> dict:
    """Lagrange's equations of ``model`` in ``phase`` (sympy): symbols, mass matrix and forcing."""
    locked = model.phase(phase).locked_rad
    free = model.free_segments(phase)
    joints = model.moment_joints
    q, qd, qdd = _sym("theta", free), _sym("omega", free), _sym("alpha", free)
    tau = _sym("tau", joints)
    theta = {n: (q[free.index(n)] if n in free else sp.Float(locked[n])) for n in model.segment_names}
    segs = {s.name: s for s in model.segments}
    chains = _chains(model)
    g = model.gravity_mps2

    # Mass matrix in closed form: M_ab = sum_k m_k p_ak . R(theta_b - theta_a) p_bk (+ I_a on the diagonal).
    n = len(free)
    mass = sp.zeros(n, n)
    for i, a in enumerate(free):
        for j, b in enumerate(free):
            c_ab = s_ab = 0.0
            for k, chain in chains.items():
                va = dict(chain).get(a)
                vb = dict(chain).get(b)
                if va is None or vb is None:
                    continue
                m_k = segs[k].mass_kg
                c_ab += m_k * (va[0] * vb[0] + va[1] * vb[1])
                s_ab += m_k * (va[0] * vb[1] - va[1] * vb[0])
            d = theta[b] - theta[a]
            entry = sp.Float(c_ab) * sp.cos(d) - sp.Float(s_ab) * sp.sin(d) if i != j else sp.Float(c_ab)
            if i == j:
                entry += sp.Float(segs[a].inertia_kgm2)
            mass[i, j] = entry

    # Potential energy V = g sum_k m_k y_k.
    com = {k: _position(chains[k], theta, model.root_origin_m) for k in model.segment_names}
    potential = sum(g * segs[k].mass_kg * com[k][1] for k in model.segment_names)

    # Generalised forces of the joint moments: tau acts +1 on the child, -1 on the parent.
    qdvec = sp.Matrix(qd)
    work_rate = sum(t * (theta[s.name] - theta[s.parent]) for t, s in
                    zip(tau, (s for s in model.segments if s.actuated)))
    gen_force = sp.Matrix([sp.diff(work_rate, qi) for qi in q])

    # Lagrange: d/dt(dT/dq') - dT/dq + dV/dq = Q  with T = 1/2 q'^T M q'.
    kinetic = (qdvec.T * mass * qdvec)[0, 0] / 2
    mqd = mass * qdvec
    mdot_qd = sp.Matrix([sum(sp.diff(mqd[i], q[k]) * qd[k] for k in range(n)) for i in range(n)])
    dT_dq = sp.Matrix([sp.diff(kinetic, qi) for qi in q])
    dV_dq = sp.Matrix([sp.diff(potential, qi) for qi in q])
    forcing = sp.Matrix([sp.expand(gen_force[i] - mdot_qd[i] + dT_dq[i] - dV_dq[i]) for i in range(n)])

    return {"q": q, "qd": qd, "qdd": qdd, "tau": tau, "mass": mass, "forcing": forcing, "theta": theta}


def _derive(model: ModelDescription, phase: str) -> PhaseEquations:
    sym = _lagrange(model, phase)
    free = model.free_segments(phase)
    joints = model.moment_joints
    q, qd, tau, mass, forcing, theta = (sym[k] for k in ("q", "qd", "tau", "mass", "forcing", "theta"))
    n = len(free)
    # ---- compile to CasADi
    cq, cqd, cqdd = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("qdd", n)
    ctau = ca.SX.sym("tau", len(joints))
    subs = {**dict(zip(q, ca.vertsplit(cq))), **dict(zip(qd, ca.vertsplit(cqd))),
            **dict(zip(tau, ca.vertsplit(ctau)))}
    to_ca = _SympyToCasadi(subs)
    c_mass = ca.SX(n, n)
    for i in range(n):
        for j in range(n):
            c_mass[i, j] = to_ca(mass[i, j])
    c_forcing = ca.vertcat(*[to_ca(e) for e in forcing])
    mass_fn = ca.Function("mass_matrix", [cq], [c_mass], ["q"], ["M"])
    forcing_fn = ca.Function("forcing", [cq, cqd, ctau], [c_forcing], ["q", "qd", "tau"], ["f"])
    implicit = ca.Function("implicit", [cq, cqd, cqdd, ctau], [ca.mtimes(c_mass, cqdd) - c_forcing],
                           ["q", "qd", "qdd", "tau"], ["residual"])
    mq, mqd_, mtau = ca.MX.sym("q", n), ca.MX.sym("qd", n), ca.MX.sym("tau", len(joints))
    accel = ca.solve(mass_fn(mq), forcing_fn(mq, mqd_, mtau), "qr")
    accel_fn = ca.Function("accelerations", [mq, mqd_, mtau], [accel], ["q", "qd", "tau"], ["qdd"])

    c_theta = {k: (to_ca(v) if k in free else float(v)) for k, v in theta.items()}
    angles_fn = ca.Function("angles", [cq], [ca.vertcat(*[c_theta[k] for k in model.segment_names])])
    outputs_fn, points_fn, point_names = _kinematic_functions(model, c_theta, cq, cqd, cqdd, n)
    eq = PhaseEquations(
        model=model, phase=phase, coordinates=free, moment_joints=joints, implicit=implicit, mass_fn=mass_fn, forcing_fn=forcing_fn,
        accel_fn=accel_fn, outputs_fn=outputs_fn, angles_fn=angles_fn, points_fn=points_fn,
        point_names=point_names)
    eq.__dict__["_symbolic"] = sym  # already derived: keep it for printing
    return eq


def _rot(angle, v, lib):
    c, s = lib.cos(angle), lib.sin(angle)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1])


def _position(chain, theta, origin):
    x, y = sp.Float(origin[0]), sp.Float(origin[1])
    for seg, vec in chain:
        dx, dy = _rot(theta[seg], vec, sp)
        x, y = x + dx, y + dy
    return (x, y)


def _kinematic_functions(model, c_theta, cq, cqd, cqdd, n):
    """World points, GRF, COP moment, COM and energies as CasADi functions of the free coordinates."""
    segs = model.segments
    joint_pos = {}
    points, names = [], []
    com_pos, omega, alpha = {}, {}, {}
    for s in segs:
        if s.parent is None:
            jp = (ca.SX(model.root_origin_m[0]), ca.SX(model.root_origin_m[1]))
        else:
            px, py = joint_pos[s.parent]
            dx, dy = _rot(c_theta[s.parent], s.joint_position_in_parent_m, ca)
            jp = (px + dx, py + dy)
        joint_pos[s.name] = jp
        cx, cy = _rot(c_theta[s.name], s.com_m, ca)
        com_pos[s.name] = ca.vertcat(jp[0] + cx, jp[1] + cy)
        points += [ca.vertcat(*jp), com_pos[s.name]]
        names += [f"{s.name}.joint", f"{s.name}.com"]
        for label, v in s.points_m.items():
            vx, vy = _rot(c_theta[s.name], v, ca)
            points.append(ca.vertcat(jp[0] + vx, jp[1] + vy))
            names.append(f"{s.name}.{label}")
        th = ca.SX(c_theta[s.name]) if isinstance(c_theta[s.name], float) else c_theta[s.name]
        omega[s.name] = ca.jtimes(th, cq, cqd) if n else ca.SX(0)
        alpha[s.name] = ca.jtimes(omega[s.name], ca.vertcat(cq, cqd), ca.vertcat(cqd, cqdd)) if n else ca.SX(0)
    g = model.gravity_mps2
    grf = ca.SX.zeros(2)
    cop_moment = ca.SX(0)
    kinetic = ca.SX(0)
    potential = ca.SX(0)
    com_total = ca.SX.zeros(2)
    ox, oy = model.root_origin_m
    for s in segs:
        r = com_pos[s.name]
        v = ca.jtimes(r, cq, cqd) if n else ca.SX.zeros(2)
        a = ca.jtimes(v, ca.vertcat(cq, cqd), ca.vertcat(cqd, cqdd)) if n else ca.SX.zeros(2)
        force = s.mass_kg * (a + ca.vertcat(0, g))  # = m (a - g_vec): the share of the GRF
        grf += force
        rx, ry = r[0] - ox, r[1] - oy
        cop_moment += rx * force[1] - ry * force[0] + s.inertia_kgm2 * alpha[s.name]
        kinetic += 0.5 * s.mass_kg * ca.dot(v, v) + 0.5 * s.inertia_kgm2 * omega[s.name] ** 2
        potential += s.mass_kg * g * r[1]
        com_total += s.mass_kg * r
    com_total /= model.total_mass_kg
    outputs = ca.vertcat(grf, cop_moment, com_total, kinetic, potential)
    outputs_fn = ca.Function("outputs", [cq, cqd, cqdd], [outputs], ["q", "qd", "qdd"], ["out"])
    points_fn = ca.Function("points", [cq], [ca.horzcat(*points)], ["q"], ["points"])
    return outputs_fn, points_fn, tuple(names)


OUTPUT_NAMES = ("grf_x_N", "grf_y_N", "cop_moment_Nm", "com_x_m", "com_y_m", "kinetic_energy_J",
                "potential_energy_J")
"""Rows of ``PhaseEquations.outputs_fn``. The centre of pressure is ``root_x + cop_moment / grf_y`` (m)."""


class _SympyToCasadi:
    """Convert sympy expressions (Add, Mul, Pow, sin, cos, numbers, symbols) to CasADi SX, sharing subtrees."""

    def __init__(self, subs):
        self.subs = subs
        self.memo = {}

    def __call__(self, expr):
        if expr in self.memo:
            return self.memo[expr]
        out = self._convert(expr)
        self.memo[expr] = out
        return out

    def _convert(self, e):
        if e.is_Symbol:
            return self.subs[e]
        if e.is_Number:
            return ca.SX(float(e))
        args = [self(a) for a in e.args]
        if e.is_Add:
            return functools.reduce(lambda x, y: x + y, args)
        if e.is_Mul:
            return functools.reduce(lambda x, y: x * y, args)
        if e.is_Pow:
            return args[0] ** args[1]
        if isinstance(e, sp.sin):
            return ca.sin(args[0])
        if isinstance(e, sp.cos):
            return ca.cos(args[0])
        raise TypeError(f"cannot convert {type(e).__name__} to CasADi")
