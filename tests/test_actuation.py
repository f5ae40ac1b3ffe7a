"""Moment schedules: the spline through the nodes and its CasADi-evaluable basis agree and interpolate."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from gaitladder.dynamics.actuation import MomentSchedule, node_times, spline_basis

DURATION_S = 0.36
JOINTS = ("stance_ankle", "stance_knee", "stance_hip")


def _schedule(n_nodes, seed=0):
    rng = np.random.default_rng(seed)
    nodes = rng.normal(0.0, 50.0, (n_nodes, len(JOINTS)))
    return MomentSchedule(joints=JOINTS, times_s=node_times(DURATION_S, n_nodes), nodes_nm=nodes)


def _casadi_rows(sym, t, n_nodes):
    """spline_basis built on a CasADi symbol, then evaluated numerically at each t."""
    tt = sym.sym("t")
    fn = ca.Function("basis", [tt], [spline_basis(tt, duration_s=DURATION_S, n_nodes=n_nodes)])
    return np.vstack([np.asarray(fn(ti)).ravel() for ti in t])


@pytest.mark.parametrize("n_nodes", [4, 5, 11, 21, 41])
def test_spline_basis_equals_the_schedule(n_nodes):
    sched = _schedule(n_nodes, seed=n_nodes)
    t = np.linspace(0.0, DURATION_S, 257)
    scale = np.abs(sched.nodes_nm).max()
    expected = sched(t)
    rows = spline_basis(t, duration_s=DURATION_S, n_nodes=n_nodes)
    assert rows.shape == (t.size, n_nodes)
    np.testing.assert_allclose(rows @ sched.nodes_nm, expected, rtol=0, atol=1e-10 * scale)
    for sym in (ca.SX, ca.MX):
        np.testing.assert_allclose(_casadi_rows(sym, t, n_nodes) @ sched.nodes_nm, expected, rtol=0,
                                   atol=1e-10 * scale)
    # A scalar time gives one row.
    np.testing.assert_allclose(spline_basis(0.1234, duration_s=DURATION_S, n_nodes=n_nodes) @ sched.nodes_nm,
                               sched(0.1234), rtol=0, atol=1e-10 * scale)


@pytest.mark.parametrize("n_nodes", [4, 21])
def test_spline_passes_through_the_nodes(n_nodes):
    sched = _schedule(n_nodes, seed=1)
    np.testing.assert_allclose(sched(sched.times_s), sched.nodes_nm, rtol=0, atol=1e-12 * np.abs(sched.nodes_nm).max())
    np.testing.assert_allclose(spline_basis(sched.times_s, duration_s=DURATION_S, n_nodes=n_nodes), np.eye(n_nodes),
                               rtol=0, atol=1e-12)


def test_not_a_knot_spline_reproduces_a_cubic():
    # A not-a-knot cubic spline is exact for cubic polynomials; a natural or clamped spline would not be.
    t_nodes = node_times(DURATION_S, 21)

    def cubic(t):
        return np.column_stack([3.0 - 40.0 * t + 500.0 * t ** 2 - 900.0 * t ** 3, 7.0 * t ** 3, 1.0 + 0.0 * t])

    sched = MomentSchedule(joints=JOINTS, times_s=t_nodes, nodes_nm=cubic(t_nodes))
    t = np.linspace(0.0, DURATION_S, 101)
    np.testing.assert_allclose(sched(t), cubic(t), rtol=0, atol=1e-11)
    np.testing.assert_allclose(spline_basis(t, duration_s=DURATION_S, n_nodes=21) @ cubic(t_nodes), cubic(t),
                               rtol=0, atol=1e-10)


def test_zeros_and_shapes():
    sched = MomentSchedule.zeros(JOINTS, duration_s=DURATION_S, n_nodes=21)
    assert sched.duration_s == pytest.approx(DURATION_S, abs=1e-15)
    assert sched(0.2).shape == (3,) and sched(np.array([0.0, 0.1])).shape == (2, 3)
    assert not np.any(sched(np.linspace(0, DURATION_S, 11)))


@pytest.mark.parametrize("times, nodes, word", [
    (node_times(DURATION_S, 21), np.zeros((20, 3)), "shape"),
    (node_times(DURATION_S, 3), np.zeros((3, 3)), "at least"),
    (node_times(DURATION_S, 21), np.full((21, 3), np.nan), "NaN"),
    (np.r_[0.0, np.sort(np.random.default_rng(0).uniform(0, DURATION_S, 19)), DURATION_S], np.zeros((21, 3)),
     "equally spaced"),
    (node_times(DURATION_S, 21) + 0.1, np.zeros((21, 3)), "equally spaced"),
])
def test_bad_nodes_raise(times, nodes, word):
    with pytest.raises(ValueError, match=word):
        MomentSchedule(joints=JOINTS, times_s=times, nodes_nm=nodes)
