"""The prediction's objective: effort (time mean of squared joint moments over body mass) and moment-node smoothness.

Nothing is tracked. With ``M`` the body mass (kg), ``m`` the number of
actuated joints, ``T`` the window (s) and ``n_kj`` the moment nodes (N*m):

* effort ``E = (1/T) int_0^T (1/m) sum_j (tau_j(t) / (M * 1 N*m/kg))^2 dt``
  (dimensionless; squared joint moments, the usual effort of torque-driven
  predictive walking), by the transcription's quadrature (Simpson on the
  collocation mesh, as the tracking cost). Winter's moments score 0.20 on
  Model 5's single support and 0.21 on Model 6's half stride;
* smoothness ``S = w_s / (m (K - 1)) sum_j sum_k ((n_{k+1,j} - n_{k,j}) / (M * 1 N*m/kg))^2``,
  a small penalty on node-to-node jumps of the moment splines, which keeps the
  cheapest solution from buying effort with oscillating nodes between mesh
  points (``SMOOTHNESS_WEIGHT``).

The effort integrand has the signature of the tracking cost's point integrand
(:func:`gaitladder.fitting.cost.point_cost_function`), so the collocation
evaluates it in the same place; :func:`effort_of` and :func:`smoothness_of`
are the same numbers for sampled moments and nodes (tests, reports).
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from gaitladder.fitting.cost import simpson_points, weight_count

SMOOTHNESS_WEIGHT = 0.1
"""``w_s``: a node jump of 0.1 N*m/kg between every pair of nodes of every joint costs 1e-3, half a percent of the
effort of Winter's moments on Model 5 (0.20)."""


def effort_point_function(model, opts=None) -> ca.Function:
    """SX effort integrand with the tracking integrand's inputs: ``(qf, qdf, tau, ref, t, w) -> (1,)``.

    Only ``tau`` (m,) N*m and ``w[2S]`` (the moment scale, body mass * 1 N*m/kg, of
    :func:`gaitladder.fitting.cost.cost_weights`) are used; ``(1/m) sum (tau / scale)^2``.
    """
    S, m = len(model.segment_names), len(model.moment_joints)
    qf, qdf = ca.SX.sym("qf", S), ca.SX.sym("qdf", S)
    tau, ref, t, w = ca.SX.sym("tau", m), ca.SX.sym("ref", 2 * S + m), ca.SX.sym("t"), ca.SX.sym("w", weight_count(S))
    value = ca.sumsqr(tau / w[2 * S]) / max(m, 1) if m else ca.SX(0)
    return ca.Function("effort_point", [qf, qdf, tau, ref, t, w], [value], {"is_diff_in": [True] * 5 + [False]})


def node_difference_matrix(n_nodes: int) -> np.ndarray:
    """(K-1, K) first differences of consecutive nodes."""
    return np.diff(np.eye(n_nodes), axis=0)


def smoothness_expression(nodes, scale, weight: float):
    """``S`` (module docstring) of nodes (K, m) (numpy or CasADi) with moment scale ``scale`` N*m."""
    K, m = nodes.shape
    if m == 0 or weight == 0.0:
        return 0.0
    D = node_difference_matrix(K)
    if isinstance(nodes, np.ndarray):
        return weight * float(np.sum((D @ nodes / scale) ** 2)) / (m * (K - 1))
    return weight * ca.sumsqr(ca.mtimes(ca.DM(D), nodes) / scale) / (m * (K - 1))


def effort_of(t_s, moments_nm, *, mass_kg: float, n_intervals: int = 200) -> float:
    """``E`` of sampled moments: ``t_s`` (N,) s from 0 to T, ``moments_nm`` (N, m) N*m, body ``mass_kg``.

    Cubic interpolation onto Simpson's points of ``n_intervals`` uniform intervals.
    """
    from scipy.interpolate import CubicSpline
    t = np.asarray(t_s, dtype=float)
    tau = np.asarray(moments_nm, dtype=float)
    if tau.shape[1] == 0:
        return 0.0
    tq, wq = simpson_points(float(t[-1] - t[0]), n_intervals)
    vals = CubicSpline(t, tau, axis=0)(t[0] + tq) / float(mass_kg)
    return float(wq @ (np.sum(vals ** 2, axis=1) / tau.shape[1]))


def smoothness_of(nodes_nm, *, mass_kg: float, weight: float = SMOOTHNESS_WEIGHT) -> float:
    """``S`` of moment nodes (K, m) N*m for body ``mass_kg``."""
    return float(smoothness_expression(np.asarray(nodes_nm, dtype=float), float(mass_kg), weight))


__all__ = ["SMOOTHNESS_WEIGHT", "effort_of", "effort_point_function", "node_difference_matrix", "smoothness_of",
           "smoothness_expression"]
