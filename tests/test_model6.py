"""Model 6, the half stride with double support: its description, the swap map, and the closed-chain physics of its simulation."""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from gaitladder.dynamics.actuation import MomentSchedule
from gaitladder.dynamics.inverse import inverse_dynamics
from gaitladder.dynamics.lagrange import derive
from gaitladder.dynamics.swap import moment_swap, swap_angles, swap_moments, swap_state
from gaitladder.model import Contact, ModelDescription, Phase, build_model
from gaitladder.model.ladder import STRIDE_PHASES
from gaitladder.products.describe import description_dict
from gaitladder.reference.gait_table import model_reference
from gaitladder.simulation import InitialState, simulate

DURATION_S = 0.08


@pytest.fixture(scope="module")
def model6():
    return build_model(6, mass_kg=80.0, height_m=1.8)


@pytest.fixture(scope="module")
def reference6(model6):
    return model_reference(model6, timing="natural")


def _winter_moments(model, reference, duration):
    t = np.linspace(0.0, duration, 9)
    return MomentSchedule(joints=model.moment_joints, times_s=t, nodes_nm=reference.at(t)[2])


def _state_rows(res):
    """q (N, n) and qd (N, n) of a result of Model 6 (root_x, root_y, then every segment: no segment is locked)."""
    return np.column_stack([res.root_m, res.angles_rad]), np.column_stack([res.root_velocity_mps, res.velocities_rps])


# --------------------------------------------------------------------------- description

def test_model6_description_round_trips_and_describes_root_phases_and_contacts(model6):
    assert model6.root == "free" and tuple(p.name for p in model6.phases) == STRIDE_PHASES
    assert ModelDescription.from_dict(json.loads(json.dumps(model6.to_dict()))) == model6
    d = description_dict(model6, title="t", subject_said="s")
    assert d["root_segment"] == "stance_foot" and d["root_position_free"] is True
    assert d["root_joint_landmark"] == "mtp"
    assert [s["name"] for s in d["segments"]] == list(model6.segment_names)
    assert d["phase_contacts"]["loading"] == [{"segment": "stance_foot", "landmark": "heel"},
                                              {"segment": "swing_foot", "landmark": "mtp"}]
    assert d["phase_contacts"]["heel_rise"] == [{"segment": "stance_foot", "landmark": "mtp"}]
    assert "swap" in d["stride"]
    (closing,) = [t for t in model6.transitions if t.swap]
    assert (closing.from_phase, closing.to_phase, closing.event, closing.reset) == \
        ("heel_rise", "loading", "heel_strike", "impact")
    # Models 1-5 keep their description keys.
    assert "root_segment" not in description_dict(build_model(5, mass_kg=80.0, height_m=1.8), title="t",
                                                  subject_said="s")


def test_a_swap_transition_without_a_free_root_is_refused(model6):
    with pytest.raises(ValueError, match="free root"):
        dataclasses.replace(model6, root="pinned")
    with pytest.raises(ValueError, match="swap_pairs"):
        dataclasses.replace(model6, swap_pairs=())


def test_moment_swap_exchanges_the_legs_with_the_child_parent_sign(model6):
    index, sign = moment_swap(model6)
    joints = model6.moment_joints
    assert [joints[i] for i in index] == ["swing_ankle", "swing_knee", "swing_hip", "stance_hip", "stance_knee",
                                          "stance_ankle"]
    assert np.all(sign == -1.0)  # every leg joint's child and parent exchange
    tau = np.arange(6.0)
    np.testing.assert_array_equal(swap_moments(model6, swap_moments(model6, tau)), tau)


def test_swap_state_is_an_involution_and_moves_the_root_to_the_other_mtp(model6, reference6):
    eq = derive(model6, "loading")
    ini = reference6.initial_state("loading")
    q = np.array([ini.angles_rad[c] for c in eq.coordinates])
    qd = np.array([ini.velocities_rps[c] for c in eq.coordinates])
    qs, qds = swap_state(eq, eq, q, qd)
    mtp = np.asarray(eq.points_fn(q))[:, eq.point_names.index("swing_foot.mtp")]
    np.testing.assert_allclose(qs[:2], mtp, atol=1e-12)
    np.testing.assert_allclose(qds[:2], 0.0, atol=1e-12)  # the trailing MTP is a contact: at rest
    np.testing.assert_allclose(swap_angles(model6, q[2:]), qs[2:], atol=0)
    back = swap_state(eq, eq, qs, qds)
    np.testing.assert_allclose(back[0], q, atol=1e-12)
    np.testing.assert_allclose(back[1], qd, atol=1e-12)


# --------------------------------------------------------------------------- closed-chain physics

@pytest.fixture(scope="module")
def double_support(model6, reference6):
    """Winter's moments from Winter's heel-strike pose, loading double support held (both feet pinned)."""
    ini = reference6.initial_state("loading")
    return simulate(model6, moments=_winter_moments(model6, reference6, DURATION_S), initial=ini,
                    duration_s=DURATION_S, phase="loading")


def test_double_support_pins_stay_on_the_ground(model6, double_support):
    """Index reduction (the rows hold at acceleration level), no stabilisation: drift is integration error only."""
    res = double_support
    assert res.success
    eq = derive(model6, "loading")
    q, qd = _state_rows(res)
    anchors = np.asarray(eq.constraint_residuals_fn(q[0], qd[0], np.zeros(4))[0]).ravel()
    assert abs(anchors[1]) < 1e-12 and abs(anchors[3]) < 1e-12  # both pins start on the ground
    pos = np.array([np.asarray(eq.constraint_residuals_fn(a, b, anchors)[0]).ravel() for a, b in zip(q, qd)])
    vel = np.array([np.asarray(eq.constraint_residuals_fn(a, b, anchors)[1]).ravel() for a, b in zip(q, qd)])
    assert np.max(np.abs(pos)) <= 1e-6
    assert np.max(np.abs(vel)) <= 1e-6
    assert np.ptp(res.root_m[:, 0]) > 1e-3  # ... while the root (stance MTP) moves: the foot rolls on its heel


def test_zero_moments_conserve_energy_in_double_support(model6, reference6):
    ini = reference6.initial_state("loading")
    zero = MomentSchedule.zeros(model6.moment_joints, duration_s=DURATION_S, n_nodes=5)
    res = simulate(model6, moments=zero, initial=ini, duration_s=DURATION_S, phase="loading")
    energy = res.kinetic_energy_j + res.potential_energy_j
    assert np.ptp(res.kinetic_energy_j) > 1.0  # something happens
    assert np.max(np.abs(energy - energy[0])) <= 1e-8 * abs(energy[0])


def test_feet_grf_sum_to_mass_times_com_acceleration_plus_gravity(model6, double_support):
    """Two formulations: the multipliers (KKT) against Newton's law for the whole body (segment accelerations)."""
    res = double_support
    feet = res.foot_grf_n
    assert set(feet) == {"stance_foot", "swing_foot"}
    total = feet["stance_foot"] + feet["swing_foot"]
    np.testing.assert_allclose(total, res.grf_n, atol=1e-6 * res.body_weight_n)
    assert np.max(np.abs(feet["stance_foot"][:, 1])) > 0.05 * res.body_weight_n  # both feet carry load
    assert np.max(np.abs(feet["swing_foot"][:, 1])) > 0.05 * res.body_weight_n
    heel_x = np.asarray(derive(model6, "loading").points_fn(np.r_[res.root_m[0], res.angles_rad[0]]))[
        0, derive(model6, "loading").point_names.index("stance_foot.heel")]
    np.testing.assert_allclose(res.foot_cop_x_m["stance_foot"], heel_x, atol=1e-9)  # a pin: the COP is the heel


def test_newton_euler_with_the_contact_forces_returns_the_moments(model6, double_support):
    res = double_support
    k = slice(5, None, 7)
    ext = {"stance_foot.heel": res.foot_grf_n["stance_foot"][k], "swing_foot.mtp": res.foot_grf_n["swing_foot"][k]}
    eq = derive(model6, "loading")
    q, qd = _state_rows(res)
    root_acc = np.array([np.asarray(eq.kkt_fn(a, b, t)[0]).ravel()[:2]
                         for a, b, t in zip(q[k], qd[k], res.moments_nm[k])])
    ids = inverse_dynamics(model6, res.angles_rad[k], res.velocities_rps[k], res.accelerations_rps2[k],
                           phase="loading", root_m=res.root_m[k], root_acceleration_mps2=root_acc,
                           external_forces_n=ext)
    np.testing.assert_allclose(ids.moments_nm, res.moments_nm[k], atol=1e-6 * np.max(np.abs(res.moments_nm)))
    # The free root joint supplies nothing beyond the contacts.
    assert np.max(np.abs(ids.grf_n)) < 1e-6 * res.body_weight_n
    assert np.max(np.abs(ids.ground_moment_nm)) < 1e-6 * res.body_weight_n


def test_mirroring_through_the_swap_map_gives_the_other_half(model6, reference6, double_support):
    """Loading double support, mirrored, is pre-swing double support (stance MTP + swing heel) under swapped moments.

    A second simulation from the swapped start, with the swapped moments and the
    mirrored contacts, must be the swapped trajectory of the first.
    """
    mirror = dataclasses.replace(model6, name="model6_mirror", transitions=(), phases=(
        Phase("pre_swing", contacts=(Contact("stance_foot", "mtp"), Contact("swing_foot", "heel"))),))
    eq, eq_m = derive(model6, "loading"), derive(mirror, "pre_swing")
    res = double_support
    q, qd = _state_rows(res)
    qs, qds = swap_state(eq, eq_m, q[0], qd[0])
    start = InitialState(angles_rad=dict(zip(eq_m.coordinates, qs)), velocities_rps=dict(zip(eq_m.coordinates, qds)))
    moments = _winter_moments(model6, reference6, DURATION_S)
    swapped = MomentSchedule(joints=model6.moment_joints, times_s=moments.times_s,
                             nodes_nm=swap_moments(model6, moments.nodes_nm))
    other = simulate(mirror, moments=swapped, initial=start, duration_s=DURATION_S)
    expected = np.array([swap_state(eq, eq_m, a, b)[0] for a, b in zip(q, qd)])
    np.testing.assert_allclose(np.column_stack([other.root_m, other.angles_rad]), expected, atol=1e-7)
    np.testing.assert_allclose(other.foot_grf_n["swing_foot"], res.foot_grf_n["stance_foot"],
                               atol=1e-5 * res.body_weight_n)


def test_the_swap_transition_lands_the_swing_heel_and_restarts_loading(model6):
    """From single support on the MTP, the swing heel comes down: heel strike, impact, legs swapped, loading again."""
    eq = derive(model6, "heel_rise")
    # Legs apart, swing heel 1 cm above the ground and falling; the body pitches forward over the stance MTP.
    ang = {"stance_foot": -0.35, "stance_shank": -0.3, "stance_thigh": -0.25, "hat": 0.0, "swing_thigh": 0.35,
           "swing_shank": 0.3, "swing_foot": 0.25}
    q = np.array([0.0, 0.0] + [ang[k] for k in eq.coordinates[2:]])
    heel = np.asarray(eq.points_fn(q))[1, eq.point_names.index("swing_foot.heel")]
    assert 0.0 < heel < 0.3
    omega = -1.2
    qd = np.array([0.0, 0.0] + [omega] * 7)  # the whole body rotating forward about the MTP
    start = InitialState(angles_rad=dict(zip(eq.coordinates, q)), velocities_rps=dict(zip(eq.coordinates, qd)))
    zero = MomentSchedule.zeros(model6.moment_joints, duration_s=0.1, n_nodes=5)
    order = ("heel_rise", "loading", "flat_double", "foot_flat")  # start in heel rise
    starting = dataclasses.replace(model6, phases=tuple(model6.phase(p) for p in order))
    res = simulate(starting, moments=zero, initial=start, duration_s=0.1)
    assert res.success
    strikes = [e for e in res.events if e.from_phase == "heel_rise"]
    assert strikes and strikes[0].to_phase == "loading"
    after = np.flatnonzero(res.t_s > strikes[0].time_s)[0]
    eq_l = derive(model6, "loading")
    qa = np.r_[res.root_m[after], res.angles_rad[after]]
    pts = np.asarray(eq_l.points_fn(qa))
    assert abs(pts[1, eq_l.point_names.index("stance_foot.heel")]) < 1e-6  # the new stance heel: the old swing heel
    assert abs(pts[1, eq_l.point_names.index("swing_foot.mtp")]) < 1e-6
    # The legs exchanged roles: the new stance foot is the old swing foot (samples 1 ms apart).
    before = after - 1
    names = model6.segment_names
    for a, b in model6.swap_pairs:
        assert abs(res.angles_rad[after, names.index(a)] - res.angles_rad[before, names.index(b)]) < 0.02


def test_trajectory_csv_has_the_root_and_each_foot(model6, double_support):
    from gaitladder.storage.formats import trajectory_columns, trajectory_table
    cols = trajectory_table(double_support)
    assert tuple(cols) == trajectory_columns(model6)
    for foot in ("stance_foot", "swing_foot"):
        assert {f"grf_{foot}_x_bw_pct", f"grf_{foot}_y_bw_pct", f"cop_{foot}_x_m"} <= set(cols)
    for axis in ("x", "y"):
        np.testing.assert_allclose(cols[f"grf_stance_foot_{axis}_bw_pct"] + cols[f"grf_swing_foot_{axis}_bw_pct"],
                                   cols[f"grf_{axis}_bw_pct"], atol=1e-6)
    np.testing.assert_allclose(cols["root_x_m"], double_support.root_m[:, 0])
    np.testing.assert_allclose(cols["cop_stance_foot_x_m"], double_support.foot_cop_x_m["stance_foot"])
    five = trajectory_table(simulate(build_model(2, mass_kg=80.0, height_m=1.8),
                                     moments=MomentSchedule.zeros(("stance_knee", "stance_hip"), duration_s=0.01,
                                                                  n_nodes=4),
                                     initial=InitialState(angles_rad={"stance_shank": 0.1, "stance_thigh": 0.0,
                                                                      "hat": 0.0},
                                                          velocities_rps={"stance_shank": 0.0, "stance_thigh": 0.0,
                                                                          "hat": 0.0}),
                                     duration_s=0.01))
    assert not any(c.startswith("grf_stance") for c in five)  # Models 1-5: no per-foot columns ...
    np.testing.assert_array_equal(five["root_x_m"], 0.0)  # ... and the pinned root's constant position


def test_transitions_that_all_fire_at_one_instant_stop_the_run(model6):
    from gaitladder.simulation.integrators import chatter_message
    from gaitladder.simulation.result import Event
    same = [Event("heel_strike", 0.25, "a", "b")] * (2 * len(model6.phases) + 1)
    assert "chatter" in chatter_message(model6, same)
    spread = [Event("heel_strike", 0.25 + 1e-3 * k, "a", "b") for k in range(len(same))]
    assert chatter_message(model6, spread) is None
    assert chatter_message(model6, same[:-1]) is None


def _trial_table(tmp_path, *, other_lands_on_plate_until_pct):
    """A trial-like table (Winter's curves, the trial header's own events) whose other foot's plate columns are
    empty from ``other_lands_on_plate_until_pct`` on (the foot landing beyond the plates)."""
    from gaitladder.reference.gait_table import load_gait_table, load_winter1991
    w = load_winter1991()
    pct = w.columns["percent_stride"]
    cols = {"percent_stride": pct}
    for c in ("hip_flexion_deg", "knee_flexion_deg", "ankle_dorsiflexion_deg", "grf_anterior_N_per_kg",
              "grf_vertical_N_per_kg"):
        cols[c] = w.columns[c]
    for c in ("grf_anterior_N_per_kg", "grf_vertical_N_per_kg"):  # the other foot: the curve half a stride on
        other = np.interp(np.mod(pct + 50.0, 100.0), pct, w.columns[c])
        cols[f"contralateral_{c}"] = np.where(pct < other_lands_on_plate_until_pct, other, np.nan)
    header = {"stride_time_s": 1.1, "toe_off_pct": 62, "contralateral_toe_off_pct": 12.0,
              "contralateral_heel_strike_pct": 49.0, "mass_kg": 70, "height_m": 1.7, "side": "right",
              "source": "lab.c3d"}
    lines = [f"# {k} = {v}" for k, v in header.items()] + [",".join(cols)]
    lines += [",".join("nan" if not np.isfinite(cols[c][i]) else f"{cols[c][i]:.10g}" for c in cols)
              for i in range(pct.size)]
    path = tmp_path / "trial.csv"
    path.write_text("\n".join(lines) + "\n")
    return load_gait_table(str(path))


def test_a_trials_half_stride_ends_at_its_own_other_heel_strike_with_each_plate_per_foot(tmp_path):
    """A trial's Model 6 reference: the window is 0 % to the trial's own contralateral heel strike (49 %), the other
    foot's GRF its own plate's (empty after it lands, outside the window), each foot's curve its own."""
    from gaitladder.reference.gait_table import model_reference
    m6 = build_model(6, mass_kg=70.0, height_m=1.7)
    table = _trial_table(tmp_path, other_lands_on_plate_until_pct=51.0)
    ref = model_reference(m6, table=table)
    assert (ref.percent_start, ref.percent_end) == (0.0, 49.0)
    assert ref.duration_s == pytest.approx(1.1 * 0.49)
    assert "own events" in ref.window_source and "other foot's own plate" in ref.grf_source
    pct = ref.t_s / ref.duration_s * 49.0
    expected = np.interp(pct, table.columns["percent_stride"], table.columns["contralateral_grf_vertical_N_per_kg"])
    np.testing.assert_allclose(ref.foot_grf_bw_pct["swing_foot"][:, 1], expected / 9.81 * 100.0, atol=2.0)
    assert np.all(np.isfinite(ref.foot_grf_bw_pct["swing_foot"]))


def test_a_trial_whose_other_foot_leaves_the_plates_inside_the_half_stride_is_one_clear_error(tmp_path):
    from gaitladder.errors import GaitTableError
    from gaitladder.reference.gait_table import model_reference
    table = _trial_table(tmp_path, other_lands_on_plate_until_pct=30.0)
    with pytest.raises(GaitTableError, match=r"contralateral_grf_\w+ is empty at 30-4\d % .*--stride N"):
        model_reference(build_model(6, mass_kg=70.0, height_m=1.7), table=table)
