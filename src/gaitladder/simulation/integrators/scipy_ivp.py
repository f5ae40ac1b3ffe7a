"""The reference integrator: any ``scipy.integrate.solve_ivp`` method on the CasADi functions, evaluated from Python."""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from gaitladder.simulation.events import switching_function
from gaitladder.simulation.integrators import cross, run_ends_at
from gaitladder.simulation.result import STATUS_FAILED, STATUS_FINISHED, Piece, Run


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
    current, pieces, events, t0 = eq.phase, [], [], 0.0
    while True:
        transition = model.transition_from(current) if follow else None
        ev = _event(eq, transition, moments) if transition else None
        if ev is not None and ev(t0, y0) >= 0.0:
            t_switch, y_end = t0, y0  # already at or past the switch: switch at once
        else:
            sol = solve_ivp(lambda t, y: _rhs(eq, moments, t, y), (t0, duration_s), y0, method=method,
                            rtol=rtol, atol=atol, dense_output=True, events=[ev] if ev else None)
            t_end = float(sol.t[-1])
            tt = t_samples[(t_samples >= t0) & (t_samples <= t_end)]
            if (t_end < duration_s or sol.status == 1) and tt.size and tt[-1] >= t_end:
                tt = tt[:-1]  # the sample at a switch (or a failure) is not this phase's: see run_ends_at
            ok = tt.size and sol.sol is not None and sol.t.size > 1
            states = sol.sol(tt).T if ok else np.empty((0, y0.size))
            pieces.append(Piece(eq, tt[:states.shape[0]], states, None))
            if sol.status < 0:
                return Run(tuple(pieces), tuple(events), STATUS_FAILED,
                           f"integration failed in phase {current} at t = {t_end:.6f} s: {sol.message}")
            if sol.status != 1:
                break
            t_switch, y_end = float(sol.t_events[0][0]), sol.y_events[0][0]
        stuck, new_eq, y0 = cross(model, transition, eq, y_end, time_s=t_switch, from_phase=current, events=events)
        if stuck is not None:
            return Run(tuple(pieces), tuple(events), STATUS_FAILED, stuck)
        eq, current, t0 = new_eq, transition.to_phase, t_switch
        if run_ends_at(t_switch, t_samples):
            break
    return Run(tuple(pieces), tuple(events), STATUS_FINISHED, "the end of the duration was reached")
