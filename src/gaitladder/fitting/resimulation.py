"""The re-simulation check of a fit: single shooting over the window, else multiple shooting from the fit's own states, with the growth rate that makes it necessary.

A fitted motion is the model's own only if the plain simulator, given the fitted moments, reproduces it.
Over the paper's 0.36 s window single shooting does (within 0.01 deg). Single support is an inverted
pendulum, though, and open-loop unstable: a perturbation grows like ``exp(lambda t)``, where ``lambda``
(1/s) is the largest real part of the eigenvalues of the linearised dynamics along the motion. Over a slow
walker's 0.9 s window the amplification reaches ~1e6 (Model 2 of Schreiber & Moissenet's 0.39 m/s
trial), so a difference far below the transcription's accuracy (the integrator's tolerance, the mesh's
4th-order error) carries single shooting tens of degrees away while the fitted motion is a true solution.
Then the window is cut into segments, each simulated from the fit's own state at its start (multiple
shooting, as the transcription itself is checked): each segment must reproduce the fit within the
tolerance, and the joints between segments are the fit's own states. Segments are as long as the growth
allows (an amplification of at most :data:`SEGMENT_AMPLIFICATION` each) and halved where one still deviates.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import casadi as ca
import numpy as np
from scipy.interpolate import CubicSpline

from gaitladder.conventions import DEG_PER_RAD
from gaitladder.fitting.transcription import phase_plan, phase_sequence, shared
from gaitladder.simulation.result import SimulationResult, concatenate
from gaitladder.simulation.simulator import InitialState, simulate

SEGMENT_AMPLIFICATION = 20.0
"""Largest growth ``exp(lambda L)`` a multiple-shooting segment of length ``L`` is planned for (dimensionless):
an error of 5e-3 deg at a segment's start may then grow to the 0.1 deg tolerance at its end."""
MIN_SEGMENT_S = 0.02
"""Shortest segment (s) a deviating one is halved to; shorter than this a deviation is the transcription's."""
MAX_SEGMENTS = 256
"""Most segments a re-simulation uses (a bound on its cost, ~5 ms a segment)."""


@dataclass(frozen=True)
class Resimulation:
    """How a fit was re-simulated, and how far it was from the fit.

    Attributes
    ----------
    simulation : SimulationResult
        The re-simulation over the whole window (multiple shooting: its segments joined in time order).
    deviation_deg : float
        Largest angle difference (deg) between the fit's trajectory and the re-simulation (inf on failure).
    at_s : float
        Where it occurs, s (NaN when the re-simulation failed).
    mode : {"single shooting", "multiple shooting"}
    segment_starts_s : tuple of float
        Start time (s) of each segment (``(0.0,)`` for single shooting).
    single_shooting_deviation_deg : float
        The single-shooting deviation (deg), also when multiple shooting was used (inf on failure).
    growth_rate_per_s : float
        Largest real part of the eigenvalues of the linearised open-loop dynamics (moments as functions of
        time), averaged over the fit's points, 1/s; ``exp(growth_rate_per_s * T)`` is the window's
        amplification. NaN when not computed (single shooting sufficed).
    failed : str or None
        Why a segment's integration failed, else None.
    segment_states : tuple of (float, str, InitialState)
        Each segment's start: time (s), phase and the fit's state there (what re-runs it: ``simulate(...,
        start_s=, start_phase=, initial=)``).
    """

    simulation: SimulationResult
    deviation_deg: float
    at_s: float
    mode: str
    segment_starts_s: tuple
    single_shooting_deviation_deg: float
    growth_rate_per_s: float
    failed: str | None = None
    segment_states: tuple = ()

    def describe(self) -> str:
        """One line: the mode, and why when it is multiple shooting."""
        if self.mode == "single shooting":
            return f"single shooting: deviation {self.deviation_deg:.3g} deg"
        T = float(self.simulation.t_s[-1]) if self.simulation.t_s.size else float("nan")
        return (f"multiple shooting over {len(self.segment_starts_s)} segments: deviation {self.deviation_deg:.3g} "
                f"deg (single shooting {self.single_shooting_deviation_deg:.3g} deg: the open-loop growth rate is "
                f"{self.growth_rate_per_s:.2f} 1/s, an amplification of {_amplification(self.growth_rate_per_s, T)}"
                f" over the {T:.2f} s window)")


def _amplification(rate, T) -> str:
    if not math.isfinite(rate):
        return "unknown"
    exponent = rate * T / math.log(10.0)
    return f"~1e{exponent:.0f}" if exponent > 3 else f"{math.exp(rate * T):.3g}x"


def resimulate(model, *, moments, guess, duration_s: float, phase_held: str | None,
               tolerance_deg: float) -> Resimulation:
    """Re-simulate a fit: single shooting, else multiple shooting from the fit's own states.

    Parameters
    ----------
    model : ModelDescription
    moments : MomentSchedule
        The fitted moments (N*m) over ``[0, duration_s]``.
    guess : Guess
        The fit's trajectory at its points: ``t_s`` (P,) s, ``angles_rad`` and ``velocities_rps`` (P, S) of every
        segment, ``switch_times_s`` (s).
    duration_s : float
        The window, s.
    phase_held : str or None
        The phase held throughout, else the model's phases are followed.
    tolerance_deg : float
        Largest allowed angle deviation, deg.
    """
    single = simulate(model, moments=moments, initial=_state_at(model, guess, 0, phase_held), duration_s=duration_s,
                      phase=phase_held)
    dev, at = _deviation(single, guess, 0.0, duration_s)
    if dev <= tolerance_deg:
        return Resimulation(single, dev, at, "single shooting", (0.0,), dev, float("nan"),
                            segment_states=((0.0, _phase_at(model, guess, 0.0, phase_held),
                                             _state_at(model, guess, 0, phase_held)),))
    rate = growth_rate_per_s(model, moments=moments, guess=guess, phase_held=phase_held)
    n0 = 2 if not math.isfinite(rate) or rate <= 0 else math.ceil(rate * duration_s / math.log(SEGMENT_AMPLIFICATION))
    starts = _valid_points(guess, phase_held)
    first = sorted({int(starts[np.argmin(np.abs(guess.t_s[starts] - t))])
                    for t in np.linspace(0.0, duration_s, max(2, min(n0, MAX_SEGMENTS)) + 1)[:-1]} | {0})
    # Segments run between the fit's points (by index, so that halving always shrinks one); the last to the end.
    work = [(i, j) for i, j in zip(first, first[1:] + [None])]
    pieces, failed = {}, None
    while work:
        i, j = work.pop(0)
        end_s = duration_s if j is None else float(guess.t_s[j])
        t0 = float(guess.t_s[i])
        start = (t0, _phase_at(model, guess, t0, phase_held), _state_at(model, guess, i, phase_held))
        sim = simulate(model, moments=moments, initial=start[2], duration_s=duration_s, phase=phase_held,
                       start_s=t0, stop_s=end_s, start_phase=start[1])
        d, t_at = _deviation(sim, guess, t0, end_s)
        inner = [k for k in starts if i < k < (len(guess.t_s) if j is None else j)]
        if (d > tolerance_deg and inner and end_s - t0 > 2 * MIN_SEGMENT_S
                and len(pieces) + len(work) + 2 <= MAX_SEGMENTS):
            mid = 0.5 * (t0 + end_s)
            k = min(inner, key=lambda k: abs(guess.t_s[k] - mid))
            work[:0] = [(i, k), (k, j)]
            continue
        if not sim.success and failed is None:
            failed = f"segment from {t0:.3f} s: {sim.message}"
        pieces[t0] = (sim, d, t_at, start)
    order = tuple(sorted(pieces))
    worst = max(order, key=lambda s: pieces[s][1])
    joined = concatenate([pieces[s][0] for s in order])
    return Resimulation(joined, pieces[worst][1], pieces[worst][2], "multiple shooting", order, dev, rate, failed,
                        segment_states=tuple(pieces[s][3] for s in order))


def resimulate_segments(model, *, moments, segment_states, duration_s: float, phase_held: str | None):
    """Re-run a re-simulation from its segments' start states (``Resimulation.segment_states``), joined in time.

    Each segment runs from its start to the next one's (the last to ``duration_s``), following the phases.
    """
    runs = []
    for k, (t0, phase, state) in enumerate(segment_states):
        stop = segment_states[k + 1][0] if k + 1 < len(segment_states) else duration_s
        runs.append(simulate(model, moments=moments, initial=state, duration_s=duration_s, phase=phase_held,
                             start_s=t0, stop_s=stop, start_phase=phase))
    return concatenate(runs)


def _phase_at(model, guess, t_s: float, phase_held):
    if phase_held:
        return phase_held
    phases = phase_sequence(model)
    k = sum(1 for ts in guess.switch_times_s if t_s > ts + 1e-12)
    return phases[min(k, len(phases) - 1)]


def _valid_points(guess, phase_held) -> np.ndarray:
    """Indices of the fit's points a segment may start at: all but a switch point (whose state is both phases')
    and the last."""
    t = guess.t_s
    ok = np.ones(t.size, dtype=bool)
    ok[-1] = False
    if not phase_held:
        for ts in guess.switch_times_s:
            ok &= np.abs(t - ts) > 1e-9
    return np.flatnonzero(ok)


def _state_at(model, guess, i: int, phase_held) -> InitialState:
    """The fit's state at its point ``i``: angle and rate of every segment free in the phase there."""
    phase = _phase_at(model, guess, float(guess.t_s[i]), phase_held)
    names = model.segment_names
    free = model.free_segments(phase)
    return InitialState(angles_rad={s: float(guess.angles_rad[i, names.index(s)]) for s in free},
                        velocities_rps={s: float(guess.velocities_rps[i, names.index(s)]) for s in free})


def _deviation(sim: SimulationResult, guess, a_s: float, b_s: float) -> tuple:
    """(largest angle difference deg, where s) between ``sim`` and the fit's points in ``[a_s, b_s]``."""
    inside = (guess.t_s >= a_s - 1e-12) & (guess.t_s <= b_s + 1e-12)
    t = guess.t_s[inside]
    ok = sim.success and sim.t_s.size >= 2 and sim.t_s[-1] >= t[-1] - 1e-9
    if not ok:
        return float("inf"), float("nan")
    gap = np.abs(CubicSpline(sim.t_s, sim.angles_rad, axis=0)(t) - guess.angles_rad[inside])
    k = np.unravel_index(np.argmax(gap), gap.shape)[0]
    return float(np.max(gap) * DEG_PER_RAD), float(t[k])


def growth_rate_per_s(model, *, moments, guess, phase_held=None) -> float:
    """Largest real eigenvalue part (1/s) of the linearised dynamics ``d(q, q')/dt``, averaged over the fit's points.

    The moments are functions of time (open loop), so the linearisation is of the accelerations in the state
    alone: ``A = [[0, I], [dq''/dq, dq''/dq']]``.
    """
    plan = phase_plan(model, (phase_held,) if phase_held else phase_sequence(model))
    names = model.segment_names
    rates = []
    for i, t in enumerate(guess.t_s):
        name = _phase_at(model, guess, float(t), phase_held)
        spec = next(s for s in plan if s.name == name)
        jac = _jacobian(spec)
        idx = [names.index(s) for s in spec.eq.coordinates]
        n = len(idx)
        J = np.asarray(jac(guess.angles_rad[i, idx], guess.velocities_rps[i, idx], moments(float(t)),
                           spec.dyn.params))
        A = np.block([[np.zeros((n, n)), np.eye(n)], [J]])
        rates.append(float(np.max(np.linalg.eigvals(A).real)))
    return float(np.mean(rates)) if rates else float("nan")


def _jacobian(spec) -> ca.Function:
    dyn = spec.dyn

    def build():
        n, m = spec.eq.n, len(spec.eq.moment_joints)
        q, qd, tau, p = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("tau", m), ca.SX.sym("p", dyn.params.size)
        acc = dyn.accel(q, qd, tau, p)
        return ca.Function("accel_jacobian", [q, qd, tau, p], [ca.jacobian(acc, ca.vertcat(q, qd))])
    return shared(("accel_jacobian", dyn.key), build)
