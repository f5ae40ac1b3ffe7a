"""FitResult (a fitted model and its checks) and the re-simulation that makes one from a solution."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline

from gaitladder.conventions import DEG_PER_RAD
from gaitladder.dynamics.actuation import MomentSchedule, node_times
from gaitladder.fitting.cost import tracking_metrics
from gaitladder.fitting.options import RESIM_TOLERANCE_DEG, FitOptions
from gaitladder.model.description import ModelDescription
from gaitladder.reference.gait_table import ModelReference
from gaitladder.simulation.simulator import InitialState, SimulationResult, simulate
from gaitladder.simulation.warnings import SimWarning


def fit_warning(code: str, text: str, *, time_s: float = float("nan"), value: float | None = None) -> SimWarning:
    """A fit's own warning as a ``SimWarning`` (``code``, ``time_s`` s, ``text``, ``value``)."""
    return SimWarning(code, time_s, text, value)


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
        The optimiser's cost (dimensionless).
    status : str
        IPOPT's return status string of the final solve (as in ``fit.json``'s ``solver_status``).
    success : bool
        Whether the final solve converged (the same rule for every method) and its re-simulation ran to the end.
    message : str
        One line saying what happened (converged, or why not).
    iterations : int
        IPOPT iterations summed over all solves (the foot-flat stage included).
    wall_time_s : float
    resim_max_deviation_deg : float
        Largest angle difference between the optimiser's trajectory and the re-simulation.
    switch_time_s : float or None
        The optimiser's first switch (heel-rise) time, s.
    heel_rise_time_s : float or None
        The re-simulation's heel-rise event time, s.
    start_costs : tuple of float
        Cost of each trial point of the global stage (forward simulation; inf where it failed).
    phase_held : str or None
        The phase held throughout, when the fit was asked to hold one.
    warnings : tuple of str
        The re-simulation's warnings and the fit's own, as text (``fit.json``'s ``warnings``).
    switch_times_s : tuple of float
        The optimiser's switch times, one per phase transition, s.
    warning_details : tuple
        The same warnings as structured objects (``SimWarning``: code, time, text, value);
        ``str()`` of each is the entry of ``warnings``.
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
    message: str = ""
    switch_times_s: tuple = field(default_factory=tuple)
    warning_details: tuple = field(default_factory=tuple)


@dataclass(frozen=True)
class Solution:
    """What a transcription hands to the driver: the fitted variables and the optimiser's trajectory.

    ``t_s`` (P,) s and ``angles_rad`` (P, S) rad: the optimiser's trajectory; ``nodes_nm`` (K, m) N*m;
    ``switch_times_s`` s, one per transition; ``guess``: the solution as a :class:`Guess`, to start a finer mesh
    from.
    """

    initial: InitialState
    nodes_nm: np.ndarray
    t_s: np.ndarray
    angles_rad: np.ndarray
    switch_times_s: tuple
    cost: float
    status: str
    success: bool
    iterations: int
    start_costs: tuple
    guess: object = None


LONG_WINDOW_S = 0.5
"""Single support longer than this (s) is said to be the likely cause of a re-simulation that deviates: the
fits of a 0.355 s window re-simulate within 0.01 deg, of a 0.90 s one (slow walking) not within 0.1 deg."""


def finish(model, reference, opts, sol: Solution, wall_s: float, phase_held: str | None) -> FitResult:
    """Re-simulate ``sol`` with the plain simulator and measure it; the deviation check adds a warning."""
    moments = MomentSchedule(joints=model.moment_joints, times_s=node_times(reference.duration_s, opts.n_nodes),
                             nodes_nm=sol.nodes_nm)
    sim = simulate(model, moments=moments, initial=sol.initial, duration_s=reference.duration_s, phase=phase_held)
    warnings = list(sim.warnings)
    sim_ok = bool(getattr(sim, "success", True) and sim.t_s.size >= 2
                  and abs(float(sim.t_s[-1]) - reference.duration_s) < 1e-9)
    at = float("nan")
    if sim_ok:
        gap = np.abs(CubicSpline(sim.t_s, sim.angles_rad, axis=0)(sol.t_s) - sol.angles_rad)
        deviation = float(np.max(gap) * DEG_PER_RAD)
        at = float(sol.t_s[np.unravel_index(np.argmax(gap), gap.shape)[0]])
    else:
        deviation = float("inf")
        warnings.append(fit_warning("resimulation_failed", "the re-simulation of the fitted variables failed: "
                                    f"{getattr(sim, 'message', 'it stopped early')}"))
    if deviation > RESIM_TOLERANCE_DEG:
        fix = "refine the mesh (n_intervals)"
        if reference.duration_s > LONG_WINDOW_S:
            # Single support is unstable: over a long window the forward simulation amplifies differences far
            # below the transcription's accuracy (a slow walker's 0.9 s: about 4e6-fold in Model 2).
            fix = (f"the window is {reference.duration_s:.2f} s long and the forward simulation of single support "
                   "amplifies tiny differences over it; map it onto the paper's 0.36 s (--timing paper)")
        warnings.append(fit_warning(
            "resimulation_deviates", f"re-simulation deviates from the optimiser's trajectory by {deviation:.3f} deg "
            f"(> {RESIM_TOLERANCE_DEG} deg): {fix}", time_s=at, value=deviation))
    if not sol.success:
        warnings.append(fit_warning("not_converged", f"the optimiser did not converge: {sol.status}"))
    success = bool(sol.success and sim_ok)
    if not sol.success:
        message = f"the optimiser did not converge: {sol.status}"
    elif not sim_ok:
        message = f"the optimiser converged ({sol.status}) but the re-simulation of its variables failed"
    else:
        message = f"converged ({sol.status})"
    return FitResult(
        model=model, reference=reference, options=opts, initial=sol.initial, moments=moments, simulation=sim,
        optimiser_t_s=sol.t_s, optimiser_angles_rad=sol.angles_rad, cost=sol.cost, status=sol.status,
        success=success, message=message, iterations=sol.iterations, wall_time_s=wall_s,
        resim_max_deviation_deg=deviation, switch_time_s=sol.switch_times_s[0] if sol.switch_times_s else None,
        switch_times_s=tuple(sol.switch_times_s), heel_rise_time_s=sim.heel_rise_time_s(),
        start_costs=sol.start_costs, phase_held=phase_held, warnings=tuple(str(w) for w in warnings),
        warning_details=tuple(warnings),
        **(tracking_metrics(sim, reference) if sim_ok else _nan_metrics(model)))


def _nan_metrics(model) -> dict:
    nan = float("nan")
    return {"angle_rms_deg": {s: nan for s in model.segment_names},
            "velocity_rms_dps": {s: nan for s in model.segment_names},
            "moment_rms_nm": {j: nan for j in model.moment_joints}, "grf_rms_bw_pct": {"x": nan, "y": nan}}
