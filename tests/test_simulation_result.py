"""Simulation results: status on integration failure, structured warnings, the heel-below-ground tolerance, events and resets."""
from __future__ import annotations

import dataclasses
import json
import pathlib
import pickle

import numpy as np
import pytest

from gaitladder.dynamics.actuation import MomentSchedule
from gaitladder.dynamics.lagrange import derive
from gaitladder.frozen import FrozenMap
from gaitladder.model import build_model
from gaitladder.simulation import InitialState, SimWarning, simulate
from gaitladder.simulation.events import switching_function
from gaitladder.simulation.warnings import HEEL_DEPTH_TOLERANCE_M

DATA = pathlib.Path(__file__).parent / "data"


def _heel_depth_m(model, result):
    """Depth (m) of the heel below the ground, from the foot angle: the foot pivots about the MTP at the origin."""
    hx, hy = model.foot_contact.heel_m
    assert hy == 0.0 and model.foot_contact.mtp_m == (0.0, 0.0) and model.root_origin_m == (0.0, 0.0)
    foot = result.angles_rad[:, model.segment_names.index("stance_foot")]
    return -hx * np.sin(foot)


def _heel_rise_from_flat(model_of, initial_of, duration_s):
    """Model 4 held in heel_rise from the flat foot at rest under zero moments: the heel sinks as time goes on."""
    model = model_of(4)
    zero = MomentSchedule.zeros(model.moment_joints, duration_s=duration_s, n_nodes=5)
    return model, simulate(model, moments=zero, initial=initial_of(model, "heel_rise"), duration_s=duration_s,
                           phase="heel_rise")


def test_model5_fit_simulation_has_no_false_heel_alarm():
    """The paper's Model 5 fit: after heel rise the foot hovers at 0 deg (+3.6e-4 deg, a 1 um dip): no warning."""
    case = json.loads((DATA / "simulation_model5_fit.json").read_text())
    model = build_model(5, mass_kg=80.0, height_m=1.8)
    moments = MomentSchedule(joints=tuple(case["joints"]), times_s=np.array(case["times_s"]),
                             nodes_nm=np.array(case["nodes_nm"]))
    res = simulate(model, moments=moments, initial=InitialState.from_degrees(case["initial_state_deg"]),
                   duration_s=case["duration_s"])
    depth = _heel_depth_m(model, res)
    assert res.heel_rise_time_s() is not None
    assert depth.max() > 1e-9  # the foot angle does go above zero (the old check fired here) ...
    assert depth.max() < 1e-5  # ... by far less than the tolerance
    assert not [w for w in res.warnings if w.code == "heel_below_ground"]


def test_heel_driven_5_mm_into_the_ground_warns_with_its_depth(model_of, initial_of):
    model, res = _heel_rise_from_flat(model_of, initial_of, 0.04)
    depth = _heel_depth_m(model, res)
    assert depth.max() > 5e-3
    (w,) = [w for w in res.warnings if w.code == "heel_below_ground"]
    assert w.value == pytest.approx(depth.max() * 1e3, rel=1e-9)
    assert w.time_s == res.t_s[np.flatnonzero(depth > HEEL_DEPTH_TOLERANCE_M)[0]]
    assert f"up to {depth.max() * 1e3:.1f} mm" in str(w) and f"from t = {w.time_s:.3f} s" in str(w)


def test_heel_less_than_1_mm_down_does_not_warn(model_of, initial_of):
    model, res = _heel_rise_from_flat(model_of, initial_of, 0.012)
    depth = _heel_depth_m(model, res)
    assert 1e-6 < depth.max() < HEEL_DEPTH_TOLERANCE_M
    assert not [w for w in res.warnings if w.code == "heel_below_ground"]


def test_warnings_are_structured_and_print_their_text(model_of, initial_of):
    _, res = _heel_rise_from_flat(model_of, initial_of, 0.04)
    w = res.warnings[0]
    assert isinstance(w, SimWarning) and str(w) == w.text and f"{w}" == w.text
    assert pickle.loads(pickle.dumps(w)) == w
    with pytest.raises(dataclasses.FrozenInstanceError):
        w.value = 0.0


def test_cop_warning_value_is_the_distance_off_the_foot(paper_simulation, model_of):
    """Model 4 held flat under zero moments: the COP runs past the MTP; value = the furthest it goes (m)."""
    model = model_of(4)
    res = paper_simulation(4, "foot_flat", "zero")
    (w,) = [w for w in res.warnings if w.code == "cop_outside_foot"]
    past = np.fmax(model.foot_contact.heel_m[0] - res.cop_x_m, res.cop_x_m - model.foot_contact.mtp_m[0])
    assert w.value == pytest.approx(np.nanmax(past), rel=1e-12) and w.value > 1e-3


def test_a_finished_simulation_says_so(paper_simulation):
    res = paper_simulation(5, None, "winter")
    assert res.status == 0 and res.success and res.t_s[-1] == pytest.approx(0.36)


def test_integration_failure_is_a_status_not_an_exception(model_of, initial_of, winter_schedule):
    model = model_of(5)
    res = simulate(model, moments=winter_schedule(model), initial=initial_of(model, "foot_flat"),
                   duration_s=0.36, rtol=1e-20, atol=1e-30)
    assert res.status == -1 and not res.success
    assert "integration failed in phase foot_flat" in res.message and "CV_TOO_MUCH_ACC" in res.message
    assert res.t_s.size < 361 and res.angles_rad.shape == (res.t_s.size, len(model.segment_names))


def test_bad_input_still_raises(model_of, initial_of):
    model = model_of(3)
    zero = MomentSchedule.zeros(model.moment_joints, duration_s=0.1, n_nodes=5)
    with pytest.raises(ValueError, match="lacks the angle"):
        simulate(model, moments=zero, initial=InitialState(angles_rad={}, velocities_rps={}), duration_s=0.1)


def test_impact_reset_that_frees_a_segment_is_refused_with_a_clear_message(model_of, initial_of):
    model = model_of(4)
    impact = dataclasses.replace(model, transitions=(dataclasses.replace(model.transitions[0], reset="impact"),))
    zero = MomentSchedule.zeros(model.moment_joints, duration_s=0.1, n_nodes=5)
    with pytest.raises(ValueError, match="reset 'impact', which needs the same locked angles in both phases"):
        simulate(impact, moments=zero, initial=initial_of(model, "foot_flat"), duration_s=0.1)
    held = simulate(impact, moments=zero, initial=initial_of(model, "foot_flat"), duration_s=0.1, phase="foot_flat")
    assert held.success  # holding one phase crosses no transition


def test_cop_switching_function_is_cop_minus_mtp_times_vertical_grf(paper_simulation, model_of):
    model = model_of(5)
    res = paper_simulation(5, None, "winter")
    eq = derive(model, "foot_flat")
    g = switching_function(eq, model.transitions[0])
    flat = np.flatnonzero(np.array(res.phase) == "foot_flat")
    idx = [model.segment_names.index(s) for s in eq.coordinates]
    for k in flat[::25]:
        q, qd = res.angles_rad[k, idx], res.velocities_rps[k, idx]
        expected = (res.cop_x_m[k] - model.foot_contact.mtp_m[0]) * res.grf_n[k, 1]
        assert float(g(q, qd, res.moments_nm[k])) == pytest.approx(expected, rel=1e-9, abs=1e-9)
    assert float(g(res.angles_rad[flat[0], idx], res.velocities_rps[flat[0], idx], res.moments_nm[flat[0]])) < 0


def test_heel_strike_switching_function_is_minus_the_landmark_height():
    """A hand-made pendulum whose tip strikes the ground: g = -(tip height), m."""
    from gaitladder.model import Contact, ModelDescription, Phase, Segment, Transition
    rod = Segment(name="rod", parent=None, joint="ground", joint_position_in_parent_m=(0.0, 0.0),
                  com_m=(0.0, 0.5), mass_kg=1.0, inertia_kgm2=0.1, actuated=False,
                  points_m=FrozenMap({"tip": (0.0, 1.0)}))
    arm = Segment(name="arm", parent="rod", joint="elbow", joint_position_in_parent_m=(0.0, 1.0),
                  com_m=(0.0, 0.2), mass_kg=1.0, inertia_kgm2=0.01, actuated=True,
                  points_m=FrozenMap({"hand": (0.0, 0.4)}))
    model = ModelDescription(
        name="rod", segments=(rod, arm), phases=(Phase("free"), Phase("hand_down", contacts=(Contact("arm", "hand"),))),
        transitions=(Transition("free", "hand_down", "heel_strike"),), gravity_mps2=9.81,
        root_origin_m=(0.0, 0.0), foot_contact=None)
    eq = derive(model, "free")
    g = switching_function(eq, model.transitions[0])
    for a, b in ((0.0, 0.0), (0.3, -1.0), (2.0, 0.5)):
        height = np.cos(a) * 1.0 + np.cos(b) * 0.4  # absolute segment angles, anticlockwise from upright
        assert float(g([a, b], [0.0, 0.0], [0.0])) == pytest.approx(-height, abs=1e-12)


def test_heel_depth_is_the_same_on_both_integrators(model_of, initial_of):
    """The compiled runner computes the heel height in C, solve_ivp's path from the bound functions: same value."""
    model = model_of(4)
    zero = MomentSchedule.zeros(model.moment_joints, duration_s=0.04, n_nodes=5)
    runs = [simulate(model, moments=zero, initial=initial_of(model, "heel_rise"), duration_s=0.04, phase="heel_rise",
                     method=method) for method in ("cvodes", "DOP853")]
    (a,), (b,) = ([w for w in r.warnings if w.code == "heel_below_ground"] for r in runs)
    assert a.time_s == b.time_s and a.value == pytest.approx(b.value, rel=1e-6)
