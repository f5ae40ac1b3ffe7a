"""Forward simulation of a model description: :func:`simulate` checks its inputs, runs an integrator through the phases and assembles the result.

The state in each phase is ``(q, q')`` of that phase's free segments. A
transition fires on the upward zero crossing of its event's switching function
(:mod:`gaitladder.simulation.events`; for Models 4-5 the centre of pressure
reaching the metatarsal head); the state then crosses it by the transition's
reset (:mod:`gaitladder.simulation.state`: the freed foot starts from rest at
its locked angle, the other segments carry over, so no impulse acts).

Two integrators give the same trajectories (:mod:`gaitladder.simulation.integrators`):
by default SUNDIALS CVODES on equations compiled to C (~5 ms for a Model 5
run, see ``benchmarks/simulate.py``), or any ``solve_ivp`` method evaluating
the CasADi functions from Python (~50x slower), kept as an independent check.
"""
from __future__ import annotations

import math

import numpy as np

from gaitladder.dynamics.actuation import MomentSchedule
from gaitladder.dynamics.lagrange import OUTPUT_NAMES, derive
from gaitladder.model.description import ModelDescription
from gaitladder.simulation.integrators import integrator_for
from gaitladder.simulation.result import SAMPLE_INTERVAL_S, Event, SimulationResult, assemble, sample_times
from gaitladder.simulation.state import InitialState, check_resets, initial_vector
from gaitladder.simulation.warnings import SimWarning


def default_tolerances():
    """(rtol, atol) used unless given: tight enough that energy drifts < 1e-8 relative."""
    return 1e-10, 1e-12


def simulate(model: ModelDescription, *, moments: MomentSchedule, initial: InitialState,
             duration_s: float, phase: str | None = None, rtol: float | None = None,
             atol: float | None = None, method: str = "cvodes", start_s: float = 0.0,
             stop_s: float | None = None, start_phase: str | None = None) -> SimulationResult:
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
    start_s : float
        Start the integration at this time (s, on the moments' clock, 0 <= start_s < duration_s) from
        ``initial``: a piece of the window, e.g. one segment of a multiple-shooting re-simulation. The
        samples run from ``start_s`` to ``stop_s``.
    stop_s : float, optional
        End the integration here (s, ``start_s < stop_s <= duration_s``); default ``duration_s``.
    start_phase : str, optional
        The phase ``initial`` belongs to when following the transitions from a later phase than the
        first (ignored with ``phase``, which holds a phase throughout).

    Returns
    -------
    SimulationResult
        ``status`` -1 (``success`` False, ``message`` says why) when the
        integration fails; the samples then stop where it failed.

    Raises
    ------
    ValueError
        Bad input: duration, tolerances, moments or initial state that do not
        fit the model, or a transition reset the simulator does not implement.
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
    stop_s = duration_s if stop_s is None else stop_s
    if not (math.isfinite(start_s) and math.isfinite(stop_s) and 0.0 <= start_s < stop_s <= duration_s + 1e-12):
        raise ValueError(f"need 0 <= start_s < stop_s <= {duration_s} s, got start_s={start_s!r}, stop_s={stop_s!r}")
    follow = phase is None
    check_resets(model, follow=follow)
    first = phase or start_phase or model.phases[0].name
    model.phase(first)
    eq = derive(model, first)
    y0 = initial_vector(eq, initial)
    t_samples = sample_times(duration_s)
    if start_s > 0.0 or stop_s < duration_s:
        inside = t_samples[(t_samples > start_s + 1e-12) & (t_samples < stop_s - 1e-12)]
        t_samples = np.concatenate([[start_s], inside, [stop_s]])
    run = integrator_for(method)(model, eq, y0, moments, t_samples, follow=follow,
                                 rtol=rtol, atol=atol, method=method)
    return assemble(model, run, moments, rtol, atol, method)


__all__ = ["InitialState", "Event", "SimulationResult", "SimWarning", "simulate", "default_tolerances",
           "OUTPUT_NAMES", "SAMPLE_INTERVAL_S"]
