"""The integrators behind :func:`gaitladder.simulation.simulate`, one module each, all with the :class:`Integrator` signature."""
from __future__ import annotations

from typing import Callable, Protocol

import numpy as np

from gaitladder.simulation.result import STATUS_FAILED, STATUS_FINISHED, Run


class Integrator(Protocol):
    """``run(model, eq, y0, moments, t_samples, *, follow, rtol, atol, method) -> Run``.

    Integrate from ``y0`` (2n,) of the phase of ``eq`` at ``t_samples[0]`` to
    ``t_samples[-1]`` (s), following the model's transitions when ``follow``;
    report states at ``t_samples``, the events, and the status. Integration
    failure is a status, not an exception.
    """

    def __call__(self, model, eq, y0: np.ndarray, moments, t_samples: np.ndarray, *, follow: bool,
                 rtol: float, atol: float, method: str) -> Run: ...


def chatter_message(model, events) -> str | None:
    """Why to stop when the last transitions all fire at one instant more often than the model has phases.

    A cyclic model (Model 6's swap closes its phases into a loop) whose every switching condition holds at
    once (e.g. a body that has fallen) would otherwise switch for ever without advancing time.
    """
    k = 2 * len(model.phases) + 1
    if len(events) < k or len({round(e.time_s, 12) for e in events[-k:]}) != 1:
        return None
    return (f"the transitions chatter at t = {events[-1].time_s:.6f} s: every phase's switch condition holds at "
            "once (the model has left its contacts' physical range, e.g. fallen); check the moments and initial state")


def cross(model, transition, eq, y_end, *, time_s: float, from_phase: str, events: list):
    """Record ``transition``'s event at ``time_s`` (s) in ``events`` and carry the state ``y_end`` across it.

    Returns ``(stuck, new_eq, y0)``: ``stuck`` is :func:`chatter_message`'s reason to stop (then ``new_eq`` and
    ``y0`` are None), else None with the next phase's equations and its start state (the transition's reset).
    """
    from gaitladder.dynamics.lagrange import derive
    from gaitladder.simulation.result import Event
    from gaitladder.simulation.state import reset
    events.append(Event(name=transition.event, time_s=time_s, from_phase=from_phase, to_phase=transition.to_phase))
    stuck = chatter_message(model, events)
    if stuck is not None:
        return stuck, None, None
    new_eq = derive(model, transition.to_phase)
    return None, new_eq, reset(transition, eq, new_eq, y_end)


def run_ends_at(switch_time_s: float, t_samples: np.ndarray) -> bool:
    """Whether a transition at ``switch_time_s`` (s) ends the run: only when no sample is left for the next phase.

    The one rule both integrators follow: a sample at a switch's instant is the next phase's (after the reset),
    so a switch on the last sample still gives the next phase that sample, and the run ends after the switch only
    when it lies past ``t_samples[-1]``.
    """
    return switch_time_s > t_samples[-1]


PhaseRun = Callable[..., tuple]
"""``phase_run(eq, transition, t0, y0) -> (piece, switch, failure)``: one phase integrated from ``(t0, y0)``.

``piece``: the phase's :class:`Piece` (its samples at and after ``t0``, before the switch), or None;
``switch``: ``(time_s, state)`` where ``transition``'s event fires (None: the duration ended first or there
is no transition); ``failure``: None, or why the integration failed (then ``switch`` is None).
"""


def run_phases(model, eq, y0, t_samples: np.ndarray, *, follow: bool, phase_run: PhaseRun) -> Run:
    """Phase after phase from ``y0`` of ``eq``'s phase at ``t_samples[0]``: the loop every integrator shares.

    ``phase_run`` (:data:`PhaseRun`) integrates one phase; here each switch is recorded and crossed
    (:func:`cross`), and the run ends as :func:`run_ends_at` says, on a failure, or on transitions that chatter.
    """
    pieces, events = [], []
    t0, current = float(t_samples[0]), eq.phase
    while True:
        transition = model.transition_from(current) if follow else None
        piece, switch, failure = phase_run(eq, transition, t0, y0)
        if piece is not None:
            pieces.append(piece)
        if failure is not None:
            return Run(tuple(pieces), tuple(events), STATUS_FAILED, failure)
        if switch is None:
            break
        t_switch, y_end = switch
        stuck, eq, y0 = cross(model, transition, eq, y_end, time_s=t_switch, from_phase=current, events=events)
        if stuck is not None:
            return Run(tuple(pieces), tuple(events), STATUS_FAILED, stuck)
        current, t0 = transition.to_phase, t_switch
        if run_ends_at(t_switch, t_samples):
            break
    return Run(tuple(pieces), tuple(events), STATUS_FINISHED, "the end of the duration was reached")


def integrator_for(method: str) -> Integrator:
    """``"cvodes"`` -> the compiled CVODES path; any other name -> ``solve_ivp`` with that method."""
    if method == "cvodes":
        from gaitladder.simulation.integrators.cvodes import run
    else:
        from gaitladder.simulation.integrators.scipy_ivp import run
    return run
