"""Forward simulation of a model description: moments from nodes, the event-located heel-rise switch, GRF, COP and energies.

The state in each phase is ``(q, q')`` of that phase's free segments. A
transition ``foot_flat -> heel_rise`` fires when the centre of pressure (COP)
reaches the metatarsal head (MTP); the foot then starts to rotate about the MTP
from rest (its locked angle and zero velocity), with the other segments'
states carried over, so no impulse acts at the switch.

Two integrators give the same trajectories: by default SUNDIALS CVODES
(Adams, through CasADi) on one function per phase -- state derivative with
the moment spline inside -- generated as C, compiled once per machine and
called with preset buffers (~5 ms for a Model 5 run, see
``benchmarks/simulate.py``); or any ``solve_ivp`` method evaluating the
CasADi functions from Python (~50x slower), kept as an independent check.
"""
from __future__ import annotations

from dataclasses import dataclass
import functools
import hashlib
import math
import os
import shutil
import subprocess
import tempfile
from typing import Mapping
import warnings as pywarnings
import weakref

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from gaitladder.dynamics.actuation import MomentSchedule
from gaitladder.conventions import DEG_PER_RAD
from gaitladder.dynamics.lagrange import OUTPUT_NAMES, PhaseEquations, derive
from gaitladder.model.description import ModelDescription

SAMPLE_INTERVAL_S = 0.001
"""Output sampling interval (s): trajectories are reported every 1 ms, end points included."""


@dataclass(frozen=True)
class InitialState:
    """Initial angles (rad) and angular velocities (rad/s) of the free segments of the starting phase."""

    angles_rad: Mapping[str, float]
    velocities_rps: Mapping[str, float]

    @classmethod
    def from_degrees(cls, values: Mapping[str, float]) -> "InitialState":
        """From ``{"<segment>_deg": ..., "<segment>_dps": ...}`` (the ``initial_state.json`` format)."""
        ang = {k[:-4]: v / DEG_PER_RAD for k, v in values.items() if k.endswith("_deg")}
        vel = {k[:-4]: v / DEG_PER_RAD for k, v in values.items() if k.endswith("_dps")}
        return cls(angles_rad=ang, velocities_rps=vel)

    def to_degrees(self) -> dict:
        out = {}
        for k, v in self.angles_rad.items():
            out[f"{k}_deg"] = v * DEG_PER_RAD
            out[f"{k}_dps"] = self.velocities_rps[k] * DEG_PER_RAD
        return out


@dataclass(frozen=True)
class Event:
    """A phase switch: its name, time (s), and the phases before and after."""

    name: str
    time_s: float
    from_phase: str
    to_phase: str


@dataclass(frozen=True)
class SimulationResult:
    """A forward simulation sampled every ``SAMPLE_INTERVAL_S``.

    Attributes
    ----------
    model : ModelDescription
    t_s : ndarray, shape (N,)
    angles_rad, velocities_rps, accelerations_rps2 : ndarray, shape (N, S)
        Every segment (locked ones included), in ``model.segment_names`` order.
    moments_nm : ndarray, shape (N, m)
        In ``model.moment_joints`` order.
    grf_n : ndarray, shape (N, 2)
        Ground reaction force on the body (x, y), N.
    cop_x_m : ndarray, shape (N,)
        Centre of pressure on the ground, m (NaN where the vertical GRF is ~0).
    com_m : ndarray, shape (N, 2)
        Whole-body centre of mass, m.
    kinetic_energy_j, potential_energy_j : ndarray, shape (N,)
    phase : tuple of str, length N
    events : tuple of Event
    warnings : tuple of str
    rtol, atol : float
        Integrator tolerances.
    method : str
        ``solve_ivp`` method.
    """

    model: ModelDescription
    t_s: np.ndarray
    angles_rad: np.ndarray
    velocities_rps: np.ndarray
    accelerations_rps2: np.ndarray
    moments_nm: np.ndarray
    grf_n: np.ndarray
    cop_x_m: np.ndarray
    com_m: np.ndarray
    kinetic_energy_j: np.ndarray
    potential_energy_j: np.ndarray
    phase: tuple
    events: tuple
    warnings: tuple
    rtol: float
    atol: float
    method: str

    @property
    def body_weight_n(self) -> float:
        return self.model.total_mass_kg * self.model.gravity_mps2

    def angle_deg(self, segment: str) -> np.ndarray:
        return self.angles_rad[:, self.model.segment_names.index(segment)] * DEG_PER_RAD

    def heel_rise_time_s(self) -> float | None:
        for e in self.events:
            if e.to_phase == "heel_rise":
                return e.time_s
        return None


def default_tolerances():
    """(rtol, atol) used unless given: tight enough that energy drifts < 1e-8 relative."""
    return 1e-10, 1e-12


def simulate(model: ModelDescription, *, moments: MomentSchedule, initial: InitialState,
             duration_s: float, phase: str | None = None, rtol: float | None = None,
             atol: float | None = None, method: str = "cvodes") -> SimulationResult:
    """Simulate ``model`` from ``initial`` for ``duration_s`` seconds under ``moments``.

    Parameters
    ----------
    model : ModelDescription
    moments : MomentSchedule
        Must name exactly ``model.moment_joints`` and span ``duration_s``.
    initial : InitialState
        Angles and velocities of every free segment of the starting phase.
    duration_s : float
        > 0.
    phase : str, optional
        Hold this phase throughout (no transitions). Default: start in the
        model's first phase and follow its transitions.
    rtol, atol : float, optional
        Integrator tolerances; default :func:`default_tolerances`.
    method : str
        ``"cvodes"`` (default): SUNDIALS CVODES (Adams, through CasADi) on
        equations compiled to C, the fast path. Or any
        ``scipy.integrate.solve_ivp`` method (e.g. ``"DOP853"``): the same
        equations evaluated from Python, about 50x slower; kept as an
        independent check.

    Returns
    -------
    SimulationResult
    """
    if not (isinstance(duration_s, (int, float)) and math.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"duration must be a number > 0 s, got {duration_s!r}")
    if tuple(moments.joints) != model.moment_joints:
        raise ValueError(f"moments name joints {list(moments.joints)}, model {model.name} needs "
                         f"{list(model.moment_joints)}")
    if abs(moments.duration_s - duration_s) > 1e-9:
        raise ValueError(f"moment nodes span {moments.duration_s} s but the duration is {duration_s} s; "
                         "give nodes from 0 to the duration")
    d_rtol, d_atol = default_tolerances()
    rtol = d_rtol if rtol is None else rtol
    atol = d_atol if atol is None else atol
    if not (rtol > 0 and atol > 0):
        raise ValueError(f"tolerances must be > 0, got rtol={rtol!r}, atol={atol!r}")
    current = phase or model.phases[0].name
    follow = phase is None
    eq = derive(model, current)
    y0 = _initial_vector(eq, initial)
    t_samples = _sample_times(duration_s)
    if method == "cvodes":
        pieces, events = _run_cvodes(model, eq, y0, moments, t_samples, follow, rtol, atol)
    else:
        pieces, events = _run_solve_ivp(model, eq, y0, moments, t_samples, follow, rtol, atol, method)
    return _assemble(model, pieces, moments, events, rtol, atol, method)


# --------------------------------------------------------------------------- the scipy path (reference)

def _run_solve_ivp(model, eq, y0, moments, t_samples, follow, rtol, atol, method):
    duration_s = float(t_samples[-1])
    current = eq.phase
    pieces = []  # (eq, t array, y array, None)
    events = []
    t0 = 0.0
    while True:
        transition = model.transition_from(current) if follow else None
        ev = _switch_event(eq, moments) if transition else None
        if ev is not None and ev(t0, y0) >= 0.0:
            t_switch, y_end = t0, y0  # COP already at or past the MTP: switch at once
        else:
            sol = solve_ivp(lambda t, y: _rhs(eq, moments, t, y), (t0, duration_s), y0, method=method,
                            rtol=rtol, atol=atol, dense_output=True, events=[ev] if ev else None)
            if sol.status < 0:
                raise RuntimeError(f"integration failed in phase {current}: {sol.message}")
            tt = t_samples[(t_samples >= t0) & (t_samples <= sol.t[-1])]
            if sol.t[-1] < duration_s and tt.size and tt[-1] >= sol.t[-1]:
                tt = tt[:-1]
            pieces.append((eq, tt, sol.sol(tt).T if tt.size else np.empty((0, y0.size)), None))
            if sol.status != 1:
                break
            t_switch, y_end = float(sol.t_events[0][0]), sol.y_events[0][0]
        events.append(Event(name=transition.condition, time_s=t_switch, from_phase=current,
                            to_phase=transition.to_phase))
        new_eq = derive(model, transition.to_phase)
        y0 = _carry_state(eq, new_eq, y_end)
        eq, current, t0 = new_eq, transition.to_phase, t_switch
        if t_switch >= duration_s:
            break
    return pieces, events


# --------------------------------------------------------------------------- the compiled CVODES path

def _run_cvodes(model, eq, y0, moments, t_samples, follow, rtol, atol):
    """Integrate phase after phase over the 1 ms samples; a phase's switch is found on the samples, then located.

    The switch function is evaluated at every sample; its first upward zero
    crossing is located to ~1e-13 s by re-integrating from the sample before
    it (:meth:`_Runner.locate`). CasADi 3.8's integrator events are marked
    experimental (and did not fire a transition in our trial), so they are
    not used.
    """
    spline_p = _spline_parameters(moments)
    n_nodes = moments.times_s.size
    pieces, events = [], []
    t0 = 0.0
    current = eq.phase
    while True:
        transition = model.transition_from(current) if follow else None
        runner = _runner(eq, n_nodes, rtol, atol)
        switch = transition is not None
        if switch and runner.sample(t0, y0, spline_p)[0] >= 0.0:
            t_switch, y_end = t0, y0  # COP already at or past the MTP: switch at once
            tt = np.empty(0)
            pieces.append((eq, tt, np.empty((0, y0.size)), np.empty((runner.n_rows, 0))))
        else:
            times, states, rows, is_sample = runner.trajectory(t0, y0, spline_p, t_samples, current, switch)
            k = _first_upward_crossing(rows[0]) if switch else None
            if k is None:
                keep = is_sample
            else:
                t_switch, y_end = runner.locate(times, rows[0], k, states[k], spline_p, current)
                keep = is_sample & (times < t_switch)
            pieces.append((eq, times[keep], states[keep], rows[:, keep]))
            if k is None:
                break
        events.append(Event(name=transition.condition, time_s=t_switch, from_phase=current,
                            to_phase=transition.to_phase))
        new_eq = derive(model, transition.to_phase)
        y0 = _carry_state(eq, new_eq, y_end)
        eq, current, t0 = new_eq, transition.to_phase, t_switch
        if t_switch > t_samples[-1]:
            break
    return pieces, events


def _first_upward_crossing(g):
    """Index k of the first pair with g[k] <= 0 <= g[k+1] (not both zero), as solve_ivp's direction=+1; else None."""
    up = (g[:-1] <= 0.0) & (g[1:] >= 0.0) & ((g[:-1] < 0.0) | (g[1:] > 0.0))
    hits = np.flatnonzero(up)
    return int(hits[0]) if hits.size else None


def _spline_parameters(moments: MomentSchedule) -> np.ndarray:
    """The moment spline as parameters of the compiled equations: the first cubic piece and the jumps after it.

    A C^2 cubic spline is its first piece plus ``d_i (t - t_i)_+^3`` at each
    interior knot, ``d_i`` the jump of the cubic coefficient there. Layout:
    first-piece coefficients (4, m) row-major (powers 3, 2, 1, 0 of ``t - t_0``),
    then jumps (K-2, m), then the knot times ``t_0 .. t_{K-2}`` (K-1,), all in s and N*m.
    """
    times = np.asarray(moments.times_s, dtype=float)
    nodes = np.asarray(moments.nodes_nm, dtype=float)
    coef = _spline_map(tuple(times)) @ nodes  # (4 + K-2, m)
    return np.concatenate([coef.ravel(), times[:-1]])


@functools.lru_cache(maxsize=32)
def _spline_map(times: tuple) -> np.ndarray:
    """(4 + K-2, K): node values to first-piece coefficients and knot jumps of MomentSchedule's interpolant."""
    n_nodes = len(times)
    pp = CubicSpline(np.asarray(times), np.eye(n_nodes), axis=0, bc_type="not-a-knot")  # as MomentSchedule
    c = pp.c  # (4, K-1, K): local powers 3..0 of (t - t_i), per unit node
    return np.concatenate([c[:, 0, :], c[0, 1:, :] - c[0, :-1, :]])


def _spline_expression(t, p, n_nodes: int, m: int):
    """Moments (m,) at symbolic time ``t`` (s) from :func:`_spline_parameters` ``p``."""
    if m == 0:
        return ca.SX(0, 1)
    first = ca.reshape(p[:4 * m], m, 4).T  # (4, m): row-major layout of (4, m)
    jumps = ca.reshape(p[4 * m:4 * m + (n_nodes - 2) * m], m, n_nodes - 2).T
    knots = p[4 * m + (n_nodes - 2) * m:]  # t_0 .. t_{K-2}
    u = t - knots[0]
    tau = ((first[0, :] * u + first[1, :]) * u + first[2, :]) * u + first[3, :]
    for i in range(n_nodes - 2):
        r = ca.fmax(t - knots[i + 1], 0.0)
        tau = tau + jumps[i, :] * (r * r * r)
    return tau.T


class _Runner:
    """The compiled equations of one phase for one node count and tolerance: integrators, samples, the switch.

    ``sample(t, y, p)`` gives rows ``[switch, qdd (n), outputs (7), angles (S), moments (m)]``;
    ``switch`` is ``cop_moment - (x_mtp - x_root) * F_y`` (N*m), > 0 once the COP is ahead of the MTP.
    """

    def __init__(self, eq: PhaseEquations, n_nodes: int, rtol: float, atol: float):
        self.eq = eq
        self.rtol, self.atol = rtol, atol
        n, m = eq.n, len(eq.moment_joints)
        self.n, self.m = n, m
        self.n_spline = (4 + n_nodes - 2) * m + (n_nodes - 1)  # see _spline_parameters
        sig = ca.SX.sym("sigma")
        x = ca.SX.sym("x", 2 * n)
        p = ca.SX.sym("p", self.n_spline + 2)
        t = p[self.n_spline] + p[self.n_spline + 1] * sig  # t = t_offset + scale * sigma
        q, qd = x[:n], x[n:]
        tau = _spline_expression(t, p[:self.n_spline], n_nodes, m)
        qdd = eq.accel_sx_fn(q, qd, tau)
        e = ca.SX(0, 1)
        dae = ca.Function("GLDAE", [sig, x, e, p, e], [p[self.n_spline + 1] * ca.vertcat(qd, qdd), e, e, e],
                          ["t", "x", "z", "p", "u"], ["ode", "alg", "quad", "zero"])
        out = eq.outputs_fn(q, qd, qdd)
        model = eq.model
        fc = model.foot_contact
        mtp = f"{fc.segment}.mtp" if fc is not None else None
        if mtp is not None and mtp in eq.point_names:
            mtp_x = eq.points_fn(q)[0, eq.point_names.index(mtp)] - model.root_origin_m[0]
            switch = out[2] - mtp_x * out[1]
        else:
            switch = ca.SX(0)
        rows = ca.vertcat(switch, qdd, out, eq.angles_fn(q), tau)
        self.n_rows = rows.shape[0]
        ts, ps = ca.SX.sym("t"), ca.SX.sym("p_spline", self.n_spline)
        sample = ca.Function("GLSAMPLE", [ts, x, ps],
                             [ca.substitute(rows, ca.vertcat(sig, p), ca.vertcat(ts, ps, 0.0, 1.0))])
        self.dae, self.sample_fn = _native([dae, sample])  # placeholder names: see _native
        self._integrators = {}
        self._maps = {}
        buf = self._buffered(self.sample_fn, [1, 2 * n, self.n_spline], self.n_rows)
        self._s_in, self._s_out, self._s_eval = buf

    @staticmethod
    def _buffered(fn, in_sizes, out_size):
        arrays = [np.zeros(k) for k in in_sizes]
        res = np.zeros(out_size)
        buf, ev = fn.buffer()
        for i, a in enumerate(arrays):
            buf.set_arg(i, memoryview(a))
        buf.set_res(0, memoryview(res))
        return arrays, res, (buf, ev)  # buf must outlive ev

    def sample(self, t, y, spline_p):
        (a_t, a_x, a_p), res = self._s_in, self._s_out
        a_t[0] = t
        a_x[:] = y
        a_p[:] = spline_p
        self._s_eval[1]()
        return res.copy()

    def samples(self, times, states, spline_p):
        """Rows (R, N) at ``times`` (N,) and ``states`` (N, 2n)."""
        nn = times.size
        if nn not in self._maps:
            fn = self.sample_fn.map(f"gl_samples_{nn}", "serial", nn, [2], [])
            self._maps[nn] = self._buffered(fn, [nn, 2 * self.n * nn, self.n_spline], self.n_rows * nn)
            if len(self._maps) > 64:
                self._maps.pop(next(iter(self._maps)))
        (a_t, a_x, a_p), res, (_, ev) = self._maps[nn]
        a_t[:] = times
        a_x[:] = states.ravel()
        a_p[:] = spline_p
        ev()
        return res.reshape(nn, self.n_rows).T.copy()

    def _integrator(self, grid):
        key = tuple(grid)
        hit = self._integrators.get(key)
        if hit is None:
            opts = {"reltol": self.rtol, "abstol": self.atol, "linear_multistep_method": "adams",
                    # Rigid-body dynamics are not stiff: fixed-point corrector, no Jacobian.
                    "nonlinear_solver_iteration": "functional", "max_num_steps": 100000,
                    "disable_internal_warnings": True}
            fn = ca.integrator("gl_integrator", "cvodes", self.dae, 0.0, list(grid), opts)
            names = fn.name_in()
            arrays = [np.zeros(2 * self.n), np.zeros(self.n_spline + 2)]
            res = np.zeros(2 * self.n * len(grid))
            buf, ev = fn.buffer()
            buf.set_arg(names.index("x0"), memoryview(arrays[0]))
            buf.set_arg(names.index("p"), memoryview(arrays[1]))
            buf.set_res(fn.name_out().index("xf"), memoryview(res))
            hit = (fn, arrays, res, buf, ev)
            self._integrators[key] = hit
            if len(self._integrators) > 256:
                self._integrators.pop(next(iter(self._integrators)))
        return hit

    def integrate(self, t_start, y, spline_p, grid, scale, phase):
        """States (len(grid), 2n) at ``t_start + scale * grid``."""
        _, (a_x, a_p), res, _, ev = self._integrator(grid)
        a_x[:] = y
        a_p[:self.n_spline] = spline_p
        a_p[self.n_spline] = t_start
        a_p[self.n_spline + 1] = scale
        try:
            ev()
        except RuntimeError as exc:
            raise RuntimeError(f"integration failed in phase {phase} after t = {t_start:.6f} s: "
                               f"{str(exc).splitlines()[-1]}") from None
        return res.reshape(len(grid), 2 * self.n).copy()

    def trajectory(self, t0, y0, spline_p, t_samples, phase, stop_on_switch):
        """States and rows at ``t0`` and at the samples after it; ``is_sample`` marks the true samples.

        With ``stop_on_switch`` the run goes in chunks of ``_CHUNK_SAMPLES``
        and ends with the chunk in which the switch function first crosses
        zero upwards (a restart costs ~20 evaluations, integrating the rest
        of the window past the switch costs hundreds).
        """
        later = t_samples[t_samples >= t0]
        times, states = [t0], [y0]
        is_sample = [bool(later.size and later[0] == t0)]
        if is_sample[0]:
            later = later[1:]
        if later.size and (later[0] - t0) < 0.999 * SAMPLE_INTERVAL_S:
            # Bridge to the next sample, so the long run starts on the sample grid (its integrator is reused).
            times.append(later[0])
            states.append(self.integrate(t0, y0, spline_p, (1.0,), later[0] - t0, phase)[0])
            is_sample.append(True)
            later = later[1:]
        times, states = [np.asarray(times)], [np.asarray(states)]
        rows = [self.samples(times[0], states[0], spline_p)]
        start, y_start = times[0][-1], states[0][-1]
        chunk = _CHUNK_SAMPLES if stop_on_switch else max(later.size, 1)
        for i in range(0, later.size, chunk):
            seg = later[i:i + chunk]
            ys = self.integrate(start, y_start, spline_p, np.round(seg - start, 12), 1.0, phase)
            times.append(seg)
            states.append(ys)
            rows.append(self.samples(seg, ys, spline_p))
            is_sample += [True] * seg.size
            start, y_start = seg[-1], ys[-1]
            if stop_on_switch and _first_upward_crossing(np.concatenate([r[0] for r in rows])) is not None:
                break
        return np.concatenate(times), np.concatenate(states), np.concatenate(rows, axis=1), np.array(is_sample)

    def locate(self, times, g, k, y_lo, spline_p, phase):
        """Switch time in ``[times[k], times[k+1]]`` (s) and the state there, re-integrating from ``(times[k], y_lo)``.

        The first estimate is the root of the cubic through the switch values
        at the samples around the bracket; Newton steps on the
        re-integration length (the cubic's slope first, then the secant
        slope), kept inside the bracket, converge in two or three
        re-integrations. The returned state is the one integrated to the
        returned time.
        """
        t_lo = times[k]
        a, ga, b, gb = 0.0, g[k], times[k + 1] - t_lo, g[k + 1]
        if ga >= 0.0:
            return float(t_lo), y_lo
        x, slope = _cubic_root_estimate(times - t_lo, g, k)
        x_prev = g_prev = None
        yx = y_lo
        for _ in range(50):
            yx = self.integrate(t_lo, y_lo, spline_p, (1.0,), x, phase)[0] if x > 0.0 else y_lo
            gx = self.sample(t_lo + x, yx, spline_p)[0]
            if gx < 0.0:
                a, ga = x, gx
            else:
                b, gb = x, gx
            if x_prev is not None and x != x_prev and gx != g_prev:
                slope = (gx - g_prev) / (x - x_prev)
            x_new = x - gx / slope if slope > 0.0 else 0.5 * (a + b)
            if not a <= x_new <= b:
                x_new = (a * gb - b * ga) / (gb - ga)  # regula falsi inside the bracket
            if abs(x_new - x) <= _SWITCH_XTOL_S or gx == 0.0 or b - a <= _SWITCH_XTOL_S:
                break  # the next step would move x less than the tolerance
            x_prev, g_prev, x = x, gx, x_new
        return float(t_lo + x), yx


def _cubic_root_estimate(t, g, k):
    """Root in (t[k], t[k+1]) of the cubic through g at up to four samples around k, and the cubic's slope there.

    Falls back to the secant of the bracket (and its slope) when fewer than
    four samples exist or the cubic has no single root inside.
    """
    slope = (g[k + 1] - g[k]) / (t[k + 1] - t[k])
    secant = (t[k] - g[k] / slope, slope)
    lo, hi = max(k - 1, 0), min(k + 3, t.size)
    if hi - lo < 4:
        return secant
    coef = np.polyfit(t[lo:hi] - t[k], g[lo:hi], 3)
    roots = np.roots(coef)
    real = roots[np.abs(roots.imag) < 1e-12].real
    inside = real[(real > 0.0) & (real < t[k + 1] - t[k])]
    if inside.size != 1:
        return secant
    x = float(inside[0])
    d = float(np.polyval(np.polyder(coef), x))
    return (t[k] + x, d) if d > 0.0 else secant


_CHUNK_SAMPLES = 90
"""Samples per integrator run while a switch is awaited (see :meth:`_Runner.trajectory`)."""
_SWITCH_XTOL_S = 1e-13
"""The switch time is located until successive estimates agree to this (s)."""

_RUNNERS: dict = {}


def _runner(eq: PhaseEquations, n_nodes: int, rtol: float, atol: float) -> _Runner:
    """The compiled machinery for ``eq``, kept as long as ``eq`` lives (keyed by identity)."""
    key = (id(eq), n_nodes, float(rtol), float(atol))
    hit = _RUNNERS.get(key)
    if hit is not None and hit[0]() is eq:
        return hit[1]
    runner = _Runner(eq, n_nodes, rtol, atol)
    _purge(_RUNNERS)
    _RUNNERS[key] = (weakref.ref(eq), runner)
    return runner


def _purge(cache: dict) -> None:
    """Drop entries whose object has been garbage-collected (its id may be reused)."""
    for key in [k for k, (ref, _) in cache.items() if ref() is None]:
        del cache[key]


# --------------------------------------------------------------------------- compiling to C

NATIVE_ENV = "GAITLADDER_NATIVE"
"""Set to ``0`` to evaluate the equations in CasADi's virtual machine instead of compiled C (same results, ~3x slower)."""
_COMPILE_FLAGS = ("-O2", "-fPIC", "-shared")
_NATIVE_STATE = {"failed": None}


def _native(functions):
    """The CasADi functions compiled to one shared library and loaded, or the functions themselves when that fails.

    The C source is hashed, so a library is compiled once per machine and
    reused from the cache directory by later processes.
    """
    if os.environ.get(NATIVE_ENV, "1") == "0" or _NATIVE_STATE["failed"]:
        return list(functions)
    try:
        # Placeholder names are replaced by ones carrying the source hash, so that
        # different equations never share a C symbol in one process.
        gen = ca.CodeGenerator("gaitladder_eq.c")
        for fn in functions:
            gen.add(fn)
        source = gen.dump()
        digest = hashlib.sha256((source + repr(_COMPILE_FLAGS) + ca.__version__).encode()).hexdigest()[:20]
        names = [fn.name() for fn in functions]
        renamed = source
        for name in names:
            renamed = renamed.replace(name, f"{name.lower()}_{digest}")
        library = _compile(renamed, digest, os.environ.get("CC", "cc"))
        return [ca.external(f"{name.lower()}_{digest}", library, {"enable_fd": True}) for name in names]
    except (OSError, RuntimeError, subprocess.SubprocessError) as exc:
        _NATIVE_STATE["failed"] = str(exc)
        pywarnings.warn(f"gaitladder: equations not compiled to C ({exc}); simulations run in CasADi's "
                        f"virtual machine, ~3x slower", RuntimeWarning, stacklevel=3)
        return list(functions)


def _cache_dir() -> str:
    from gaitladder.dynamics.lagrange import cache_dir
    base = cache_dir()
    if base is not None:
        try:
            base.mkdir(parents=True, exist_ok=True)
            if os.access(base, os.W_OK):
                return str(base)
        except OSError:
            pass
    return tempfile.mkdtemp(prefix="gaitladder-")


def _compile(source: str, digest: str, compiler: str) -> str:
    directory = _cache_dir()
    library = os.path.join(directory, f"gaitladder_eq_{digest}.so")
    if os.path.exists(library):
        return library
    if shutil.which(compiler) is None:
        raise OSError(f"no C compiler {compiler!r} on PATH (set CC)")
    with tempfile.TemporaryDirectory(dir=directory) as work:
        c_file = os.path.join(work, "eq.c")
        with open(c_file, "w") as fh:
            fh.write(source)
        tmp_lib = os.path.join(work, "eq.so")
        proc = subprocess.run([compiler, *_COMPILE_FLAGS, c_file, "-o", tmp_lib, "-lm"],
                              capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"{compiler} failed: {proc.stderr.strip().splitlines()[-1:]}")
        os.replace(tmp_lib, library)  # atomic: a concurrent process sees the whole library or none
    return library


def _sample_times(duration_s):
    n = int(math.floor(duration_s / SAMPLE_INTERVAL_S + 1e-9))
    t = np.arange(n + 1) * SAMPLE_INTERVAL_S
    if duration_s - t[-1] > 1e-12:
        t = np.append(t, duration_s)
    return t


def _initial_vector(eq: PhaseEquations, initial: InitialState) -> np.ndarray:
    missing = [s for s in eq.coordinates if s not in initial.angles_rad or s not in initial.velocities_rps]
    if missing:
        raise ValueError(f"initial state lacks the angle or velocity of {', '.join(missing)} "
                         f"(model {eq.model.name}, phase {eq.phase} needs {', '.join(eq.coordinates)})")
    extra = sorted(set(initial.angles_rad) - set(eq.coordinates))
    if extra:
        raise ValueError(f"initial state names {', '.join(extra)}, which are not free in phase {eq.phase} "
                         f"of {eq.model.name}; free segments are {', '.join(eq.coordinates)}")
    q = [initial.angles_rad[s] for s in eq.coordinates]
    qd = [initial.velocities_rps[s] for s in eq.coordinates]
    y = np.array(q + qd, dtype=float)
    if not np.all(np.isfinite(y)):
        raise ValueError("initial state contains NaN or infinite values")
    return y


def _rhs(eq: PhaseEquations, moments: MomentSchedule, t, y):
    n = eq.n
    qdd = np.asarray(eq.accel_fn(y[:n], y[n:], moments(t))).ravel()
    return np.concatenate([y[n:], qdd])


def _switch_event(eq: PhaseEquations, moments: MomentSchedule):
    """Event function: >0 once the COP is ahead of the MTP (x_cop - x_mtp, times F_y)."""
    model = eq.model
    fc = model.foot_contact
    idx = eq.point_names.index(f"{fc.segment}.mtp") if f"{fc.segment}.mtp" in eq.point_names else None
    n = eq.n

    def event(t, y):
        q, qd = y[:n], y[n:]
        qdd = np.asarray(eq.accel_fn(q, qd, moments(t))).ravel()
        out = np.asarray(eq.outputs_fn(q, qd, qdd)).ravel()
        mtp_x = float(np.asarray(eq.points_fn(q))[0, idx]) - model.root_origin_m[0]
        return out[2] - mtp_x * out[1]

    event.terminal = True
    event.direction = 1.0
    return event


def _carry_state(old: PhaseEquations, new: PhaseEquations, y) -> np.ndarray:
    locked = old.model.phase(old.phase).locked_rad
    n = old.n
    q = dict(zip(old.coordinates, y[:n]))
    qd = dict(zip(old.coordinates, y[n:]))
    for s in new.coordinates:
        if s not in q:
            q[s], qd[s] = locked[s], 0.0
    return np.array([q[s] for s in new.coordinates] + [qd[s] for s in new.coordinates])


def _assemble(model, pieces, moments, events, rtol, atol, method) -> SimulationResult:
    names = model.segment_names
    rows = {k: [] for k in ("t", "ang", "vel", "acc", "tau", "out", "phase")}
    for eq, tt, yy, sampled in pieces:
        if tt.size == 0:
            continue
        n = eq.n
        q, qd = yy[:, :n], yy[:, n:]
        if sampled is None:  # the scipy path: evaluate here
            tau = moments(tt)
            qdd = np.asarray(eq.accel_fn.map(tt.size)(q.T, qd.T, tau.T)).T
            out = np.asarray(eq.outputs_fn.map(tt.size)(q.T, qd.T, qdd.T)).T
            ang = np.asarray(eq.angles_fn.map(tt.size)(q.T)).T
        else:  # rows of _Runner.sample: switch, qdd, outputs, angles, moments
            qdd = sampled[1:1 + n].T
            out = sampled[1 + n:8 + n].T
            ang = sampled[8 + n:8 + n + len(names)].T
            tau = sampled[8 + n + len(names):].T
        idx = [eq.coordinates.index(s) if s in eq.coordinates else None for s in names]
        vel = np.zeros((tt.size, len(names)))
        acc = np.zeros_like(vel)
        for j, i in enumerate(idx):
            if i is not None:
                vel[:, j], acc[:, j] = qd[:, i], qdd[:, i]
        rows["t"].append(tt)
        rows["ang"].append(ang)
        rows["vel"].append(vel)
        rows["acc"].append(acc)
        rows["tau"].append(tau)
        rows["out"].append(out)
        rows["phase"] += [eq.phase] * tt.size
    cat = {k: np.concatenate(v) for k, v in rows.items() if k != "phase"}
    out = cat["out"]
    grf = out[:, 0:2]
    bw = model.total_mass_kg * model.gravity_mps2
    with np.errstate(divide="ignore", invalid="ignore"):
        cop = np.where(np.abs(grf[:, 1]) > 1e-6 * bw, out[:, 2] / grf[:, 1], np.nan) + model.root_origin_m[0]
    warnings = _physical_warnings(model, cat["t"], grf, cop, rows["phase"], cat["ang"])
    return SimulationResult(
        model=model, t_s=cat["t"], angles_rad=cat["ang"], velocities_rps=cat["vel"],
        accelerations_rps2=cat["acc"], moments_nm=cat["tau"], grf_n=grf, cop_x_m=cop,
        com_m=out[:, 3:5], kinetic_energy_j=out[:, 5], potential_energy_j=out[:, 6],
        phase=tuple(rows["phase"]), events=tuple(events), warnings=tuple(warnings),
        rtol=rtol, atol=atol, method=method)


def _physical_warnings(model, t, grf, cop, phases, angles):
    warnings = []
    neg = np.nonzero(grf[:, 1] < 0)[0]
    if neg.size:
        warnings.append(f"vertical GRF is negative from t = {t[neg[0]]:.3f} s: the foot would lift off")
    fc = model.foot_contact
    if fc is not None:
        ox = model.root_origin_m[0]
        heel_x, mtp_x = ox + fc.heel_m[0], ox + fc.mtp_m[0]
        flat = {p: fc.segment in model.phase(p).locked_rad for p in set(phases)}
        locked = np.array([flat[p] for p in phases], dtype=bool)
        tol = 1e-6
        outside = locked & ((cop < heel_x - tol) | (cop > mtp_x + tol))
        bad = np.nonzero(outside)[0]
        if bad.size:
            warnings.append(f"COP leaves the foot (heel..MTP) while it is held flat, first at t = {t[bad[0]]:.3f} s")
        # Free about the MTP, the foot must stay heel-up (angle <= 0, see conventions); the model has no
        # heel contact to stop it, so the result is unphysical from then on.
        foot = angles[:, model.segment_names.index(fc.segment)]
        below = np.nonzero(~locked & (foot > 1e-9))[0]
        if below.size:
            warnings.append(f"the heel goes below the ground (stance foot angle > 0) from t = {t[below[0]]:.3f} s: "
                            "the model has no heel contact after heel rise")
        turned = np.nonzero(~locked & (foot < -np.pi / 2))[0]
        if turned.size:
            warnings.append(f"the stance foot turns past vertical (angle < -90 deg) from t = {t[turned[0]]:.3f} s")
    return warnings


__all__ = ["InitialState", "Event", "SimulationResult", "simulate", "default_tolerances", "OUTPUT_NAMES"]
