"""The fit's cost: error scales, the point integrand, the one quadrature (Simpson on the mesh), tracking_cost and tracking_metrics.

Cost (all terms are time averages over the window):

* each segment's angle error divided by ``s_q`` and its velocity error by
  ``s_qd``, where ``s_q`` (``s_qd``) is the standard deviation over time of
  that segment's reference angle (velocity), floored at 0.5 deg (10 deg/s) --
  so an error the size of the segment's own typical excursion counts 1, angle
  and velocity count alike, and a segment whose reference hardly moves (the
  vertical HAT) is held to a fraction of a degree;
* ``moment_weight`` times the squared difference from the reference (Winter's)
  moments divided by ``body mass * 1 N*m/kg``: the regulariser that keeps the
  ill-posed tracking problem near physiological moments (chosen by the sweep
  in ``benchmarks/moment_weight_sweep.py``);
* ``hyperextension_weight`` times the squared knee hyperextension in units of
  0.5 deg, beyond the reference's own: a knee may extend as far as the measured knee does
  (in 13 of Schreiber & Moissenet's 26 shared strides a knee measures 0.5-7.4 deg past straight, and
  held at 0 the thigh of 2014022's fast stride tracked to 3.97 deg RMS instead of 0.12), never further;
* ``weighting="progressive"`` multiplies the tracking terms by ``1 + 2 t/T``
  (the paper's suggestion that later errors should count more).

The integrand is one CasADi function, :func:`point_cost_function`; every
transcription and the multi-start scoring (:class:`SampledCost`) evaluate it,
the latter at the points of :func:`simpson_points` (the collocation mesh's
interval ends and midpoints, Simpson weights), so a trial's score is the
solver's own cost of that trial.
"""
from __future__ import annotations

import hashlib
import math

import casadi as ca
import numpy as np
from scipy.interpolate import CubicSpline

from gaitladder.conventions import DEG_PER_RAD, joint_angles_from_segment_angles
from gaitladder.dynamics.actuation import node_times, spline_basis
from gaitladder.model.description import ModelDescription
from gaitladder.reference.gait_table import ModelReference

KNEES = (("stance_knee", "stance_thigh", "stance_shank"), ("swing_knee", "swing_thigh", "swing_shank"))
MIN_ANGLE_SCALE_RAD = 0.5 / DEG_PER_RAD
"""Floor of a segment's angle-error scale (0.5 deg), for segments whose reference hardly moves (the HAT)."""
MIN_VELOCITY_SCALE_RPS = 10.0 / DEG_PER_RAD
"""Floor of a segment's velocity-error scale (10 deg/s)."""
N_WEIGHT_EXTRAS = 6
"""Entries of :func:`cost_weights` beyond the 2S error scales: moment scale, moment weight, hyperextension weight,
duration, and each knee's allowed hyperextension."""
REFERENCE_NODES = 73
"""Nodes of the not-a-knot spline through which every transcription sees the reference (5 ms apart over 0.36 s)."""


def stance_foot(model: ModelDescription) -> str | None:
    """The stance foot segment, or None when the contact is the root pivot."""
    return model.foot_contact.segment if model.foot_contact is not None else None


def error_scales(reference: ModelReference) -> tuple[np.ndarray, np.ndarray]:
    """Per-segment error scales of the cost: (angle rad (S,), velocity rad/s (S,)), see the module docstring."""
    s_q = np.maximum(np.std(reference.angles_rad, axis=0), MIN_ANGLE_SCALE_RAD)
    s_qd = np.maximum(np.std(reference.velocities_rps, axis=0), MIN_VELOCITY_SCALE_RPS)
    return s_q, s_qd


def tracked_mask(model: ModelDescription, opts) -> np.ndarray:
    """(S,) 1 for every segment whose angle and rate are tracking targets, 0 for the untracked stance foot."""
    foot = stance_foot(model)
    return np.array([0.0 if (s == foot and not opts.track_stance_foot) else 1.0 for s in model.segment_names])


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


def weight_count(n_segments: int) -> int:
    """Length of :func:`cost_weights` for a model of ``n_segments`` segments."""
    return 2 * n_segments + N_WEIGHT_EXTRAS


def cost_weights(model: ModelDescription, reference: ModelReference, opts) -> np.ndarray:
    """The numbers of :func:`point_cost_function`'s ``w`` input: (2S + 6,).

    ``[s_q (S) rad, s_qd (S) rad/s, moment scale N*m (body mass * 1 N*m/kg), moment_weight,
    hyperextension_weight, duration s, allowed stance and swing knee hyperextension rad]``;
    ``moment_weight`` None counts as 0.
    """
    s_q, s_qd = error_scales(reference)
    return np.concatenate([s_q, s_qd, [float(model.total_mass_kg), float(opts.moment_weight or 0.0),
                                       float(opts.hyperextension_weight), float(reference.duration_s)],
                           allowed_hyperextension_rad(reference)])


def allowed_hyperextension_rad(reference: ModelReference) -> np.ndarray:
    """(2,) how far (rad, >= 0) the stance and swing knees may extend past straight: as far as the reference's do."""
    names = reference.model.segment_names
    out = np.zeros(len(KNEES))
    for k, (_, thigh, shank) in enumerate(KNEES):
        if thigh in names and shank in names:
            a = reference.angles_rad
            flex = joint_angles_from_segment_angles(0.0, a[:, names.index(thigh)], a[:, names.index(shank)])["knee_flexion"]
            out[k] = max(0.0, -float(np.min(flex)))
    return out


def point_cost_function(model: ModelDescription, opts) -> ca.Function:
    """SX integrand of one time point: ``(qf (S,) rad, qdf (S,) rad/s, tau (m,) N*m, ref (2S+m,), t s, w (2S+4,)) -> (1,)``.

    ``ref`` is the reference's angles, rates and moments at ``t``; ``w`` is
    :func:`cost_weights` (reference- and subject-dependent numbers are inputs, so
    one compiled NLP serves every reference and subject). Only the tracked set and
    the weighting are built in.
    """
    names = model.segment_names
    S, m = len(names), len(model.moment_joints)
    track = tracked_mask(model, opts)
    qf, qdf = ca.SX.sym("qf", S), ca.SX.sym("qdf", S)
    tau, ref, t, w = (ca.SX.sym("tau", m), ca.SX.sym("ref", 2 * S + m), ca.SX.sym("t"),
                      ca.SX.sym("w", weight_count(S)))
    s_q, s_qd, tau_scale, moment_w, hyper_w, duration = w[:S], w[S:2 * S], w[2 * S], w[2 * S + 1], w[2 * S + 2], w[2 * S + 3]
    allowed = w[2 * S + 4:2 * S + 4 + len(KNEES)]
    tr = ca.DM(track)
    err = ca.sumsqr(tr * (qf - ref[:S]) / s_q) + ca.sumsqr(tr * (qdf - ref[S:2 * S]) / s_qd)
    if opts.weighting == "progressive":
        err = err * (1.0 + 2.0 * t / duration)
    reg = moment_w * ca.sumsqr((tau - ref[2 * S:]) / tau_scale) if m else 0
    hyper = 0
    for k, (_, thigh, shank) in enumerate(KNEES):
        if thigh in names and shank in names:
            flex = joint_angles_from_segment_angles(0.0, qf[names.index(thigh)], qf[names.index(shank)])["knee_flexion"]
            hyper += ca.fmax(-flex - allowed[k], 0) ** 2 / MIN_ANGLE_SCALE_RAD ** 2
    integrand = err / float(track.sum()) + reg / max(m, 1) + hyper_w * hyper
    # w is made of NLP parameters: no derivative of it, so the NLP's Hessian skips its adjoints at every point.
    return ca.Function("cost_point", [qf, qdf, tau, ref, t, w], [integrand],
                       {"is_diff_in": [True] * 5 + [False]})


def reference_matrix(reference: ModelReference) -> np.ndarray:
    """(REFERENCE_NODES, 2S + m) node values of the reference spline: angles rad, rates rad/s, moments N*m."""
    a, v, tau = reference.at(node_times(reference.duration_s, REFERENCE_NODES))
    return np.hstack([a, v, tau])


def reference_digest(reference: ModelReference) -> str:
    """A hex digest of :func:`reference_matrix` (what a transcription that builds the reference in depends on)."""
    return hashlib.sha256(np.ascontiguousarray(reference_matrix(reference)).tobytes()).hexdigest()


def reference_columns(matrix: np.ndarray, t_s: np.ndarray, duration_s: float) -> np.ndarray:
    """(2S + m, P) reference at times ``t_s`` (P,) from :func:`reference_matrix`."""
    return (spline_basis(np.asarray(t_s, dtype=float), duration_s=duration_s, n_nodes=REFERENCE_NODES) @ matrix).T


def simpson_points(duration_s: float, n_intervals: int) -> tuple[np.ndarray, np.ndarray]:
    """The cost's quadrature on a uniform mesh: times (2N+1,) s (interval ends and midpoints), weights (2N+1,) / duration.

    Simpson's rule on every interval: ``cost = weights @ integrand(times)``.
    """
    h = duration_s / n_intervals
    t = np.linspace(0.0, duration_s, 2 * n_intervals + 1)
    w = np.zeros(t.size)
    w[0:-1:2] += h / 6
    w[1::2] += 4 * h / 6
    w[2::2] += h / 6
    return t, w / duration_s


class SampledCost:
    """The solver's cost of sampled trajectories: :func:`point_cost_function` at :func:`simpson_points`.

    Built once per fit (the integrand, the quadrature and the reference at its points), called per trial.
    """

    def __init__(self, model: ModelDescription, reference: ModelReference, opts):
        self.T = reference.duration_s
        self.tq, self.wq = simpson_points(self.T, opts.n_intervals)
        self.ref = reference_columns(reference_matrix(reference), self.tq, self.T)
        self.w = np.repeat(cost_weights(model, reference, opts)[:, None], self.tq.size, axis=1)
        self.f = point_cost_function(model, opts).map(self.tq.size)

    def __call__(self, t_s, angles_rad, velocities_rps, moments_nm) -> float:
        """Cost of samples ``t_s`` (N,) s, ``angles_rad``/``velocities_rps`` (N, S), ``moments_nm`` (N, m).

        inf when the samples do not span the window or are not finite.
        """
        if (t_s.size < 4 or abs(t_s[-1] - self.T) > 1e-9 or not np.all(np.isfinite(angles_rad))
                or not np.all(np.isfinite(velocities_rps))):
            return math.inf
        tq = np.clip(self.tq, t_s[0], t_s[-1])
        qf = CubicSpline(t_s, angles_rad, axis=0)(tq).T
        qdf = CubicSpline(t_s, velocities_rps, axis=0)(tq).T
        tau = CubicSpline(t_s, moments_nm, axis=0)(tq).T if moments_nm.shape[1] else np.zeros((0, tq.size))
        values = np.asarray(self.f(qf, qdf, tau, self.ref, tq[None, :], self.w)).ravel()
        total = float(values @ self.wq)
        return total if math.isfinite(total) else math.inf


def simulated_cost(model: ModelDescription, reference: ModelReference, opts, t_s, angles_rad, velocities_rps,
                   moments_nm) -> float:
    """The solver's cost of a sampled trajectory (see :class:`SampledCost`; shapes there)."""
    return SampledCost(model, reference, opts)(t_s, angles_rad, velocities_rps, moments_nm)


def tracking_cost(sim, reference: ModelReference, *, options, with_moments: bool = True) -> float:
    """The fit's cost (module docstring) of a simulation: :func:`simulated_cost` of its samples.

    ``with_moments=False`` leaves out the pull towards the reference moments:
    the pure tracking error (plus the hyperextension penalty), comparable between
    fits with different weights.
    """
    from dataclasses import replace
    opts = options if with_moments else replace(options, moment_weight=0.0)
    return simulated_cost(sim.model, reference, opts, sim.t_s, sim.angles_rad, sim.velocities_rps, sim.moments_nm)


def tracking_metrics(sim, reference: ModelReference) -> dict:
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
