"""Initial guesses of a fit: full-model trajectories, the reference guess, multi-start perturbations, the starting state."""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from gaitladder.dynamics.actuation import node_times
from gaitladder.model.description import ModelDescription
from gaitladder.reference.gait_table import ModelReference
from gaitladder.simulation.simulator import InitialState


@dataclass(frozen=True)
class Guess:
    """An initial guess as full-model trajectories (every segment) on a time grid.

    Attributes
    ----------
    t_s : ndarray, shape (P,)
    angles_rad, velocities_rps, accelerations_rps2 : ndarray, shape (P, S)
        Every segment, in ``model.segment_names`` order (rad, rad/s, rad/s^2).
    nodes_nm : ndarray, shape (K, m)
        Moment nodes, N*m.
    switch_times_s : tuple of float
        One per phase transition (empty for one phase), s.
    """

    t_s: np.ndarray
    angles_rad: np.ndarray
    velocities_rps: np.ndarray
    accelerations_rps2: np.ndarray
    nodes_nm: np.ndarray
    switch_times_s: tuple = ()

    def at(self, t):
        """(angles, velocities, accelerations), each (len(t), S), by linear interpolation."""
        def f(a):
            return np.column_stack([np.interp(t, self.t_s, a[:, i]) for i in range(a.shape[1])])
        return f(self.angles_rad), f(self.velocities_rps), f(self.accelerations_rps2)


def reference_guess(reference: ModelReference, n_nodes: int) -> Guess:
    """The reference's own kinematics and its moments at the nodes (no switch times)."""
    t = reference.t_s
    acc = np.gradient(reference.velocities_rps, t, axis=0)
    nodes = reference.at(node_times(reference.duration_s, n_nodes))[2]
    return Guess(t_s=t, angles_rad=reference.angles_rad, velocities_rps=reference.velocities_rps,
                 accelerations_rps2=acc, nodes_nm=nodes)


def perturb(guess: Guess, rng: np.random.Generator, size: float, duration_s: float) -> Guess:
    """A multi-start guess: the moment nodes (and switch times) moved by seeded noise of ``size`` times their spread."""
    spread = np.std(guess.nodes_nm, axis=0) + 1.0
    nodes = guess.nodes_nm + rng.normal(0.0, size, guess.nodes_nm.shape) * spread
    times = tuple(float(np.clip(ts + rng.normal(0.0, size) * 0.2 * duration_s, 0.1 * duration_s, 0.95 * duration_s))
                  for ts in guess.switch_times_s)
    return replace(guess, nodes_nm=nodes, switch_times_s=tuple(sorted(times)))


def initial_state(model: ModelDescription, phase: str, guess: Guess) -> InitialState:
    """The guess's first sample as the initial state of ``phase``'s free segments."""
    names = model.segment_names
    free = model.free_segments(phase)
    return InitialState(angles_rad={s: float(guess.angles_rad[0, names.index(s)]) for s in free},
                        velocities_rps={s: float(guess.velocities_rps[0, names.index(s)]) for s in free})


def spread_switch_times(first_s: float, n_switches: int, duration_s: float) -> tuple:
    """Switch-time guesses: the first as given, later ones evenly spaced between it and the end of the window (s)."""
    if n_switches == 0:
        return ()
    rest = np.linspace(first_s, duration_s, n_switches + 1)[1:-1] if n_switches > 1 else []
    return (float(first_s),) + tuple(float(t) for t in rest)
