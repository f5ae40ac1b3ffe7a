"""The ``shooting`` fit method: single shooting over the paper's own variables, fixed-step RK4 of the explicit dynamics inside CasADi, solved by IPOPT.

Decision variables are exactly the paper's: the initial angles and angular
velocities of the free segments of the first phase and the moment nodes of
every joint, plus (models 4, 5) the heel-rise switch time. The trajectory is
not a decision variable: it is the RK4 integral of ``q'' = M(q)^-1 f(q, q',
tau(t))`` (a numerical solve at every stage, never a symbolic inverse), so
IPOPT sees only ``2 n + K m (+1)`` unknowns and CasADi differentiates through
the whole integration (exact first and second derivatives).

The cost is the collocation's, term for term: the per-point integrand is
:meth:`gaitladder.fitting.collocation._Transcription._cost_function` itself (built on the
same scales), evaluated at the RK4 grid points and step midpoints and integrated
with Simpson's rule on every step. Two-phase problems carry the same rules as the
collocation: the centre of pressure stays behind the MTP at every grid point of
foot flat and reaches it at the switch (equality); the foot then starts flat and
at rest (by construction: the heel-rise state is built from the foot-flat end
state, as the simulator does) and stays heel-up (foot angle <= 0) at every grid
point after.

Step count: ``STEPS_PER_INTERVAL * options.n_intervals`` RK4 steps over the
window (split between phases in proportion to their durations; 60 by default,
6 ms), chosen so that the plain simulator's re-run of the fitted variables stays
within 0.1 deg of the RK4 trajectory with margin. Measured largest deviation
(``fit(..., FitOptions(starts=1, method="shooting", n_intervals=N))``): Model 3
0.66 deg at 20 steps, 0.002-0.02 deg at 30-40, 0.006 deg at 60; at 60 steps
Model 2 0.005 deg, Model 4 0.01 deg (``benchmarks/fit_methods.py`` prints it).

The fitted moments are the not-a-knot node spline of
:mod:`gaitladder.dynamics.actuation`, written through its B-spline coefficients (a
fixed linear map of the nodes) so that a moment at a symbolic time stays cheap.
"""
from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np

from gaitladder.fitting import collocation as _f
from gaitladder.dynamics.actuation import _bspline, _coefficient_map, node_times
from gaitladder.dynamics.lagrange import derive
from gaitladder.simulation.simulator import InitialState

STEPS_PER_INTERVAL = 1
"""RK4 steps per collocation mesh interval (``FitOptions.n_intervals``); 60 intervals -> 60 steps of 6 ms."""
MIN_PHASE_STEPS = 4
"""Fewest RK4 steps in a phase."""
MAX_STEP_RATIO = 1.5
"""Re-split the steps between the phases when their step lengths differ by more than this factor."""
MAX_RESPLITS = 3
REFERENCE_NODES = 73
"""Nodes of the reference spline evaluated at (possibly symbolic) grid times -- the collocation's choice."""


def _cost_ingredients(model, reference, opts):
    """The collocation's scales and per-point cost function (one definition, in :mod:`gaitladder.fitting.collocation`)."""
    return _f.cost_scales(model, reference), _f.point_cost_function(model, reference, opts)


def _spline_value(t, coef, duration_s, n_nodes):
    """The not-a-knot node interpolant at (SX) time ``t`` from its B-spline coefficients ``coef`` (K + 2, w): (w, 1).

    The same B-spline form as :func:`gaitladder.dynamics.actuation.spline_basis`, applied to
    precomputed coefficients.
    """
    x = t / (duration_s / (n_nodes - 1))
    row = ca.horzcat(*[_bspline(x - float(k), ca) for k in range(-1, n_nodes + 1)])
    return ca.mtimes(row, coef).T


def _steps(n):
    return max(MIN_PHASE_STEPS, int(round(n)))


class _Shooting:
    """One single-shooting NLP (fixed step counts per phase), in the interface ``fitting._Solver`` expects.

    Attributes used by ``fitting._Solver``: :meth:`vector`, ``J``, ``g``, ``lbg``, ``ubg``.
    """

    def __init__(self, model, reference, opts, phases, steps):
        self.model, self.ref, self.opts, self.phases, self.steps = model, reference, opts, phases, tuple(steps)
        self.T = reference.duration_s
        self.names = model.segment_names
        self.S, self.m, self.K = len(self.names), len(model.moment_joints), opts.n_nodes
        self.eqs = [derive(model, p) for p in phases]
        self.two_phase = len(phases) == 2
        self.sc, self._point_cost = _cost_ingredients(model, reference, opts)
        a_r, v_r, tau_r = reference.at(node_times(self.T, REFERENCE_NODES))
        self._ref_coef = ca.DM(_coefficient_map(REFERENCE_NODES) @ np.hstack([a_r, v_r, tau_r]))  # (Kr + 2, 2S + m)
        self._build()

    # -- per-phase SX functions
    def _selection(self, eq):
        return _f.full_selection(self.model, eq)

    def _functions(self, eq):
        """SX ``step(x, t, h, coef) -> [x+, x'(t)]`` (one RK4 step), ``slope(x, t, coef) -> x'`` and ``point(x, t, coef) -> [integrand, cop_gap_m]``.

        ``coef`` (K + 2, m) are the B-spline coefficients of the moment
        interpolant (a fixed linear map of the nodes), so a moment at a symbolic
        time costs ``K + 2`` B-spline terms instead of the dense node basis.
        """
        n, K, m, T = eq.n, self.K, self.m, self.T
        x, t, h = ca.SX.sym("x", 2 * n), ca.SX.sym("t"), ca.SX.sym("h")
        coef = ca.SX.sym("coef", K + 2, m)

        def tau(time):
            return _spline_value(time, coef, T, K)

        def rhs(state, time):
            return ca.vertcat(state[n:], eq.accel_sx_fn(state[:n], state[n:], tau(time)))

        k1 = rhs(x, t)
        k2 = rhs(x + h / 2 * k1, t + h / 2)
        k3 = rhs(x + h / 2 * k2, t + h / 2)
        k4 = rhs(x + h * k3, t + h)
        step = ca.Function("rk4", [x, t, h, coef], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), k1])
        slope = ca.Function("slope", [x, t, coef], [k1])

        sel, off = self._selection(eq)
        q, qd, u = x[:n], x[n:], tau(t)
        ref = _spline_value(t, self._ref_coef, T, REFERENCE_NODES)
        integrand = self._point_cost(ca.mtimes(ca.DM(sel), q) + ca.DM(off), ca.mtimes(ca.DM(sel), qd), u, ref, t)
        fc = self.model.foot_contact
        if fc is not None:
            out = eq.outputs_fn(q, qd, eq.accel_sx_fn(q, qd, u))
            bw = self.model.total_mass_kg * self.model.gravity_mps2
            gap = (out[2] - fc.mtp_m[0] * out[1]) / bw  # (x_cop - x_mtp) * F_y / BW, m, as the collocation
        else:
            gap = ca.SX(0)
        point = ca.Function("point", [x, t, coef], [integrand, gap])
        return step, slope, point

    # -- decision variables
    def _build(self):
        sc = self.sc
        eq0 = self.eqs[0]
        n0 = eq0.n
        self.q0 = ca.MX.sym("q0", n0)
        self.qd0 = ca.MX.sym("qd0", n0)
        self.nodes_s = ca.MX.sym("nodes", self.K, self.m)
        self._coef = coef = ca.mtimes(ca.DM(_coefficient_map(self.K)), self.nodes_s * sc.tau)
        blocks = [(self.q0, -np.inf, np.inf), (self.qd0, -np.inf, np.inf), (ca.vec(self.nodes_s), -10.0, 10.0)]
        if self.two_phase:
            self.ts = ca.MX.sym("t_switch")
            blocks.append((self.ts, 0.01 * self.T, 0.99 * self.T))
            edges = [0.0, self.ts, self.T]
        else:
            edges = [0.0, self.T]
        self._blocks = blocks
        self.J = 0
        # An empty block keeps the constraint vector well-formed for unconstrained (one-phase) problems.
        self.g, self.lbg, self.ubg = [ca.MX(0, 1)], [np.zeros(0)], [np.zeros(0)]
        self.traj = []  # per phase: (eq, grid times MX (1, N+1), states MX (2n, N+1))
        x = ca.vertcat(self.q0 * sc.q, self.qd0 * sc.qd)
        for p, (eq, N) in enumerate(zip(self.eqs, self.steps)):
            step, slope, point = self._functions(eq)
            t0, t1 = edges[p], edges[p + 1]
            h = (t1 - t0) / N
            grid = t0 + h * ca.DM(np.arange(N + 1)).T
            if p > 0:
                x = self._carry(self.eqs[p - 1], eq, x)
            xs, ks = [x], []
            for k in range(N):  # a plain loop of calls: its MX Hessian is ~20 % cheaper than a mapaccum's
                x_next, k1 = step(xs[-1], grid[:, k], h, coef)
                xs.append(x_next)
                ks.append(k1)
            ks.append(slope(xs[-1], grid[:, N], coef))
            X, KX = ca.horzcat(*xs), ca.horzcat(*ks)
            # The cost is integrated by Simpson's rule on every step, with the state at the step's middle
            # from the cubic Hermite interpolant of its ends (O(h^4), as RK4): the quadrature points are
            # then the collocation's (ends and midpoints of 6 ms intervals), so the two costs agree;
            # the ends alone (12 ms Simpson panels) misjudge the moment term by ~7 % on Model 1.
            XM = (X[:, :N] + X[:, 1:]) / 2 + h / 8 * (KX[:, :N] - KX[:, 1:])
            tm = grid[:, :N] + h / 2
            integrand, gap = point.map(N + 1)(X, grid, coef)
            integrand_mid = point.map(N)(XM, tm, coef)[0]
            self.J = self.J + (ca.sum2(integrand[:, :N] + integrand[:, 1:]) + 4 * ca.sum2(integrand_mid)) * h / (6 * self.T)
            if self.two_phase and p == 0:  # foot flat: COP behind the MTP, at it at the switch
                self._constraint(gap[:, :N], -np.inf, 0.0)
                self._constraint(gap[:, N], 0.0, 0.0)
            if self.two_phase and p == 1:  # heel rise: the heel stays above the ground
                fi = eq.coordinates.index(self.model.foot_contact.segment)
                self._constraint(X[fi, 1:], -np.inf, 0.0)
            self.traj.append((eq, grid, X))
            x = X[:, N]
        w = ca.vertcat(*[s for s, _, _ in self._blocks])
        outs = [ca.horzcat(*[g for _, g, _ in self.traj])] + [X for _, _, X in self.traj]
        self._trajectory_fn = ca.Function("trajectory", [w], outs)
        if not self.two_phase:
            # With fixed grid times the whole NLP is expanded to one SX graph (the spline bases fold into
            # constants): IPOPT's exact Hessian costs ~23 ms instead of ~130 ms in the MX virtual machine
            # (Model 2, 60 steps), for ~5 s of symbolic construction -- worth it at hundreds of iterations.
            # With a free switch time every grid time is symbolic and the SX construction takes ~35 s
            # (Model 4) against ~3 s for MX at ~0.3 s per Hessian, so two-phase problems stay MX.
            nlp = ca.Function("nlp", [w], [self.J, ca.vertcat(*self.g)]).expand()
            self.w = ca.SX.sym("w", w.numel())
            J, g = nlp(self.w)
            self.J, self.g = J, [g]
        else:
            self.w = w
            self.g = [ca.vertcat(*self.g)]
        self.lbg, self.ubg = [np.concatenate(self.lbg)], [np.concatenate(self.ubg)]

    @staticmethod
    def _carry(old, new, x):
        """The next phase's state from the previous one's: a newly free segment starts at its locked angle, at rest."""
        locked = old.model.phase(old.phase).locked_rad
        n = old.n
        q, qd = [], []
        for s in new.coordinates:
            if s in old.coordinates:
                i = old.coordinates.index(s)
                q.append(x[i])
                qd.append(x[n + i])
            else:
                q.append(ca.MX(locked[s]))
                qd.append(ca.MX(0.0))
        return ca.vertcat(*q, *qd)

    def _constraint(self, expr, lb, ub):
        self.g.append(ca.vec(expr))
        self.lbg.append(np.full(expr.numel(), lb))
        self.ubg.append(np.full(expr.numel(), ub))

    # -- packing (the layout of fitting._Solver)
    def vector(self):
        syms = self.w
        lb = np.concatenate([np.full(s.numel(), lo) for s, lo, _ in self._blocks])
        ub = np.concatenate([np.full(s.numel(), hi) for s, _, hi in self._blocks])
        return syms, lb, ub, np.zeros(syms.numel())

    def pack(self, start):
        """Decision vector from a start ``(q0 (n,) rad, qd0 (n,) rad/s, nodes (K, m) N*m, t_switch s or None)``."""
        q0, qd0, nodes, ts = start
        parts = [np.asarray(q0) / self.sc.q, np.asarray(qd0) / self.sc.qd,
                 (np.asarray(nodes) / self.sc.tau).ravel(order="F")]
        if self.two_phase:
            parts.append([float(np.clip(ts, 0.02 * self.T, 0.98 * self.T))])
        return np.concatenate(parts)

    def unpack(self, x):
        """``(q0, qd0, nodes, t_switch)`` from a decision vector (SI units)."""
        x = np.asarray(x, dtype=float).ravel()
        n0 = self.eqs[0].n
        q0, qd0 = x[:n0] * self.sc.q, x[n0:2 * n0] * self.sc.qd
        k = 2 * n0 + self.K * self.m
        nodes = x[2 * n0:k].reshape((self.K, self.m), order="F") * self.sc.tau
        ts = float(x[k]) if self.two_phase else None
        return q0, qd0, nodes, ts

    def trajectory(self, x):
        """Grid times (P,) s and every segment's angles (P, S) rad of the RK4 trajectory; switch point once."""
        outs = self._trajectory_fn(x)
        times = np.asarray(outs[0]).ravel()
        ang, keep = [], []
        offset = 0
        for p, (eq, _, _) in enumerate(self.traj):
            X = np.asarray(outs[1 + p])
            sel, off = self._selection(eq)
            full = (sel @ X[:eq.n]).T + off
            idx = np.arange(X.shape[1]) + offset
            if p > 0:  # the switch point belongs to the first phase
                full, idx = full[1:], idx[1:]
            ang.append(full)
            keep.append(idx)
            offset += X.shape[1]
        return times[np.concatenate(keep)], np.vstack(ang)

    def cop_gaps(self, x):
        """COP gap (m, times F_y / BW) at the grid points of the first phase (for the first switch guess)."""
        eq, grid, X = self.traj[0]
        _, _, point = self._functions(eq)
        w = ca.vertcat(*[s for s, _, _ in self._blocks])
        f = ca.Function("gaps", [w], [grid, point.map(X.shape[1])(X, grid, self._coef)[1]])
        t, g = f(x)
        return np.asarray(t).ravel(), np.asarray(g).ravel()


def _ipopt(nlp, *, tol, max_iter):
    # Shooting trials that leave the region where the integration stays finite make CasADi print a NaN
    # warning per evaluation; IPOPT rejects those steps itself (a failed solve is reported by its status).
    return _f.ipopt_solver(nlp, tol=tol, max_iter=max_iter, name="shooting", show_eval_warnings=False)


class _Solver(_f._Solver):
    """``fitting._Solver`` on a :class:`_Shooting` NLP, with :func:`_ipopt`."""

    def solve(self, x0, *, tol):
        if tol not in self._solvers:
            self._solvers[tol] = _ipopt(self.nlp, tol=tol, max_iter=self.opts.max_iter)
        return super().solve(x0, tol=tol)


class _Problem:
    """A shooting problem of one model; caches a compiled NLP per step split and counts iterations."""

    def __init__(self, model, reference, opts, phases):
        self.model, self.ref, self.opts, self.phases = model, reference, opts, phases
        self.T = reference.duration_s
        self.total = _steps(STEPS_PER_INTERVAL * opts.n_intervals)
        self._cache = {}
        self.iterations = 0

    def split(self, ts):
        if len(self.phases) == 1:
            return (self.total,)
        n1 = _steps(self.total * ts / self.T)
        return n1, _steps(self.total - n1)

    def solver(self, steps):
        if steps not in self._cache:
            self._cache[steps] = _Solver(_Shooting(self.model, self.ref, self.opts, self.phases, steps), self.opts)
        return self._cache[steps]

    def solve(self, start, *, tol):
        """Solve from ``start``; in two-phase problems re-split the steps until their lengths match. -> (NLP, x, f, status, ok)."""
        steps = self.split(start[3]) if len(self.phases) == 2 else (self.total,)
        for _ in range(MAX_RESPLITS + 1):
            s = self.solver(steps)
            x, f, status, ok, it = s.solve(s.tr.pack(start), tol=tol)
            self.iterations += it
            start = s.tr.unpack(x)
            if len(self.phases) == 1:
                break
            ts = start[3]
            h1, h2 = ts / steps[0], (self.T - ts) / steps[1]
            new = self.split(ts)
            if max(h1, h2) / min(h1, h2) <= MAX_STEP_RATIO or new == steps:
                break
            steps = new
        return s.tr, x, f, status, ok


def _start_from_guess(model, phase, guess):
    """``(q0, qd0, nodes, t_switch)`` from a :class:`fitting._Guess`: its first sample's free-segment state."""
    free = derive(model, phase).coordinates
    idx = [model.segment_names.index(s) for s in free]
    return guess.angles_rad[0, idx], guess.velocities_rps[0, idx], guess.nodes_nm, guess.switch_time_s


def _as_guess(tr: _Shooting, x, base):
    """A shooting solution as a ``fitting._Guess`` (initial state in the first sample), for ``fitting._perturb``."""
    q0, qd0, nodes, ts = tr.unpack(x)
    ang, vel = base.angles_rad.copy(), base.velocities_rps.copy()
    idx = [tr.names.index(s) for s in tr.eqs[0].coordinates]
    ang[0, idx], vel[0, idx] = q0, qd0
    return _f._Guess(base.t_s, ang, vel, base.accelerations_rps2, nodes, ts)


def solve_shooting(model, reference, opts, phases, say) -> "_f._Solution":
    """Single-shooting fit (see the module docstring); called by :func:`gaitladder.fitting.collocation.fit`.

    Parameters
    ----------
    model : ModelDescription
    reference : ModelReference
    opts : FitOptions
        Resolved (``moment_weight`` set). ``starts``, ``refine``, ``seed``, ``perturbation``, ``tol``,
        ``max_iter``, ``n_nodes``,
        ``n_intervals`` (sets the RK4 step count) and the cost options.
    phases : tuple of str
        One phase, or ``("foot_flat", "heel_rise")`` with a free switch time.
    say : callable
        Receives one-line progress messages.

    Returns
    -------
    fitting._Solution
    """
    two = len(phases) == 2
    loose = max(opts.tol, 1e-4)  # the foot-flat stage, as the collocation's
    base = _f._reference_guess(reference, opts.n_nodes, None)
    iterations = 0
    if two:
        # As the collocation: the foot-flat fit (heel held down) gives the first guess and the switch time.
        flat = _Problem(model, reference, opts, phases[:1])
        tr, x, f, status, ok = flat.solve(_start_from_guess(model, phases[0], base), tol=loose)
        iterations += flat.iterations
        t, gap = tr.cop_gaps(x)
        after = np.nonzero(gap >= 0.0)[0]
        ts = float(t[after[0]]) if after.size else 0.6 * reference.duration_s
        base = dataclasses.replace(_as_guess(tr, x, base), switch_time_s=ts)
        say(f"{model.name}: shooting foot-flat stage cost {f:.4g} ({status}), COP reaches the MTP at {ts:.3f} s")
    problem = _Problem(model, reference, opts, phases)
    # The collocation's global stage: seeded trial points around the guess, scored by the plain
    # simulator with the same cost; the best ``refine`` go to the local solver.
    rng = np.random.default_rng(opts.seed)
    trials = [base] + [_f._perturb(base, rng, opts.perturbation, reference.duration_s)
                       for _ in range(opts.starts - 1)]
    initial = _f._guess_initial_state(model, phases[0], base)
    scores = [_f._trial_cost(model, reference, opts, phases, g.nodes_nm, initial) for g in trials]
    order = sorted(range(len(trials)), key=lambda i: (scores[i], i))[:opts.refine]
    say(f"{model.name}: global stage scored {len(trials)} trial point(s); best {scores[order[0]]:.4g} "
        f"(trial {order[0] + 1}); shooting from the best {len(order)}")
    tol = max(opts.tol, 1e-4) if len(order) > 1 else opts.tol
    best = None
    for rank, i in enumerate(order):
        tr, x, f, status, ok = problem.solve(_start_from_guess(model, phases[0], trials[i]), tol=tol)
        say(f"{model.name}: shooting solve {rank + 1}/{len(order)} from trial {i + 1}: cost {f:.4g} ({status})")
        if best is None or (ok and (not best[4] or f < best[2])):
            best = (tr, x, f, status, ok)
    tr, x, f, status, ok = best
    if len(order) > 1:
        tr, x, f, status, ok = problem.solve(tr.unpack(x), tol=opts.tol)
    q0, qd0, nodes, ts = tr.unpack(x)
    t_s, angles = tr.trajectory(x)
    free = tr.eqs[0].coordinates
    initial = InitialState(angles_rad={s: float(v) for s, v in zip(free, q0)},
                           velocities_rps={s: float(v) for s, v in zip(free, qd0)})
    return _f._Solution(initial=initial, nodes_nm=nodes, t_s=t_s, angles_rad=angles, switch_time_s=ts, cost=f,
                        status=status, success=ok, iterations=iterations + problem.iterations,
                        start_costs=tuple(scores))
