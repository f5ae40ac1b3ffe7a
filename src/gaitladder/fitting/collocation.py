"""Tracking fits: the initial state and joint-moment nodes whose forward simulation tracks a reference, by direct collocation or single shooting with IPOPT.

The paper's problem (section 2): choose the initial angles and angular
velocities of the free segments and the moment nodes of every joint so that the
forward simulation tracks the reference segment angles and velocities, with a
penalty on knee hyperextension. We solve it with CasADi/IPOPT and exact
derivatives:

``collocation`` (default)
    Direct collocation (Hermite-Simpson, separated form) with the *implicit* equations of motion
    ``M(q) q'' - f(q, q', tau) = 0`` as constraints: states and accelerations
    at every mesh point are decision variables, so no mass-matrix solve is
    differentiated.
``shooting``
    Single shooting over the paper's own variables (initial state + nodes),
    fixed-step RK4 of the explicit dynamics inside CasADi.

Models with heel rise (4, 5) are solved as two phases, ``foot_flat`` then
``heel_rise``, with the switch time a decision variable: the centre of pressure
must stay behind the metatarsal head (MTP) in foot flat and reach it at the
switch, the foot starts to rotate from rest, and the heel stays above the
ground afterwards -- exactly the simulator's event rule.

Cost (all terms are time averages over the window, trapezoidal quadrature):

* each segment's angle error divided by ``s_q`` and its velocity error by
  ``s_qd``, where ``s_q`` (``s_qd``) is the standard deviation over time of
  that segment's reference angle (velocity), floored at 0.5 deg (10 deg/s) --
  so an error the size of the segment's own typical excursion counts 1, angle
  and velocity count alike, and a segment whose reference hardly moves (the
  vertical HAT) is held to a fraction of a degree;
* ``moment_weight`` times the squared difference from the reference (Winter's)
  moments divided by ``body mass * 1 N*m/kg``: the regulariser that keeps the
  ill-posed tracking problem near physiological moments (issue 3; chosen by
  the sweep in ``benchmarks/moment_weight_sweep.py``);
* ``hyperextension_weight`` times the squared knee hyperextension in units of
  0.5 deg;
* ``weighting="progressive"`` multiplies the tracking terms by ``1 + 2 t/T``
  (the paper's suggestion that later errors should count more).

Global + local, as the paper's scatter search followed by a local NLP solver:
``starts`` seeded trial points around the initial guess (Winter's moments, or
for Models 4-5 the foot-flat solution) are each scored by a forward simulation
with the plain simulator and the same cost, and the collocation solver starts
from the best ``refine`` of them (each to a loose tolerance, the best then to
the final one). Every result is re-simulated by the
plain simulator and the largest angle deviation from the optimiser's
trajectory is reported; when it exceeds ``RESIM_TOLERANCE_DEG`` the collocation
mesh is doubled (up to ``MAX_INTERVALS``) and the fit solved again.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
import math
import time
from typing import Callable

import casadi as ca
import numpy as np
from scipy.interpolate import CubicSpline

from gaitladder.dynamics.actuation import (MomentSchedule, bspline_design, coefficients_from_nodes, node_times, not_a_knot_rows,
                        spline_basis)
from gaitladder.conventions import DEG_PER_RAD, joint_angles_from_segment_angles
from gaitladder.dynamics.lagrange import derive
from gaitladder.model.description import ModelDescription
from gaitladder.reference.gait_table import ModelReference
from gaitladder.simulation.simulator import InitialState, SimulationResult, simulate

METHODS = ("collocation", "shooting")
WEIGHTINGS = ("uniform", "progressive")
KNEES = (("stance_knee", "stance_thigh", "stance_shank"), ("swing_knee", "swing_thigh", "swing_shank"))
SWITCH_SPAN = 2
"""Mesh intervals the free switch time may move in before the mesh is re-split around it."""
MAX_INTERVALS = 240
"""Finest mesh the automatic refinement goes to (intervals over the window)."""
RESIM_TOLERANCE_DEG = 0.1
"""Largest allowed angle deviation (deg) between the optimiser's trajectory and its re-simulation."""


@dataclass(frozen=True)
class FitOptions:
    """Options of a tracking fit (see the module docstring for the cost).

    Attributes
    ----------
    method : {"collocation", "shooting"}
    seed : int
        Seed of the multi-start perturbations.
    starts : int
        Trial points of the global stage (>= 1): trial 1 is the unperturbed initial
        guess, the others seeded perturbations of its moment nodes; each is scored
        by a forward simulation with the cost.
    refine : int
        How many of the best trial points the local (collocation) solver starts from.
    n_nodes : int
        Moment nodes per joint (the paper: 21).
    n_intervals : int
        Mesh intervals over the whole window (split between phases by duration).
    moment_weight : float or None
        Weight of the pull towards the reference moments (dimensionless); None:
        the model's swept default (:func:`default_moment_weight`), recorded in
        the result's options.
    hyperextension_weight : float
    weighting : {"uniform", "progressive"}
    tol : float
        IPOPT tolerance of the final solve.
    max_iter : int
    perturbation : float
        Size of the multi-start perturbation, as a fraction of each quantity's scale.
    refine_mesh : bool
        Double the mesh and solve again while the re-simulation deviates more than
        ``RESIM_TOLERANCE_DEG`` (up to ``MAX_INTERVALS``).
    track_stance_foot : bool
        Whether the stance foot angle is a tracking target. Off by default: the
        foot is held flat in foot flat while Winter's joint angles put it at
        about -5 deg there (see the README), so tracking it would only reward an
        early heel rise; its RMS is still reported.
    """

    method: str = "collocation"
    seed: int = 0
    starts: int = 16
    refine: int = 1
    n_nodes: int = 21
    n_intervals: int = 60
    moment_weight: float | None = None
    hyperextension_weight: float = 100.0
    weighting: str = "uniform"
    tol: float = 1e-8
    max_iter: int = 3000
    perturbation: float = 0.05
    track_stance_foot: bool = False
    refine_mesh: bool = True

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"unknown method {self.method!r}; choose collocation (default) or shooting")
        if self.weighting not in WEIGHTINGS:
            raise ValueError(f"unknown weighting {self.weighting!r}; choose uniform or progressive")
        if not (isinstance(self.starts, int) and self.starts >= 1):
            raise ValueError(f"starts must be an integer >= 1, got {self.starts!r}")
        if not (isinstance(self.refine, int) and 1 <= self.refine):
            raise ValueError(f"refine must be an integer >= 1, got {self.refine!r}")
        if not (isinstance(self.n_nodes, int) and self.n_nodes >= 4):
            raise ValueError(f"n_nodes must be an integer >= 4, got {self.n_nodes!r}")
        if (self.moment_weight is not None and self.moment_weight < 0) or self.hyperextension_weight < 0:
            raise ValueError("weights must be >= 0")


@dataclass(frozen=True)
class FitResult:
    """A fitted model and its checks.

    Attributes
    ----------
    model : ModelDescription
    reference : ModelReference
    options : FitOptions
    initial : InitialState
        Fitted initial angles (rad) and velocities (rad/s).
    moments : MomentSchedule
        Fitted moment nodes (N*m).
    simulation : SimulationResult
        The plain simulator's run of ``initial`` and ``moments`` (all metrics are computed on it).
    optimiser_t_s : ndarray, shape (P,)
        Mesh times of the optimiser's trajectory, s.
    optimiser_angles_rad : ndarray, shape (P, S)
        The optimiser's segment angles at the mesh times.
    angle_rms_deg, velocity_rms_dps : dict of str to float
        RMS error of each segment's angle (deg) / angular velocity (deg/s) against the reference.
    moment_rms_nm : dict of str to float
        RMS difference of each joint moment from the reference (Winter's) moment, N*m.
    grf_rms_bw_pct : dict of str to float
        RMS error of the GRF components ``x`` and ``y`` against the reference, % body weight.
    cost : float
    status : str
        IPOPT's return status of the final solve.
    success : bool
    iterations : int
        IPOPT iterations summed over all solves.
    wall_time_s : float
    resim_max_deviation_deg : float
        Largest angle difference between the optimiser's trajectory and the re-simulation.
    switch_time_s : float or None
        The optimiser's heel-rise time (two-phase problems).
    heel_rise_time_s : float or None
        The re-simulation's heel-rise event time.
    start_costs : tuple of float
        Cost of each trial point of the global stage (forward simulation; inf where it failed).
    phase_held : str or None
        The phase held throughout, when the fit was asked to hold one.
    warnings : tuple of str
    """

    model: ModelDescription
    reference: ModelReference
    options: FitOptions
    initial: InitialState
    moments: MomentSchedule
    simulation: SimulationResult
    optimiser_t_s: np.ndarray
    optimiser_angles_rad: np.ndarray
    angle_rms_deg: dict
    velocity_rms_dps: dict
    moment_rms_nm: dict
    grf_rms_bw_pct: dict
    cost: float
    status: str
    success: bool
    iterations: int
    wall_time_s: float
    resim_max_deviation_deg: float
    switch_time_s: float | None
    heel_rise_time_s: float | None
    start_costs: tuple
    phase_held: str | None
    warnings: tuple = field(default_factory=tuple)


# --------------------------------------------------------------------------- problem construction


MIN_ANGLE_SCALE_RAD = 0.5 / DEG_PER_RAD
"""Floor of a segment's angle-error scale (0.5 deg), for segments whose reference hardly moves (the HAT)."""
MIN_VELOCITY_SCALE_RPS = 10.0 / DEG_PER_RAD
"""Floor of a segment's velocity-error scale (10 deg/s)."""


@dataclass(frozen=True)
class _Scales:
    """Variable scales (q rad, qd rad/s, qdd rad/s^2, tau N*m) and per-segment error scales (S,)."""

    q: float
    qd: float
    qdd: float
    tau: float
    s_q: ca.DM
    s_qd: ca.DM


def full_selection(model: ModelDescription, eq) -> tuple[np.ndarray, np.ndarray]:
    """(S, n) selection and (S,) offset (rad) so that all segment angles = sel @ q + offset in ``eq``'s phase."""
    locked = model.phase(eq.phase).locked_rad
    names = model.segment_names
    sel, off = np.zeros((len(names), eq.n)), np.zeros(len(names))
    for i, s in enumerate(names):
        if s in eq.coordinates:
            sel[i, eq.coordinates.index(s)] = 1.0
        else:
            off[i] = locked[s]
    return sel, off


def cost_scales(model: ModelDescription, reference: ModelReference) -> _Scales:
    """Decision-variable scales and the per-segment error scales of the cost (:func:`error_scales`)."""
    s_q, s_qd = error_scales(reference)
    return _Scales(q=1.0, qd=5.0, qdd=50.0, tau=float(model.total_mass_kg), s_q=ca.DM(s_q), s_qd=ca.DM(s_qd))


def tracked_mask(model: ModelDescription, opts: FitOptions) -> np.ndarray:
    """(S,) 1 for every segment whose angle and rate are tracking targets, 0 for the untracked stance foot."""
    foot = _stance_foot(model)
    return np.array([0.0 if (s == foot and not opts.track_stance_foot) else 1.0 for s in model.segment_names])


def point_cost_function(model: ModelDescription, reference: ModelReference, opts: FitOptions) -> ca.Function:
    """SX function of one time point: (full angles (S,), full rates (S,), tau (m,), reference column (2S+m,), t) -> integrand.

    The integrand of the cost in the module docstring; every transcription
    integrates this same function over time.
    """
    names = model.segment_names
    S, m, sc = len(names), len(model.moment_joints), cost_scales(model, reference)
    track = tracked_mask(model, opts)
    qf, qdf = ca.SX.sym("qf", S), ca.SX.sym("qdf", S)
    tau, ref, t = ca.SX.sym("tau", m), ca.SX.sym("ref", 2 * S + m), ca.SX.sym("t")
    tr = ca.DM(track)
    err = ca.sumsqr(tr * (qf - ref[:S]) / sc.s_q) + ca.sumsqr(tr * (qdf - ref[S:2 * S]) / sc.s_qd)
    if opts.weighting == "progressive":
        err = err * (1.0 + 2.0 * t / reference.duration_s)
    reg = opts.moment_weight * ca.sumsqr((tau - ref[2 * S:]) / sc.tau) if m else 0
    hyper = 0
    for _, thigh, shank in KNEES:
        if thigh in names and shank in names:
            flex = joint_angles_from_segment_angles(0.0, qf[names.index(thigh)], qf[names.index(shank)])["knee_flexion"]
            hyper += ca.fmax(-flex, 0) ** 2 / MIN_ANGLE_SCALE_RAD ** 2
    integrand = err / float(track.sum()) + reg / max(m, 1) + opts.hyperextension_weight * hyper
    return ca.Function("cost_point", [qf, qdf, tau, ref, t], [integrand])


@dataclass(frozen=True)
class _Guess:
    """An initial guess as full-model trajectories (every segment) on a time grid.

    ``t_s`` (P,), ``angles_rad``/``velocities_rps``/``accelerations_rps2`` (P, S),
    ``nodes_nm`` (K, m), ``switch_time_s`` (two-phase problems).
    """

    t_s: np.ndarray
    angles_rad: np.ndarray
    velocities_rps: np.ndarray
    accelerations_rps2: np.ndarray
    nodes_nm: np.ndarray
    switch_time_s: float | None

    def at(self, t):
        def f(a):
            return np.column_stack([np.interp(t, self.t_s, a[:, i]) for i in range(a.shape[1])])
        return f(self.angles_rad), f(self.velocities_rps), f(self.accelerations_rps2)


def _reference_guess(reference: ModelReference, n_nodes: int, switch_time_s: float | None) -> _Guess:
    t = reference.t_s
    acc = np.gradient(reference.velocities_rps, t, axis=0)
    nodes = reference.at(node_times(reference.duration_s, n_nodes))[2]
    return _Guess(t_s=t, angles_rad=reference.angles_rad, velocities_rps=reference.velocities_rps,
                  accelerations_rps2=acc, nodes_nm=nodes, switch_time_s=switch_time_s)


class _Transcription:
    """Builds the Hermite-Simpson NLP: decision vector, cost, constraints and its initial guess.

    The mesh is uniform in absolute time (``opts.n_intervals`` intervals of
    ``h = T / n_intervals``). In a two-phase problem the switch time lies in
    mesh interval ``switch_interval`` (``[J h, (J+1) h]``), which is split in
    two intervals of variable length, so only those points have a symbolic
    time; :func:`_solve_collocation` moves ``J`` when the switch reaches the
    end of its interval. The graph is CasADi MX with per-point SX functions
    mapped over the mesh, which keeps building the exact Hessian cheap.
    """

    def __init__(self, model: ModelDescription, reference: ModelReference, opts: FitOptions,
                 phases: tuple[str, ...], *, guess: _Guess, switch_interval: int | None = None):
        self.model, self.ref, self.opts, self.phases = model, reference, opts, phases
        self.T = reference.duration_s
        self.eqs = [derive(model, p) for p in phases]
        self.names = model.segment_names
        self.S = len(self.names)
        self.joints = model.moment_joints
        self.m = len(self.joints)
        self.K = opts.n_nodes
        self.sc = cost_scales(model, reference)
        self.track = tracked_mask(model, opts)
        self.free0 = self.eqs[0].coordinates
        self.two_phase = len(phases) == 2
        self.J_switch = switch_interval
        self.guess = guess
        self.TS = None
        # Reference as a spline in time usable with a symbolic time (the switch-interval points).
        self._ref_nodes = 73
        a_r, v_r, tau_r = reference.at(node_times(self.T, self._ref_nodes))
        self._ref_matrix = np.hstack([a_r, v_r, tau_r])  # (Kr, 2S + m)
        self.w = []  # decision-variable blocks
        self._point_cost = point_cost_function(model, reference, opts)
        self._build()

    def _selection(self, eq):
        return full_selection(self.model, eq)

    # -- helpers
    def _time(self, t):
        """A point time ``(const, coef)`` as a float, or as MX ``const + coef * t_switch``."""
        const, coef = t
        return const if coef == 0.0 else const + coef * self.TS

    def _columns(self, tk, matrix, basis):
        """``(basis(t) @ matrix).T`` at every point time: one numeric basis for the fixed times, MX for the others."""
        fixed = [i for i, t in enumerate(tk) if t[1] == 0.0]
        rows = basis(np.array([tk[i][0] for i in fixed]))
        rows[np.abs(rows) < 1e-14] = 0.0  # local bases: keep the Jacobian's sparsity
        num = ca.mtimes(ca.sparsify(ca.DM(rows)), matrix).T
        cols, k = [], 0
        for t in tk:
            if t[1] == 0.0:
                cols.append(num[:, k])
                k += 1
            else:
                cols.append(ca.mtimes(basis(self._time(t)), matrix).T)
        return ca.horzcat(*cols)

    def _ref_columns(self, tk):
        """Reference columns (2S + m, P) at the point times."""
        return self._columns(tk, ca.DM(self._ref_matrix),
                             lambda t: spline_basis(t, duration_s=self.T, n_nodes=self._ref_nodes))

    def _tau_columns(self, tk, coef):
        """Moments (m, P) at the point times from the B-spline coefficients (K+2, m): four non-zeros per point."""
        return self._columns(tk, coef, lambda t: bspline_design(t, duration_s=self.T, n_nodes=self.K))

    def _var(self, name, shape, lb, ub, x0):
        sym = ca.MX.sym(name, *shape)
        self.w.append((name, sym, np.broadcast_to(lb, shape).astype(float).copy(),
                       np.broadcast_to(ub, shape).astype(float).copy(), np.asarray(x0, dtype=float).reshape(shape)))
        return sym

    def _boundaries(self):
        """Interval boundary times of each phase (floats, and the MX switch time)."""
        N, T = self.opts.n_intervals, self.T
        h = T / N
        grid = [(h * k, 0.0) for k in range(N + 1)]
        if not self.two_phase:
            return [grid], None
        ts_guess = self._switch_guess(self.guess)
        J = self.J_switch
        lo, hi = self._switch_bracket()
        self.TS = self._var("t_switch", (1, 1), lo, hi, [[ts_guess]])
        ts = (0.0, 1.0)
        return [grid[:J + 1] + [ts], [ts] + grid[J + SWITCH_SPAN:]], ts_guess

    def _switch_bracket(self):
        """Bounds (s) of the switch time: inside mesh intervals J .. J + SWITCH_SPAN - 1."""
        h = self.T / self.opts.n_intervals
        return (self.J_switch + 0.02) * h, (self.J_switch + SWITCH_SPAN - 0.02) * h

    def _switch_guess(self, guess):
        lo, hi = self._switch_bracket()
        margin = 0.05 * (hi - lo)
        return float(np.clip(guess.switch_time_s, lo + margin, hi - margin))

    def _numeric_times(self, tk, ts):
        return np.array([c + k * (ts if k else 0.0) for c, k in tk])

    def initial_vector(self, guess: _Guess) -> np.ndarray:
        """The decision vector filled from ``guess`` (same layout as :meth:`vector`)."""
        ts = self._switch_guess(guess) if self.two_phase else None
        parts = []
        for name, sym, *_ in self.w:
            if name == "coef":
                parts.append((coefficients_from_nodes(self.K) @ guess.nodes_nm / self.sc.tau).ravel(order="F"))
            elif name == "t_switch":
                parts.append(np.array([ts]))
            else:
                kind, p = name.rstrip("0123456789"), int(name.lstrip("qd"))
                tk, eq = self.traj[p][0], self.traj[p][1]
                q0, qd0, qdd0 = self._state_guess(p, eq, self._numeric_times(tk, ts), guess)
                val = {"q": q0 / self.sc.q, "qd": qd0 / self.sc.qd, "qdd": qdd0 / self.sc.qdd}[kind]
                parts.append(val.ravel(order="F"))
        return np.concatenate(parts)

    # -- build
    def _build(self):
        sc = self.sc
        self.g, self.lbg, self.ubg = [], [], []
        # Moments as B-spline coefficients (local support keeps the KKT system sparse), tied to the
        # not-a-knot interpolant of the nodes by two linear constraints per joint.
        coef0 = coefficients_from_nodes(self.K) @ self.guess.nodes_nm
        coef = self._var("coef", (self.K + 2, self.m), -12.0, 12.0, coef0 / sc.tau) * sc.tau
        self._eq(ca.mtimes(ca.DM(not_a_knot_rows(self.K)), coef) / sc.tau)
        nodes = coef
        bounds, ts_guess = self._boundaries()
        self.J = 0
        self.traj = []  # per phase: (point times, eq, Q, QD, QDD)
        prev = None
        for p, (eq, edges) in enumerate(zip(self.eqs, bounds)):
            tk = []
            for i in range(len(edges) - 1):
                tk += [edges[i], ((edges[i][0] + edges[i + 1][0]) / 2, (edges[i][1] + edges[i + 1][1]) / 2)]
            tk.append(edges[-1])
            P, N = len(tk), len(edges) - 1
            Q, QD, QDD = self._state_vars(p, eq, self._numeric_times(tk, ts_guess))
            tau = self._tau_columns(tk, nodes)
            self._eq(eq.implicit.map(P)(Q, QD, QDD, tau) / sc.tau)
            times = [self._time(t) for t in edges]
            h = ca.horzcat(*[times[i + 1] - times[i] for i in range(N)])
            hn = ca.repmat(h, eq.n, 1)
            ia, im, ib = list(range(0, P - 1, 2)), list(range(1, P, 2)), list(range(2, P, 2))
            qa, qm, qb = Q[:, ia], Q[:, im], Q[:, ib]
            va, vm, vb = QD[:, ia], QD[:, im], QD[:, ib]
            aa, am, ab = QDD[:, ia], QDD[:, im], QDD[:, ib]
            self._eq((qm - (qa + qb) / 2 - hn / 8 * (va - vb)) / sc.q)
            self._eq((vm - (va + vb) / 2 - hn / 8 * (aa - ab)) / sc.qd)
            self._eq((qb - qa - hn / 6 * (va + 4 * vm + vb)) / sc.q)
            self._eq((vb - va - hn / 6 * (aa + 4 * am + ab)) / sc.qd)
            # Simpson weights per point, from the interval lengths.
            wpt = [0] * P
            for i in range(N):
                hi = times[i + 1] - times[i]
                for j, c in ((2 * i, 1.0), (2 * i + 1, 4.0), (2 * i + 2, 1.0)):
                    wpt[j] = wpt[j] + c * hi / 6
            weights = ca.horzcat(*wpt) / self.T
            if prev is not None:
                self._link(prev, eq, Q, QD)
            self._phase_constraints(p, eq, Q, QD, QDD)
            sel, off = self._selection(eq)
            qf = ca.mtimes(ca.DM(sel), Q) + ca.repmat(ca.DM(off), 1, P)
            qdf = ca.mtimes(ca.DM(sel), QD)
            integrand = self._point_cost.map(P)(qf, qdf, tau, self._ref_columns(tk),
                                                ca.horzcat(*[self._time(t) for t in tk]))
            self.J = self.J + ca.mtimes(integrand, weights.T)
            self.traj.append((tk, eq, Q, QD, QDD))
            prev = (eq, Q, QD)

    def _state_guess(self, p, eq, t_num, guess):
        idx = [self.names.index(s) for s in eq.coordinates]
        a0, v0, d0 = guess.at(t_num)
        q0, qd0, qdd0 = a0[:, idx].T, v0[:, idx].T, d0[:, idx].T
        if self.two_phase and p == 1:  # heel rise: the foot starts flat, at rest, and goes heel-up
            fi = eq.coordinates.index(self.model.foot_contact.segment)
            q0[fi, :] = np.minimum(q0[fi, :], 0.0)
        return q0, qd0, qdd0

    def _state_vars(self, p, eq, t_num):
        sc = self.sc
        n, P = eq.n, t_num.size
        q0, qd0, qdd0 = self._state_guess(p, eq, t_num, self.guess)
        ub = np.full((n, P), np.inf)
        if self.two_phase and p == 1:  # the heel stays above the ground
            ub[eq.coordinates.index(self.model.foot_contact.segment), :] = 0.0
        Q = self._var(f"q{p}", (n, P), -np.inf, ub, q0 / sc.q) * sc.q
        QD = self._var(f"qd{p}", (n, P), -np.inf, np.inf, qd0 / sc.qd) * sc.qd
        QDD = self._var(f"qdd{p}", (n, P), -np.inf, np.inf, qdd0 / sc.qdd) * sc.qdd
        return Q, QD, QDD

    def _eq(self, expr):
        self.g.append(ca.vec(expr))
        self.lbg.append(np.zeros(expr.numel()))
        self.ubg.append(np.zeros(expr.numel()))

    def _ineq(self, expr, lb, ub):
        self.g.append(ca.vec(expr))
        self.lbg.append(np.full(expr.numel(), lb))
        self.ubg.append(np.full(expr.numel(), ub))

    def _link(self, prev, eq, Q, QD):
        peq, PQ, PQD = prev
        for i, s in enumerate(eq.coordinates):
            if s in peq.coordinates:
                j = peq.coordinates.index(s)
                self._eq(Q[i, 0] - PQ[j, -1])
                self._eq((QD[i, 0] - PQD[j, -1]) / self.sc.qd)
            else:  # the newly free foot starts at its locked angle, at rest
                self._eq(Q[i, 0] - self.model.phase(peq.phase).locked_rad[s])
                self._eq(QD[i, 0] / self.sc.qd)

    def _phase_constraints(self, p, eq, Q, QD, QDD):
        """Foot flat: the COP stays behind the MTP and reaches it at the switch."""
        fc = self.model.foot_contact
        if not self.two_phase or fc is None or p != 0:
            return
        bw = self.model.total_mass_kg * self.model.gravity_mps2
        q, qd, qdd = ca.MX.sym("q", eq.n), ca.MX.sym("qd", eq.n), ca.MX.sym("qdd", eq.n)
        out = eq.outputs_fn(q, qd, qdd)
        gap_fn = ca.Function("cop_gap", [q, qd, qdd], [(out[2] - fc.mtp_m[0] * out[1]) / bw]).expand()
        gaps = gap_fn.map(Q.shape[1])(Q, QD, QDD)  # (x_cop - x_mtp) * F_y / BW, m
        last = Q.shape[1] - 1
        self._ineq(gaps[:, :last], -np.inf, 0.0)
        self._eq(gaps[:, last])

    def _full(self, eq, vec, velocity=False):
        """All segment angles (or velocities) from a phase's free coordinates (numeric)."""
        sel, off = self._selection(eq)
        out = sel @ np.asarray(vec, dtype=float).ravel()
        return out if velocity else out + off

    def nodes_from(self, vals) -> np.ndarray:
        """Node values (K, m), N*m, of the solution's moment spline."""
        design = bspline_design(node_times(self.T, self.K), duration_s=self.T, n_nodes=self.K)
        return design @ (vals["coef"] * self.sc.tau)

    # -- packing
    def vector(self):
        syms = ca.vertcat(*[ca.vec(s) for _, s, *_ in self.w])
        lb = np.concatenate([b.ravel(order="F") for _, _, b, _, _ in self.w])
        ub = np.concatenate([b.ravel(order="F") for _, _, _, b, _ in self.w])
        x0 = np.concatenate([x.ravel(order="F") for *_, x in self.w])
        return syms, lb, ub, x0

    def unpack(self, x):
        out, i = {}, 0
        for name, sym, *_ in self.w:
            n = sym.numel()
            out[name] = np.asarray(x[i:i + n]).reshape(sym.shape, order="F")
            i += n
        return out


# --------------------------------------------------------------------------- solving


def fit(model: ModelDescription, reference: ModelReference, *, options: FitOptions | None = None,
        phase: str | None = None, progress: Callable[[str], None] | None = None) -> FitResult:
    """Fit ``model`` to ``reference``.

    Parameters
    ----------
    model : ModelDescription
    reference : ModelReference
        From :func:`gaitladder.reference.gait_table.model_reference` for the same model.
    options : FitOptions, optional
        Defaults to ``FitOptions()``.
    phase : str, optional
        Hold one phase throughout (e.g. Model 4 with the heel never allowed to rise).
    progress : callable, optional
        Receives one-line progress messages.

    Returns
    -------
    FitResult
    """
    opts = options or FitOptions()
    if opts.moment_weight is None:
        opts = replace(opts, moment_weight=default_moment_weight(model))
    if reference.model.segment_names != model.segment_names:
        raise ValueError(f"reference is for {reference.model.name}, not {model.name}")
    phases = (phase,) if phase else tuple(_phase_sequence(model))
    for p in phases:
        model.phase(p)
    say = progress or (lambda msg: None)
    t_start = time.perf_counter()
    if opts.method == "collocation":
        solution = _solve_collocation(model, reference, opts, phases, say)
        result = _finish(model, reference, opts, phases, solution, time.perf_counter() - t_start, phase)
        while (opts.refine_mesh and result.resim_max_deviation_deg > RESIM_TOLERANCE_DEG
               and opts.n_intervals < MAX_INTERVALS):
            # The forward dynamics amplify discretisation error; a finer mesh is the fix.
            opts = replace(opts, n_intervals=min(2 * opts.n_intervals, MAX_INTERVALS))
            say(f"{model.name}: re-simulation deviates {result.resim_max_deviation_deg:.3g} deg; "
                f"refining the mesh to {opts.n_intervals} intervals")
            solution = _solve_collocation(model, reference, opts, phases, say)
            result = _finish(model, reference, opts, phases, solution, time.perf_counter() - t_start, phase)
    else:
        from gaitladder.fitting.shooting import solve_shooting
        solution = solve_shooting(model, reference, opts, phases, say)
        result = _finish(model, reference, opts, phases, solution, time.perf_counter() - t_start, phase)
    say(f"{model.name}: cost {result.cost:.4g}, re-simulation deviation {result.resim_max_deviation_deg:.3g} deg, "
        f"{result.wall_time_s:.1f} s")
    return result


DEFAULT_MOMENT_WEIGHTS = {"model1": 1.0e6, "model2": 1.0, "model3": 1.0, "model4": 1.0, "model5": 1.0}
"""Per-model moment weights used by ``reproduce`` and ``fit`` (from ``benchmarks/moment_weight_sweep.py``)."""


def default_moment_weight(model: ModelDescription) -> float:
    """The moment weight chosen for a paper model by the sweep; 1.0 for a user's own description."""
    return DEFAULT_MOMENT_WEIGHTS.get(model.name, 1.0)


def _stance_foot(model):
    return model.foot_contact.segment if model.foot_contact is not None else None


def _phase_sequence(model):
    seq = [model.phases[0].name]
    while (t := model.transition_from(seq[-1])) is not None:
        seq.append(t.to_phase)
    return seq


@dataclass(frozen=True)
class _Solution:
    """What a transcription hands back: the fitted variables and the optimiser's trajectory."""

    initial: InitialState
    nodes_nm: np.ndarray
    t_s: np.ndarray
    angles_rad: np.ndarray
    switch_time_s: float | None
    cost: float
    status: str
    success: bool
    iterations: int
    start_costs: tuple


def ipopt_solver(nlp, *, tol, max_iter, name="solver", **extra):
    """IPOPT through CasADi with the fit's settings (quiet, adaptive barrier, MUMPS); ``extra`` adds options."""
    return ca.nlpsol(name, "ipopt", nlp, {
        "ipopt.tol": tol, "ipopt.acceptable_tol": max(tol, 1e-6), "ipopt.max_iter": max_iter,
        "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
        "ipopt.mu_strategy": "adaptive", "ipopt.linear_solver": "mumps", **extra,
    })


class _Solver:
    """One compiled NLP (a transcription and its IPOPT solvers at loose and final tolerance)."""

    def __init__(self, tr: _Transcription, opts: FitOptions):
        self.tr = tr
        w, self.lb, self.ub, self.x0 = tr.vector()
        nlp = {"x": w, "f": tr.J, "g": ca.vertcat(*tr.g)}
        self.lbg, self.ubg = np.concatenate(tr.lbg), np.concatenate(tr.ubg)
        self.nlp = nlp
        self._solvers = {}
        self.opts = opts

    def solve(self, x0, *, tol):
        if tol not in self._solvers:
            self._solvers[tol] = ipopt_solver(self.nlp, tol=tol, max_iter=self.opts.max_iter)
        solver = self._solvers[tol]
        sol = solver(x0=x0, lbx=self.lb, ubx=self.ub, lbg=self.lbg, ubg=self.ubg)
        st = solver.stats()
        ok = bool(st["success"]) or st["return_status"] == "Solved_To_Acceptable_Level"
        return np.asarray(sol["x"]).ravel(), float(sol["f"]), st["return_status"], ok, st["iter_count"]


class _Collocation:
    """Direct collocation of one model: caches a compiled NLP per switch interval."""

    def __init__(self, model, reference, opts, phases, say):
        self.model, self.ref, self.opts, self.phases, self.say = model, reference, opts, phases, say
        self.two_phase = len(phases) == 2
        self.h = reference.duration_s / opts.n_intervals
        self._cache = {}
        self.iterations = 0

    def _solver(self, J, guess):
        if J not in self._cache:
            self._cache[J] = _Solver(_Transcription(self.model, self.ref, self.opts, self.phases, guess=guess,
                                                    switch_interval=J), self.opts)
        return self._cache[J]

    def solve(self, guess: _Guess, *, tol):
        """Solve from ``guess``; in two-phase problems move the switch interval until the switch is inside it."""
        if not self.two_phase:
            s = self._solver(None, guess)
            x, f, status, ok, it = s.solve(s.tr.initial_vector(guess), tol=tol)
            self.iterations += it
            return s.tr, x, f, status, ok
        N = self.opts.n_intervals
        top = N - SWITCH_SPAN
        J = int(np.clip(round(guess.switch_time_s / self.h) - SWITCH_SPAN // 2, 0, top))
        visited, step, last_move = set(), 1, 0
        while True:
            visited.add(J)
            s = self._solver(J, guess)
            x, f, status, ok, it = s.solve(s.tr.initial_vector(guess), tol=tol)
            self.iterations += it
            ts = float(s.tr.unpack(x)["t_switch"][0, 0])
            frac = (ts / self.h - J) / SWITCH_SPAN
            move = -1 if frac < 0.03 and J > 0 else (1 if frac > 0.97 and J < top else 0)
            if move == 0:
                return s.tr, x, f, status, ok
            # The switch sits at an end of its bracket: follow it, faster while it keeps going one way.
            step = step * 2 if move == last_move else 1
            nxt = int(np.clip(J + move * step, 0, top))
            if nxt in visited:
                nxt = J + move
                if nxt in visited or not 0 <= nxt <= top:
                    return s.tr, x, f, status, ok
            guess = _as_guess(s.tr, x)
            J, last_move = nxt, move


def _as_guess(tr: _Transcription, x) -> _Guess:
    """A solution of ``tr`` as full-model trajectories (for warm starts and extraction)."""
    vals = tr.unpack(x)
    sc = tr.sc
    ts = float(vals["t_switch"][0, 0]) if tr.two_phase else None
    times, ang, vel, acc = [], [], [], []
    for p, (tk, eq, *_rest) in enumerate(tr.traj):
        t = tr._numeric_times(tk, ts)
        q, qd, qdd = vals[f"q{p}"] * sc.q, vals[f"qd{p}"] * sc.qd, vals[f"qdd{p}"] * sc.qdd
        full = [np.array([tr._full(eq, v[:, k], velocity=vel_) for k in range(len(tk))])
                for v, vel_ in ((q, False), (qd, True), (qdd, True))]
        if p > 0:  # the switch point belongs to the first phase
            t, full = t[1:], [f[1:] for f in full]
        times.append(t)
        ang.append(full[0])
        vel.append(full[1])
        acc.append(full[2])
    return _Guess(t_s=np.concatenate(times), angles_rad=np.vstack(ang), velocities_rps=np.vstack(vel),
                  accelerations_rps2=np.vstack(acc), nodes_nm=tr.nodes_from(vals), switch_time_s=ts)


def _first_switch_time(model, guess: _Guess, reference: ModelReference) -> float:
    """Where the COP of a foot-flat trajectory first reaches the MTP (s); 0.6 T if it never does."""
    eq = derive(model, model.phases[0].name)
    idx = [model.segment_names.index(s) for s in eq.coordinates]
    P = guess.t_s.size
    out = np.asarray(eq.outputs_fn.map(P)(guess.angles_rad[:, idx].T, guess.velocities_rps[:, idx].T,
                                          guess.accelerations_rps2[:, idx].T)).T
    gap = out[:, 2] - model.foot_contact.mtp_m[0] * out[:, 1]
    after = np.nonzero(gap >= 0.0)[0]
    return float(guess.t_s[after[0]]) if after.size else 0.6 * reference.duration_s


def _solve_collocation(model, reference, opts, phases, say) -> _Solution:
    two = len(phases) == 2
    guess0 = _reference_guess(reference, opts.n_nodes, None)
    if two:
        # The foot-flat problem (the model with the heel held down) gives the first guess and switch time.
        flat = _Collocation(model, reference, opts, phases[:1], say)
        tr, x, f, status, ok = flat.solve(guess0, tol=max(opts.tol, 1e-4))
        g = _as_guess(tr, x)
        ts = _first_switch_time(model, g, reference)
        guess0 = _Guess(g.t_s, g.angles_rad, g.velocities_rps, g.accelerations_rps2, g.nodes_nm, ts)
        say(f"{model.name}: foot-flat stage cost {f:.4g}, COP reaches the MTP at {ts:.3f} s")
    problem = _Collocation(model, reference, opts, phases, say)
    # Global stage (scatter search, as the paper's global optimiser): seeded trial points around the
    # initial guess, each scored by a forward simulation with the paper's cost; the best go to the
    # local solver.
    rng = np.random.default_rng(opts.seed)
    trials = [guess0] + [_perturb(guess0, rng, opts.perturbation, reference.duration_s)
                         for _ in range(opts.starts - 1)]
    initial = _guess_initial_state(model, phases[0], guess0)
    scores = [_trial_cost(model, reference, opts, phases, g.nodes_nm, initial) for g in trials]
    order = sorted(range(len(trials)), key=lambda i: (scores[i], i))[:opts.refine]
    say(f"{model.name}: global stage scored {len(trials)} trial point(s); best {scores[order[0]]:.4g} "
        f"(trial {order[0] + 1}); local solve from the best {len(order)}")
    best = None
    loose = max(opts.tol, 1e-4) if len(order) > 1 else opts.tol
    for rank, i in enumerate(order):
        tr, x, f, status, ok = problem.solve(trials[i], tol=loose)
        say(f"{model.name}: local solve {rank + 1}/{len(order)} from trial {i + 1}: cost {f:.4g} ({status})")
        if best is None or (ok and (not best[4] or f < best[2])):
            best = (tr, x, f, status, ok)
    tr, x, f, status, ok = best
    if len(order) > 1:
        tr, x, f, status, ok = problem.solve(_as_guess(tr, x), tol=opts.tol)
    return _extract(tr, x, f, status, ok, problem.iterations, tuple(scores))


def _guess_initial_state(model, phase, guess: _Guess) -> InitialState:
    names = model.segment_names
    free = model.free_segments(phase)
    return InitialState(angles_rad={s: float(guess.angles_rad[0, names.index(s)]) for s in free},
                        velocities_rps={s: float(guess.velocities_rps[0, names.index(s)]) for s in free})


def error_scales(reference: ModelReference) -> tuple[np.ndarray, np.ndarray]:
    """Per-segment error scales of the cost: (angle rad (S,), velocity rad/s (S,)), see the module docstring."""
    s_q = np.maximum(np.std(reference.angles_rad, axis=0), MIN_ANGLE_SCALE_RAD)
    s_qd = np.maximum(np.std(reference.velocities_rps, axis=0), MIN_VELOCITY_SCALE_RPS)
    return s_q, s_qd


def _trial_cost(model, reference, opts, phases, nodes_nm, initial) -> float:
    """The fit's cost of one trial point, by forward simulation with the plain simulator (inf if it fails)."""
    moments = MomentSchedule(joints=model.moment_joints, times_s=node_times(reference.duration_s, opts.n_nodes),
                             nodes_nm=nodes_nm)
    try:
        sim = simulate(model, moments=moments, initial=initial, duration_s=reference.duration_s,
                       phase=phases[0] if len(phases) == 1 else None, rtol=1e-6, atol=1e-8)
    except (RuntimeError, ValueError):
        return math.inf
    if not sim.success or sim.t_s.size != reference.t_s.size or not np.all(np.isfinite(sim.angles_rad)):
        return math.inf
    return tracking_cost(sim, reference, options=opts)


def tracking_cost(sim: SimulationResult, reference: ModelReference, *, options: FitOptions,
                  with_moments: bool = True) -> float:
    """The fit's cost (module docstring) of a simulation sampled on the reference's times.

    ``with_moments=False`` leaves out the pull towards the reference moments:
    the pure tracking error, comparable between fits with different weights.
    """
    model, opts = sim.model, options
    s_q, s_qd = error_scales(reference)
    track = np.array([0.0 if (s == _stance_foot(model) and not opts.track_stance_foot) else 1.0
                      for s in model.segment_names])
    err = (np.sum((track * (sim.angles_rad - reference.angles_rad) / s_q) ** 2, axis=1)
           + np.sum((track * (sim.velocities_rps - reference.velocities_rps) / s_qd) ** 2, axis=1))
    t = reference.t_s
    if opts.weighting == "progressive":
        err = err * (1.0 + 2.0 * t / reference.duration_s)
    integrand = err / track.sum()
    if with_moments and opts.moment_weight:
        reg = opts.moment_weight * np.sum(((sim.moments_nm - reference.moments_nm) / model.total_mass_kg) ** 2, axis=1)
        integrand = integrand + reg / max(len(model.moment_joints), 1)
    return float(np.sum((integrand[1:] + integrand[:-1]) / 2 * np.diff(t)) / reference.duration_s)


def _perturb(guess: _Guess, rng, size, duration_s) -> _Guess:
    """A multi-start guess: the moment nodes (and switch time) moved by seeded noise of ``size`` times their spread."""
    spread = np.std(guess.nodes_nm, axis=0) + 1.0
    nodes = guess.nodes_nm + rng.normal(0.0, size, guess.nodes_nm.shape) * spread
    ts = guess.switch_time_s
    if ts is not None:
        ts = float(np.clip(ts + rng.normal(0.0, size) * 0.2 * duration_s, 0.1 * duration_s, 0.95 * duration_s))
    return _Guess(guess.t_s, guess.angles_rad, guess.velocities_rps, guess.accelerations_rps2, nodes, ts)


def _extract(tr: _Transcription, x, cost, status, success, iters, start_costs) -> _Solution:
    g = _as_guess(tr, x)
    vals = tr.unpack(x)
    initial = InitialState(
        angles_rad={s: float(vals["q0"][i, 0] * tr.sc.q) for i, s in enumerate(tr.free0)},
        velocities_rps={s: float(vals["qd0"][i, 0] * tr.sc.qd) for i, s in enumerate(tr.free0)})
    return _Solution(initial=initial, nodes_nm=g.nodes_nm, t_s=g.t_s, angles_rad=g.angles_rad,
                     switch_time_s=g.switch_time_s, cost=cost, status=status, success=success, iterations=iters,
                     start_costs=start_costs)


# --------------------------------------------------------------------------- checks and metrics


def _finish(model, reference, opts, phases, sol: _Solution, wall, phase_held) -> FitResult:
    moments = MomentSchedule(joints=model.moment_joints, times_s=node_times(reference.duration_s, opts.n_nodes),
                             nodes_nm=sol.nodes_nm)
    sim = simulate(model, moments=moments, initial=sol.initial, duration_s=reference.duration_s,
                   phase=phase_held)
    if not sim.success:
        raise RuntimeError(sim.message)  # as before simulate reported failure as a status
    warnings = [str(w) for w in sim.warnings]
    resim = CubicSpline(sim.t_s, sim.angles_rad, axis=0)(sol.t_s)
    deviation = float(np.max(np.abs(resim - sol.angles_rad)) * DEG_PER_RAD)
    if deviation > RESIM_TOLERANCE_DEG:
        warnings.append(f"re-simulation deviates from the optimiser's trajectory by {deviation:.3f} deg "
                        f"(> {RESIM_TOLERANCE_DEG} deg): refine the mesh (n_intervals)")
    if not sol.success:
        warnings.append(f"the optimiser did not converge: {sol.status}")
    metrics = tracking_metrics(sim, reference)
    return FitResult(
        model=model, reference=reference, options=opts, initial=sol.initial, moments=moments, simulation=sim,
        optimiser_t_s=sol.t_s, optimiser_angles_rad=sol.angles_rad, cost=sol.cost, status=sol.status,
        success=sol.success, iterations=sol.iterations, wall_time_s=wall, resim_max_deviation_deg=deviation,
        switch_time_s=sol.switch_time_s, heel_rise_time_s=sim.heel_rise_time_s(), start_costs=sol.start_costs,
        phase_held=phase_held,
        warnings=tuple(warnings), **metrics)


def tracking_metrics(sim: SimulationResult, reference: ModelReference) -> dict:
    """RMS errors of a simulation against a reference (the quantities of the paper's Table 1).

    Returns
    -------
    dict with ``angle_rms_deg`` and ``velocity_rms_dps`` (per segment), ``moment_rms_nm`` (per
    joint) and ``grf_rms_bw_pct`` (``x``, ``y``), evaluated on the reference's time samples.
    """
    model = sim.model
    t = reference.t_s
    ang = CubicSpline(sim.t_s, sim.angles_rad, axis=0)(t)
    vel = np.column_stack([np.interp(t, sim.t_s, sim.velocities_rps[:, i]) for i in range(len(model.segment_names))])
    tau = sim.moments_nm if sim.t_s.size == t.size else np.column_stack(
        [np.interp(t, sim.t_s, sim.moments_nm[:, j]) for j in range(len(model.moment_joints))])
    bw = sim.body_weight_n
    grf = np.column_stack([np.interp(t, sim.t_s, sim.grf_n[:, i]) for i in range(2)]) / bw * 100.0

    def rms(x):
        x = x[np.isfinite(x)]  # a reference may lack GRF or moments
        return float(np.sqrt(np.mean(x ** 2))) if x.size else math.nan

    return {
        "angle_rms_deg": {s: rms((ang[:, i] - reference.angles_rad[:, i]) * DEG_PER_RAD)
                          for i, s in enumerate(model.segment_names)},
        "velocity_rms_dps": {s: rms((vel[:, i] - reference.velocities_rps[:, i]) * DEG_PER_RAD)
                             for i, s in enumerate(model.segment_names)},
        "moment_rms_nm": {j: rms(tau[:, i] - reference.moments_nm[:, i]) for i, j in enumerate(model.moment_joints)},
        "grf_rms_bw_pct": {"x": rms(grf[:, 0] - reference.grf_bw_pct[:, 0]),
                           "y": rms(grf[:, 1] - reference.grf_bw_pct[:, 1])},
    }
