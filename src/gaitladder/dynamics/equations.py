"""Compiled equations of one model structure in one phase: the functions of the parameter vector ``p`` and their binding to a subject."""
from __future__ import annotations

from dataclasses import dataclass, field
import functools
from typing import Mapping

import casadi as ca
import numpy as np

from gaitladder.dynamics.linalg import ldl_solve
from gaitladder.frozen import FrozenMap

OUTPUT_NAMES = ("grf_x_N", "grf_y_N", "cop_moment_Nm", "com_x_m", "com_y_m", "kinetic_energy_J",
                "potential_energy_J")
"""Rows of ``PhaseEquations.outputs_fn``. The centre of pressure is ``root_x + cop_moment / grf_y`` (m)."""

PARAMETRIC_FUNCTIONS = ("implicit_p", "mass_p", "forcing_p", "accel_p", "outputs_p", "points_p", "angles")
"""The serialised functions of :class:`ParametricEquations` (``angles`` does not depend on ``p``)."""


@dataclass(frozen=True, eq=False)
class ParametricEquations:
    """The equations of every subject of one model structure in one phase; ``p`` (P,) is the LAST input of each function.

    Attributes
    ----------
    structure_key : str
        Hex digest of the structure, phase and derivation source.
    phase : str
    coordinates : tuple of str
        Names of ``q`` (n,): ``root_x``, ``root_y`` (m) first on a free base, then free segment angles (rad).
    moment_joints : tuple of str
        Names of ``tau`` (m,), N*m.
    parameter_names : tuple of str
        Names of ``p`` (P,); see :mod:`gaitladder.dynamics.parameters`.
    point_names : tuple of str
        Columns of ``points_p``.
    implicit_p : casadi.Function
        ``(q, qd, qdd, tau, p) -> M q'' - f`` (n,).
    mass_p, forcing_p : casadi.Function
        ``(q, p) -> M`` (n, n) and ``(q, qd, tau, p) -> f`` (n,).
    accel_p : casadi.Function
        ``(q, qd, tau, p) -> q''`` by a numerical QR solve (MX).
    outputs_p : casadi.Function
        ``(q, qd, qdd, p) ->`` the rows of :data:`OUTPUT_NAMES` (7,).
    points_p : casadi.Function
        ``(q, p) -> (2, len(point_names))`` world points, m.
    angles : casadi.Function
        ``q ->`` every segment angle (rad), in tree order.
    extra : mapping of str to casadi.Function
        Further functions of the phase (e.g. contact constraints), each with ``p`` last.
    """

    structure_key: str
    phase: str
    coordinates: tuple
    moment_joints: tuple
    parameter_names: tuple
    point_names: tuple
    implicit_p: ca.Function
    mass_p: ca.Function
    forcing_p: ca.Function
    accel_p: ca.Function
    outputs_p: ca.Function
    points_p: ca.Function
    angles: ca.Function
    extra: Mapping = field(default_factory=FrozenMap)

    @functools.cached_property
    def accel_sx_p_fn(self) -> ca.Function:
        """``(q, qd, tau, p) -> q''`` as one straight-line SX function (LDL^T solves; with contacts, of the KKT system), for C code."""
        n, m, P = len(self.coordinates), len(self.moment_joints), len(self.parameter_names)
        q, qd, tau, p = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("tau", m), ca.SX.sym("p", P)
        if "contact_kkt_sx_p" in self.extra:  # a contact phase: the constrained accelerations
            qdd = self.extra["contact_kkt_sx_p"](q, qd, tau, p)[0]
        else:
            qdd = ldl_solve(self.mass_p(q, p), self.forcing_p(q, qd, tau, p))
        return ca.Function("accelerations_sx_p", [q, qd, tau, p], [qdd], ["q", "qd", "tau", "p"], ["qdd"])

    @functools.cached_property
    def lumped(self) -> "LumpedEquations":
        """The per-point functions with their ``p``-only subexpressions taken out: see :class:`LumpedEquations`."""
        return lump_parameters(self)

    def to_json(self) -> dict:
        data = {name: getattr(self, name).serialize() for name in PARAMETRIC_FUNCTIONS}
        data["extra"] = {k: f.serialize() for k, f in self.extra.items()}
        data.update(structure_key=self.structure_key, phase=self.phase, coordinates=list(self.coordinates),
                    moment_joints=list(self.moment_joints), parameter_names=list(self.parameter_names),
                    point_names=list(self.point_names))
        return data

    @classmethod
    def from_json(cls, data: dict) -> "ParametricEquations":
        funcs = {name: ca.Function.deserialize(data[name]) for name in PARAMETRIC_FUNCTIONS}
        extra = FrozenMap({k: ca.Function.deserialize(v) for k, v in data.get("extra", {}).items()})
        return cls(structure_key=data["structure_key"], phase=data["phase"],
                   coordinates=tuple(data["coordinates"]), moment_joints=tuple(data["moment_joints"]),
                   parameter_names=tuple(data["parameter_names"]), point_names=tuple(data["point_names"]),
                   extra=extra, **funcs)


@dataclass(frozen=True, eq=False)
class PhaseEquations:
    """Derived and compiled equations of one model (one subject) in one phase.

    The bound functions below have the subject's parameter vector folded in as
    constants; the ``*_p`` functions (shared by every subject of the structure)
    take it as their last input.

    Attributes
    ----------
    model : ModelDescription
    phase : str
    coordinates : tuple of str
        Names of ``q``: ``root_x``, ``root_y`` (m) first on a free base, then the free segments, whose
        angles (rad) follow in this order; ``n = len(coordinates)``.
    moment_joints : tuple of str
        Joints whose moments (N*m) form ``tau``; ``m = len(moment_joints)``.
    implicit : casadi.Function
        ``(q, qd, qdd, tau) -> M q'' - f`` (n,): the unconstrained part; in a contact phase the
        residual with the multipliers is :attr:`contact_implicit`.
    mass_fn, forcing_fn : casadi.Function
        ``q -> M`` (n, n), kg*m^2, and ``(q, qd, tau) -> f`` (n,), N*m: generalised forces minus
        velocity and gravity terms.
    accel_fn : casadi.Function
        ``(q, qd, tau) -> q''`` by a numerical QR solve (an MX linear-solve node); in a contact phase
        of the KKT system, so these are the constrained accelerations.
    outputs_fn : casadi.Function
        ``(q, qd, qdd) -> [grf_x_N, grf_y_N, cop_moment_Nm, com_x_m, com_y_m, kinetic_J, potential_J]``.
    angles_fn : casadi.Function
        ``q -> all segment angles`` (rad), in ``model.segment_names`` order.
    points_fn : casadi.Function
        ``q -> (2, P)`` world positions (m) of every joint, centre of mass and landmark, named by ``point_names``.
    point_names : tuple of str
        ``"<segment>.<point>"``; ``<point>`` is ``joint``, ``com`` or a landmark name.
    params : ndarray, shape (P,)
        The subject's parameter vector (SI units of each name).
    parameter_names : tuple of str
    structure_key : str
        Equal for every subject of the same model structure and phase.
    parametric : ParametricEquations
        The shared functions of ``p``.
    """

    model: object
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
    params: np.ndarray
    parameter_names: tuple
    structure_key: str
    parametric: ParametricEquations

    @property
    def n(self) -> int:
        return len(self.coordinates)

    # ---- the shared functions of p (interface: identical objects for every subject of the structure)
    @property
    def implicit_p(self) -> ca.Function:
        return self.parametric.implicit_p

    @property
    def mass_p(self) -> ca.Function:
        return self.parametric.mass_p

    @property
    def forcing_p(self) -> ca.Function:
        return self.parametric.forcing_p

    @property
    def accel_p(self) -> ca.Function:
        return self.parametric.accel_p

    @property
    def accel_sx_p_fn(self) -> ca.Function:
        return self.parametric.accel_sx_p_fn

    @property
    def outputs_p(self) -> ca.Function:
        return self.parametric.outputs_p

    @property
    def points_p(self) -> ca.Function:
        return self.parametric.points_p

    # ---- symbolic forms, for printing (derived on demand: a cached derivation has only the compiled functions)
    @functools.cached_property
    def _symbolic(self) -> dict:
        from gaitladder.dynamics.lagrange import numeric_symbolic
        return numeric_symbolic(self.model, self.phase)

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
    def mass_matrix(self):
        """``M(q)`` as a sympy Matrix (n, n), kg*m^2, with the subject's numbers."""
        return self._symbolic["mass"]

    @property
    def forcing(self):
        """``f(q, q', tau)`` as a sympy Matrix (n,), N*m, with the subject's numbers."""
        return self._symbolic["forcing"]

    def accelerations(self, q, qd, tau) -> np.ndarray:
        """Generalised accelerations, shape (n,), from ``M q'' = f`` (with contacts: the KKT system) by a numerical solve."""
        if self.contacts:
            return np.asarray(self.kkt_fn(q, qd, tau)[0]).ravel()
        m = np.asarray(self.mass_fn(q))
        f = np.asarray(self.forcing_fn(q, qd, tau)).ravel()
        return np.linalg.solve(m, f)

    # ---- contact phases (see gaitladder.dynamics.constraints)
    @property
    def contacts(self) -> tuple:
        """``"<segment>.<point>"`` of each contact of the phase (empty without contacts)."""
        from gaitladder.dynamics.constraints import contact_names
        return contact_names(self.model, self.phase)

    @property
    def multiplier_names(self) -> tuple:
        """Names of ``lambda`` (N), one per constraint row."""
        from gaitladder.dynamics.constraints import multiplier_names
        return multiplier_names(self.model, self.phase)

    @property
    def contact_output_names(self) -> tuple:
        """Rows of :attr:`contact_outputs_fn`."""
        from gaitladder.dynamics.constraints import contact_output_names
        return contact_output_names(self.model, self.phase)

    @functools.cached_property
    def _bound_extra(self) -> dict:
        return {name[:-2]: bind_function(fn, self.params, name[:-2]) for name, fn in self.parametric.extra.items()
                if fn.is_a("SXFunction")}

    def _contact_function(self, name: str) -> ca.Function:
        if name not in self._bound_extra:
            raise ValueError(f"phase {self.phase} of {self.model.name} has no contacts; {name} needs a contact phase")
        return self._bound_extra[name]

    @property
    def kkt_fn(self) -> ca.Function:
        """``(q, qd, tau) -> (qdd (n,), lam (r,))``: accelerations and multipliers (N) of one KKT solve (SX, LDL^T)."""
        return self._contact_function("contact_kkt_sx")

    @property
    def contact_implicit(self) -> ca.Function:
        """``(q, qd, qdd, tau, lam) -> [M q'' + Phi_q^T lam - f; Phi_q q'' + (d/dt Phi_q) q']`` (n + r,)."""
        return self._contact_function("contact_implicit")

    @property
    def contact_outputs_fn(self) -> ca.Function:
        """``(q, qd, tau) ->`` per-contact GRF (N) and COP x (m), then total GRF and COP: :attr:`contact_output_names`."""
        return self._contact_function("contact_outputs")

    @property
    def impact_fn(self) -> ca.Function:
        """``(q, qd_minus) -> (qd_plus (n,), impulse (2C,))``: rigid plastic impact onto this phase's contacts.

        ``qd_plus`` has every contact at rest; ``impulse`` is the ground's impulse on the body at each contact
        (N*s; x0, y0, x1, y1, ...). For the ``"impact"`` reset of a transition into this phase.
        """
        return self._contact_function("contact_impact")

    @property
    def constraint_residuals_fn(self) -> ca.Function:
        """``(q, qd, anchors (2C,)) -> (position (2C,), velocity (2C,))`` residuals (m, m/s) of the contacts."""
        return self._contact_function("constraint_residuals")

    @functools.cached_property
    def accel_sx_fn(self) -> ca.Function:
        """``(q, qd, tau) -> q''`` as one straight-line SX function, for compiling to C.

        The same numerical solve of ``M q'' = f`` as :attr:`accel_fn`, written
        out as the operations of an LDL^T factorisation of ``M`` done at every
        call (never a symbolic inverse). ``M`` is symmetric positive definite
        (it is twice the kinetic energy form), so no pivoting is needed; the
        result agrees with ``accel_fn`` to rounding.
        """
        if "contact_kkt_sx_p" in self.parametric.extra:
            return bind_function(self.parametric.accel_sx_p_fn, self.params, "accelerations_sx")
        n, m = self.n, len(self.moment_joints)
        q, qd, tau = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("tau", m)
        qdd = ldl_solve(self.mass_fn(q), self.forcing_fn(q, qd, tau))
        return ca.Function("accelerations_sx", [q, qd, tau], [qdd], ["q", "qd", "tau"], ["qdd"])


@dataclass(frozen=True, eq=False)
class LumpedEquations:
    """``implicit_p``, ``outputs_p`` and ``accel_sx_p_fn`` of lumped parameters ``d = derived(p)`` instead of ``p``.

    Every subexpression of those functions that depends on ``p`` alone (a lumped inertia, a COM offset
    times a mass, ...) is one entry of ``d`` (D,), computed once per subject by ``derived``; the
    per-point functions then do only the work the constant-folded (bound) equations do, so an NLP whose
    parameters are ``d`` evaluates as fast as one with the subject's numbers folded in, and is still
    shared by every subject of the structure (the layout of ``d`` depends on the structure alone).

    Attributes
    ----------
    derived : casadi.Function
        ``p (P,) -> d (D,)``, the lumped parameters (SI units of products of the parameters).
    implicit : casadi.Function
        ``(q, qd, qdd, tau, d) -> M q'' - f`` (n,).
    outputs : casadi.Function
        ``(q, qd, qdd, d) ->`` the rows of :data:`OUTPUT_NAMES` (7,).
    accel : casadi.Function
        ``(q, qd, tau, d) -> q''`` (n,), straight-line SX.
    """

    derived: ca.Function
    implicit: ca.Function
    outputs: ca.Function
    accel: ca.Function

    def values(self, params) -> np.ndarray:
        """``d`` (D,) of the subject parameter vector ``params`` (P,)."""
        return np.asarray(self.derived(np.asarray(params, dtype=float)), dtype=float).ravel()


def lump_parameters(par: ParametricEquations) -> LumpedEquations:
    """Take the ``p``-only subexpressions out of ``par``'s per-point functions (one shared ``d`` for all three)."""
    n, m, P = len(par.coordinates), len(par.moment_joints), len(par.parameter_names)
    q, qd, qdd, tau, p = (ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("qdd", n), ca.SX.sym("tau", m),
                          ca.SX.sym("p", P))
    exprs = [par.implicit_p(q, qd, qdd, tau, p), par.outputs_p(q, qd, qdd, p), par.accel_sx_p_fn(q, qd, tau, p)]
    # extract_trivial: a bare p entry becomes an entry of d too, so nothing below depends on p.
    body, syms, parts = ca.extract_parametric(exprs, p, {"extract_trivial": True, "prefix": "d_"})
    d = ca.vertcat(*syms) if syms else ca.SX.sym("d", 0)
    values = ca.vertcat(*parts) if parts else ca.SX(0, 1)
    return LumpedEquations(
        derived=ca.Function("lumped_parameters", [p], [values], ["p"], ["d"]),
        implicit=ca.Function("implicit_d", [q, qd, qdd, tau, d], [body[0]], ["q", "qd", "qdd", "tau", "d"],
                             ["residual"]),
        outputs=ca.Function("outputs_d", [q, qd, qdd, d], [body[1]], ["q", "qd", "qdd", "d"], ["out"]),
        accel=ca.Function("accelerations_sx_d", [q, qd, tau, d], [body[2]], ["q", "qd", "tau", "d"], ["qdd"]))


def bind_function(fn_p: ca.Function, params: np.ndarray, name: str) -> ca.Function:
    """``fn_p`` (SX, ``p`` last) with ``params`` folded in as constants: an SX function of the other inputs."""
    k = fn_p.n_in() - 1
    ins = [ca.SX.sym(fn_p.name_in(i), fn_p.sparsity_in(i)) for i in range(k)]
    outs = fn_p.call(ins + [ca.SX(ca.DM(params))])
    return ca.Function(name, ins, outs, fn_p.name_in()[:k], fn_p.name_out())


def _frozen_array(values) -> np.ndarray:
    arr = np.array(values, dtype=float)
    arr.setflags(write=False)
    return arr


def bind(par: ParametricEquations, model, params: np.ndarray) -> PhaseEquations:
    """The equations of ``par`` for the subject ``model`` with parameter vector ``params`` (P,)."""
    n, m = len(par.coordinates), len(par.moment_joints)
    mass_fn = bind_function(par.mass_p, params, "mass_matrix")
    forcing_fn = bind_function(par.forcing_p, params, "forcing")
    mq, mqd, mtau = ca.MX.sym("q", n), ca.MX.sym("qd", n), ca.MX.sym("tau", m)
    if "contact_kkt_p" in par.extra:  # constrained accelerations: the KKT solve with the numbers as constants
        accel = par.accel_p(mq, mqd, mtau, ca.DM(params))
    else:
        accel = ca.solve(mass_fn(mq), forcing_fn(mq, mqd, mtau), "qr")
    accel_fn = ca.Function("accelerations", [mq, mqd, mtau], [accel], ["q", "qd", "tau"], ["qdd"])
    return PhaseEquations(
        model=model, phase=par.phase, coordinates=par.coordinates, moment_joints=par.moment_joints,
        implicit=bind_function(par.implicit_p, params, "implicit"), mass_fn=mass_fn, forcing_fn=forcing_fn,
        accel_fn=accel_fn, outputs_fn=bind_function(par.outputs_p, params, "outputs"), angles_fn=par.angles,
        points_fn=bind_function(par.points_p, params, "points"), point_names=par.point_names,
        params=_frozen_array(params), parameter_names=par.parameter_names,
        structure_key=par.structure_key, parametric=par)


__all__ = ["OUTPUT_NAMES", "LumpedEquations", "ParametricEquations", "PhaseEquations", "bind", "bind_function"]
