"""The compiled simulation path: LDL^T accelerations, the in-equation moment spline, CVODES against solve_ivp."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from gaitladder.simulation import codegen
from gaitladder.simulation.integrators import cvodes, scipy_ivp
from gaitladder.dynamics.actuation import MomentSchedule, node_times
from gaitladder.dynamics.lagrange import derive, ldl_solve
from gaitladder.reference.gait_table import PAPER_DURATION_S, model_reference
from gaitladder.simulation.result import sample_times
from gaitladder.simulation.simulator import simulate


def test_ldl_solve_matches_a_dense_solve():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(7, 7))
    spd = a @ a.T + 7 * np.eye(7)
    b = rng.normal(size=7)
    sym_a, sym_b = ca.SX.sym("a", 7, 7), ca.SX.sym("b", 7)
    fn = ca.Function("solve", [sym_a, sym_b], [ldl_solve(sym_a, sym_b)])
    np.testing.assert_allclose(np.asarray(fn(spd, b)).ravel(), np.linalg.solve(spd, b), rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("number", [1, 2, 3, 4, 5])
def test_compiled_accelerations_agree_with_accel_fn(number, model_of):
    model = model_of(number)
    rng = np.random.default_rng(number)
    for ph in model.phases:
        eq = derive(model, ph.name)
        for _ in range(20):
            q = rng.uniform(-1.2, 1.2, eq.n)
            qd = rng.uniform(-6.0, 6.0, eq.n)
            tau = rng.uniform(-150.0, 150.0, len(eq.moment_joints))
            ref = np.asarray(eq.accel_fn(q, qd, tau)).ravel()
            got = np.asarray(eq.accel_sx_fn(q, qd, tau)).ravel()
            assert np.max(np.abs(got - ref)) <= 1e-12 * max(1.0, np.max(np.abs(ref))), (number, ph.name)


def test_reported_moments_are_the_schedule(model_of, initial_of, winter_schedule):
    """The spline evaluated inside the compiled equations is MomentSchedule's interpolant."""
    model = model_of(5)
    moments = winter_schedule(model)
    res = simulate(model, moments=moments, initial=initial_of(model, "foot_flat"), duration_s=PAPER_DURATION_S)
    scale = np.max(np.abs(moments.nodes_nm))
    assert np.max(np.abs(res.moments_nm - moments(res.t_s))) < 1e-10 * scale


def test_cvodes_and_dop853_agree_through_the_heel_rise(model_of, initial_of, winter_schedule):
    model = model_of(5)
    moments = winter_schedule(model)
    initial = initial_of(model, "foot_flat")
    fast = simulate(model, moments=moments, initial=initial, duration_s=PAPER_DURATION_S)
    slow = simulate(model, moments=moments, initial=initial, duration_s=PAPER_DURATION_S, method="DOP853")
    assert fast.method == "cvodes" and slow.method == "DOP853"
    assert len(fast.events) == len(slow.events) == 1
    assert abs(fast.events[0].time_s - slow.events[0].time_s) < 1e-8
    assert isinstance(fast.events[0].time_s, float)
    assert fast.phase == slow.phase
    np.testing.assert_array_equal(fast.t_s, slow.t_s)
    np.testing.assert_allclose(fast.angles_rad, slow.angles_rad, rtol=0, atol=1e-7)
    np.testing.assert_allclose(fast.grf_n, slow.grf_n, rtol=0, atol=1e-4 * fast.body_weight_n)


def test_zero_moment_energy_is_conserved_across_the_switch(model_of, initial_of):
    model = model_of(5)
    zero = MomentSchedule.zeros(model.moment_joints, duration_s=PAPER_DURATION_S, n_nodes=21)
    res = simulate(model, moments=zero, initial=initial_of(model, "foot_flat"), duration_s=PAPER_DURATION_S)
    assert len(res.events) == 1 and res.events[0].to_phase == "heel_rise"  # the switch really happens
    e = res.kinetic_energy_j + res.potential_energy_j
    assert np.max(np.abs(e - e[0])) / abs(e[0]) < 1e-8


@pytest.mark.skipif(not codegen.compiler_available(), reason="no C compiler on PATH ($CC, default cc)")
def test_compiled_and_virtual_machine_equations_agree(model_of, winter_schedule, monkeypatch):
    """The C library and CasADi's VM evaluate the same rows (the compiled path is really taken)."""
    model = model_of(4)
    eq = derive(model, "heel_rise")
    native = cvodes._Runner(eq, 21, 1e-10, 1e-12)
    spline_p = native.parameters(cvodes._spline_parameters(winter_schedule(model)), eq)
    assert native.sample_fn.class_name() == "External" and native.dae.class_name() == "External"
    monkeypatch.setenv(codegen.NATIVE_ENV, "0")
    vm = cvodes._Runner(eq, 21, 1e-10, 1e-12)
    assert vm.sample_fn.class_name() != "External"
    rng = np.random.default_rng(0)
    for t in (0.0, 0.05, 0.2, 0.36):
        y = rng.uniform(-1.0, 1.0, 2 * eq.n)
        a, b = native.sample(t, y, spline_p), vm.sample(t, y, spline_p)
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-9)
    ys_native = native.integrate(0.0, y, spline_p, (0.5, 1.0), 0.1, "heel_rise")
    ys_vm = vm.integrate(0.0, y, spline_p, (0.5, 1.0), 0.1, "heel_rise")
    np.testing.assert_allclose(ys_native, ys_vm, rtol=0, atol=1e-9)


def test_bad_tolerance_is_refused(model_of, initial_of):
    model = model_of(3)
    zero = MomentSchedule.zeros(model.moment_joints, duration_s=0.1, n_nodes=5)
    with pytest.raises(ValueError, match="tolerances"):
        simulate(model, moments=zero, initial=initial_of(model, "foot_flat"), duration_s=0.1, rtol=0.0)


def _winter_schedule_over(model, duration_s):
    t = node_times(duration_s, 21)
    return MomentSchedule(joints=model.moment_joints, times_s=t, nodes_nm=model_reference(model).at(t)[2])


@pytest.mark.parametrize("number", [3, 5])
@pytest.mark.parametrize("duration_s", [PAPER_DURATION_S, 0.1875])  # 0.1875 s: Model 5's heel rises ~0.5 ms before
def test_both_integrators_end_on_the_same_sample(number, duration_s, model_of, initial_of):
    model = model_of(number)
    moments = _winter_schedule_over(model, duration_s)
    initial = initial_of(model, "foot_flat")
    fast = simulate(model, moments=moments, initial=initial, duration_s=duration_s)
    slow = simulate(model, moments=moments, initial=initial, duration_s=duration_s, method="DOP853")
    assert len(fast.events) == len(slow.events) == (number == 5)
    assert fast.t_s.size == slow.t_s.size == sample_times(duration_s).size
    assert fast.t_s[-1] == slow.t_s[-1] == duration_s
    assert fast.phase == slow.phase


def test_a_switch_on_the_last_sample_gives_that_sample_to_the_next_phase(model_of, initial_of, monkeypatch):
    """The sample at a switch's instant is the next phase's, at the end of the run too (run_ends_at's rule).

    The heel-rise event is replaced by one that fires exactly at the last sample (``t - duration``), so
    solve_ivp's root is that sample to the bit.
    """
    model = model_of(5)
    duration_s = 0.1
    moments = _winter_schedule_over(model, duration_s)

    def at_the_end(eq, transition, moments):
        def event(t, y):
            return t - duration_s
        event.terminal, event.direction = True, 1.0
        return event

    monkeypatch.setattr(scipy_ivp, "_event", at_the_end)
    res = simulate(model, moments=moments, initial=initial_of(model, "foot_flat"), duration_s=duration_s,
                   method="DOP853")
    assert [e.time_s for e in res.events] == [duration_s]
    assert res.t_s.size == sample_times(duration_s).size and res.t_s[-1] == duration_s
    assert res.phase[-1] == "heel_rise" and set(res.phase[:-1]) == {"foot_flat"}
    assert res.velocities_rps[-1, model.segment_names.index(model.foot_contact.segment)] == 0.0  # after the reset
