"""The reference integrator: any ``scipy.integrate.solve_ivp`` method on the CasADi functions, evaluated from Python."""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from gaitladder.simulation.events import switching_function
from gaitladder.simulation.integrators import run_phases
from gaitladder.simulation.result import Piece, Run


def _rhs(eq, moments, t, y):
    n = eq.n
    qdd = np.asarray(eq.accel_fn(y[:n], y[n:], moments(t))).ravel()
    return np.concatenate([y[n:], qdd])


def _event(eq, transition, moments):
    """solve_ivp event: the transition's switching function, terminal, upward crossings only."""
    fn, n = switching_function(eq, transition), eq.n

    def event(t, y):
        return float(fn(y[:n], y[n:], moments(t)))

    event.terminal = True
    event.direction = 1.0
    return event


def run(model, eq, y0, moments, t_samples, *, follow, rtol, atol, method) -> Run:
    """See :class:`gaitladder.simulation.integrators.Integrator`."""
    duration_s = float(t_samples[-1])

    def phase_run(eq, transition, t0, y0):
        ev = _event(eq, transition, moments) if transition else None
        if ev is not None and ev(t0, y0) >= 0.0:
            return None, (t0, y0), None  # already at or past the switch: switch at once
        sol = solve_ivp(lambda t, y: _rhs(eq, moments, t, y), (t0, duration_s), y0, method=method,
                        rtol=rtol, atol=atol, dense_output=True, events=[ev] if ev else None)
        t_end = float(sol.t[-1])
        tt = t_samples[(t_samples >= t0) & (t_samples <= t_end)]
        if (t_end < duration_s or sol.status == 1) and tt.size and tt[-1] >= t_end:
            tt = tt[:-1]  # the sample at a switch (or a failure) is not this phase's: see run_ends_at
        ok = tt.size and sol.sol is not None and sol.t.size > 1
        states = sol.sol(tt).T if ok else np.empty((0, y0.size))
        piece = Piece(eq, tt[:states.shape[0]], states, None)
        if sol.status < 0:
            return piece, None, f"integration failed in phase {eq.phase} at t = {t_end:.6f} s: {sol.message}"
        if sol.status != 1:
            return piece, None, None
        return piece, (float(sol.t_events[0][0]), sol.y_events[0][0]), None

    return run_phases(model, eq, y0, t_samples, follow=follow, phase_run=phase_run)
