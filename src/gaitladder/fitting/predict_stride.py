"""Prediction of the half stride of a swap model (Model 6): the stride fit's constraints with effort in place of tracking, and the mean speed.

The NLP is :mod:`gaitladder.fitting.stride`'s (contacts as pins with
multipliers, unilateral and friction bounds, touch-down at rest, lift-off at
zero load, the swap closing the half stride, free phase durations adding up to
the half stride); a prediction changes two things:

* the objective: effort ``E`` of :mod:`gaitladder.fitting.effort` (the time
  mean of the squared joint moments over body mass, per joint; Simpson on each
  phase's mesh) plus a smoothness term ``w_s / (m (P-1)) sum ((tau_{i+1} -
  tau_i) / M)^2`` over consecutive collocation points (the stride NLP's moments
  are point values, not spline nodes);
* the constraints added: the mean speed (the step -- the new stance foot's
  root position after the swap -- equals ``speed * T_half``) and the joint
  ranges of :data:`gaitladder.fitting.predict.JOINT_RANGES_DEG` at every point.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
import time

import casadi as ca
import numpy as np

from gaitladder.dynamics.swap import swap_function_p
from gaitladder.fitting.effort import SMOOTHNESS_WEIGHT
from gaitladder.fitting.predict import joint_ranges
from gaitladder.fitting.stride import StrideFit, StrideOptions, _Stride, fit_stride, solve_stride


class _PredictStride(_Stride):
    """The stride NLP with the prediction's objective and constraints (module docstring)."""

    def __init__(self, model, reference, opts, *, speed_mps: float, smoothness_weight: float, welded=None):
        self.speed_mps, self.smoothness_weight = float(speed_mps), float(smoothness_weight)
        self.welded = welded
        super().__init__(model, reference, opts)

    def _build(self):
        super()._build()
        model, T, m = self.model, self.T, self.m
        names = model.segment_names
        scale = float(model.total_mass_kg)  # N*m per N*m/kg
        effort, diffs, g, lb, ub = 0, [], [], [], []
        for name, Q, QD, QDD, TAU, LAM, rows, duration, P in self.blocks:
            N = (P - 1) // 2
            w = np.zeros(P)
            for i in range(N):
                w[2 * i:2 * i + 3] += np.array([1.0, 4.0, 1.0]) / 6.0
            integrand = ca.sum1((TAU / scale) ** 2) / m
            effort = effort + ca.mtimes(integrand, ca.DM(w)) * (duration / N) / T
            diffs.append((TAU[:, 1:] - TAU[:, :-1]) / scale)
            for _, plus, minus, lo, hi in joint_ranges(model, welded=self.welded):
                angle = Q[2 + names.index(plus), :] - (Q[2 + names.index(minus), :] if minus is not None else 0.0)
                g.append(ca.vec(angle))
                lb.append(np.full(P, lo))
                ub.append(np.full(P, hi))
        D = ca.horzcat(*diffs)
        smooth = self.smoothness_weight * ca.sumsqr(D) / (m * D.shape[1])
        last = self.blocks[-1]
        q_end, qd_end = last[1][:, -1], last[2][:, -1]
        qs, _ = swap_function_p(self.eqs[-1], self.eqs[0])(q_end, qd_end, ca.DM(self.eqs[-1].params))
        g.append(qs[0] - self.speed_mps * T)  # the step over the half stride (the start's root x is 0)
        lb.append(np.zeros(1))
        ub.append(np.zeros(1))
        self.terms = {"effort": effort, "smoothness": smooth}
        self.nlp = {"x": self.nlp["x"], "f": effort + smooth, "g": ca.vertcat(self.nlp["g"], *g)}
        self.lbg, self.ubg = np.concatenate([self.lbg, *lb]), np.concatenate([self.ubg, *ub])


@dataclass(frozen=True)
class StridePrediction:
    """A predicted half stride.

    Attributes
    ----------
    fit : StrideFit
        The solution (the stride fit's form; nothing tracked).
    start : StrideFit or None
        The tracking fit it started from (None: started from the reference itself).
    speed_mps : float
        Asked mean speed, m/s.
    step_m : float
        The step (root x after the swap), m; ``step_m / half_stride_s`` is the achieved mean speed.
    half_stride_s : float
    effort, smoothness, objective : float
    wall_time_s : float
    """

    fit: StrideFit
    start: StrideFit | None
    speed_mps: float
    step_m: float
    half_stride_s: float
    effort: float
    smoothness: float
    objective: float
    wall_time_s: float

    @property
    def com_speed_mps(self) -> float:
        """Mean speed of the periodic gait (every point of it, the centre of mass too), m/s."""
        return self.step_m / self.half_stride_s


def predict_stride(model, reference, *, speed_mps: float, smoothness_weight: float = SMOOTHNESS_WEIGHT,
                   start: str = "fit", options: StrideOptions | None = None, welded=None) -> StridePrediction:
    """The effort-minimising half stride of ``model`` at ``speed_mps`` over ``reference``'s half stride.

    ``start="fit"``: from the tracking fit of ``reference`` (:func:`gaitladder.fitting.stride.fit_stride`);
    ``"winter"``: from the reference's own kinematics (the stride NLP's guess). ``welded``: an ablation's
    welded segments, for the joint ranges (:func:`gaitladder.fitting.predict.joint_ranges`).
    """
    if not (math.isfinite(speed_mps) and speed_mps > 0):
        raise ValueError(f"speed_mps must be a positive speed, got {speed_mps!r}")
    opts = options or StrideOptions()
    t0 = time.perf_counter()
    tracked = fit_stride(model, reference, options=opts) if start == "fit" else None
    nlp = _PredictStride(model, reference, opts, speed_mps=speed_mps, smoothness_weight=smoothness_weight,
                         welded=welded)
    sol = solve_stride(nlp, opts, x0=None if tracked is None else tracked.x)
    terms = ca.Function("terms", [nlp.nlp["x"]], [nlp.terms["effort"], nlp.terms["smoothness"], nlp.nlp["f"]])
    effort, smooth, total = (float(v) for v in terms(sol.x))
    last = nlp.blocks[-1]
    step_fn = ca.Function("step", [nlp.nlp["x"]], [swap_function_p(nlp.eqs[-1], nlp.eqs[0])(
        last[1][:, -1], last[2][:, -1], ca.DM(nlp.eqs[-1].params))[0][0]])
    return StridePrediction(fit=sol, start=tracked, speed_mps=float(speed_mps), step_m=float(step_fn(sol.x)),
                            half_stride_s=float(reference.duration_s), effort=effort, smoothness=smooth,
                            objective=total, wall_time_s=time.perf_counter() - t0)


__all__ = ["StridePrediction", "predict_stride"]
