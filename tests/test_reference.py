"""Winter's reference converted to each model: signs, units and timing, and sign agreement with Newton-Euler moments."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from gaitladder.conventions import DEG_PER_RAD
from gaitladder.dynamics.inverse import inverse_dynamics
from gaitladder.reference.gait_table import WINTER_STRIDE_TIME_S, load_winter1991, model_reference

#: Winter's moment is "large" where |moment| exceeds this fraction of its peak over the window.
LARGE_FRACTION = 0.25
#: Required share of large-moment samples where inverse dynamics and Winter agree in sign.
SIGN_AGREEMENT = 0.7


def _row(percent):
    cols = load_winter1991().columns
    i = int(np.nonzero(np.isclose(cols["percent_stride"], percent))[0][0])
    return {k: v[i] for k, v in cols.items()}


def _angle(ref, segment):
    return ref.angles_rad[:, ref.model.segment_names.index(segment)] * DEG_PER_RAD


def _moment(ref, joint):
    return ref.moments_nm[:, ref.model.moment_joints.index(joint)]


@pytest.mark.parametrize("number", [3, 5])
def test_segment_angles_at_the_window_start_follow_winter_joint_angles(number, model_of):
    ref = model_reference(model_of(number))
    st, sw = _row(10.0), _row(60.0)  # the stance leg at 10 % of its stride; the swing leg 50 % later
    assert _angle(ref, "hat")[0] == 0.0
    assert _angle(ref, "stance_thigh")[0] == pytest.approx(st["hip_flexion_deg"], abs=1e-9)
    assert _angle(ref, "stance_shank")[0] == pytest.approx(st["hip_flexion_deg"] - st["knee_flexion_deg"], abs=1e-9)
    assert _angle(ref, "stance_foot")[0] == pytest.approx(
        st["hip_flexion_deg"] - st["knee_flexion_deg"] + st["ankle_dorsiflexion_deg"], abs=1e-9)
    if number == 5:
        assert _angle(ref, "swing_thigh")[0] == pytest.approx(sw["hip_flexion_deg"], abs=1e-9)
        assert _angle(ref, "swing_shank")[0] == pytest.approx(sw["hip_flexion_deg"] - sw["knee_flexion_deg"], abs=1e-9)
    # The stance leg ends the window (50 % stride) behind the hip: the thigh extended, angle < 0.
    assert _angle(ref, "stance_thigh")[-1] == pytest.approx(_row(50.0)["hip_flexion_deg"], abs=1e-9) and \
        _angle(ref, "stance_thigh")[-1] < 0


def test_model1_leg_angle_is_the_ankle_to_hip_line(model_of):
    model = model_of(1)
    ref = model_reference(model)
    m3 = model_reference(model_of(3))
    leg = model.segment("stance_leg")
    l_s = leg.points_m["knee"][1] - leg.points_m["ankle"][1]
    l_t = leg.points_m["hip"][1] - leg.points_m["knee"][1]
    shank, thigh = m3.angles_rad[:, 1], m3.angles_rad[:, 2]
    hip = np.column_stack([-l_s * np.sin(shank) - l_t * np.sin(thigh), l_s * np.cos(shank) + l_t * np.cos(thigh)])
    # A segment of angle a points along (-sin a, cos a).
    np.testing.assert_allclose(ref.angles_rad[:, 0], np.arctan2(-hip[:, 0], hip[:, 1]), rtol=0, atol=1e-12)


def test_timings(model_of):
    model = model_of(3)
    paper, natural = model_reference(model, timing="paper"), model_reference(model, timing="natural")
    assert paper.duration_s == pytest.approx(0.36, abs=1e-12) and paper.t_s[-1] == pytest.approx(0.36, abs=1e-12)
    assert natural.duration_s == pytest.approx(0.4558, abs=1e-4)
    assert natural.duration_s == pytest.approx(0.4 * WINTER_STRIDE_TIME_S, rel=1e-12)
    # Same curves over the same stride percentages, so rates scale with the inverse of the duration.
    np.testing.assert_allclose(paper.angles_rad[0], natural.angles_rad[0], atol=1e-12)
    np.testing.assert_allclose(paper.velocities_rps[0] * 0.36, natural.velocities_rps[0] * natural.duration_s,
                               rtol=1e-9, atol=1e-12)


def test_velocities_are_the_time_derivative_of_the_angles_in_rad_per_s(model_of):
    ref = model_reference(model_of(5))
    rate = CubicSpline(ref.t_s, ref.angles_rad, axis=0)(ref.t_s, 1)  # O(h^4) on the 1 ms samples
    err = np.abs(rate - ref.velocities_rps)
    print(f"reference velocity vs d/dt angle: max error {err.max():.1e} rad/s")
    assert err.max() < 1e-5 * np.abs(ref.velocities_rps).max()


def test_converted_moments_signs_and_units(model_of):
    model = model_of(5)
    ref = model_reference(model)
    mass = model.mass_kg
    st, sw = _row(10.0), _row(60.0)
    # Project convention (conventions.py): ankle plantarflexor +, knee extensor -, hip extensor + on the stance leg.
    assert _moment(ref, "stance_ankle")[0] == pytest.approx(st["ankle_plantarflexor_moment_Nm_per_kg"] * mass, rel=1e-9)
    assert _moment(ref, "stance_knee")[0] == pytest.approx(-st["knee_extensor_moment_Nm_per_kg"] * mass, rel=1e-9)
    assert _moment(ref, "stance_hip")[0] == pytest.approx(st["hip_extensor_moment_Nm_per_kg"] * mass, rel=1e-9)
    assert _moment(ref, "swing_hip")[0] == pytest.approx(-sw["hip_extensor_moment_Nm_per_kg"] * mass, rel=1e-9)
    assert _moment(ref, "swing_knee")[0] == pytest.approx(sw["knee_extensor_moment_Nm_per_kg"] * mass, rel=1e-9)
    assert _moment(ref, "swing_ankle")[0] == pytest.approx(-sw["ankle_plantarflexor_moment_Nm_per_kg"] * mass,
                                                           rel=1e-9)
    # Late stance: a large plantarflexor moment, positive in the project convention (anticlockwise on the shank).
    ankle = _moment(ref, "stance_ankle")
    late = ref.t_s > 0.5 * ref.duration_s
    assert np.all(ankle[late] > 0.0) and ankle.max() > 1.2 * mass


def test_grf_is_about_one_body_weight(model_of):
    ref = model_reference(model_of(3))
    fy = ref.grf_bw_pct[:, 1]
    assert fy[0] == pytest.approx(_row(10.0)["grf_vertical_N_per_kg"] / 9.81 * 100.0, rel=1e-9)
    assert 85.0 < fy.mean() < 100.0
    assert 60.0 < fy.min() and fy.max() < 120.0
    # Braking, then propulsion.
    assert ref.grf_bw_pct[0, 0] < 0.0 < ref.grf_bw_pct[-1, 0]


# --------------------------------------------------------------------------- sign agreement (issue 3)

def _reference_inverse_dynamics(model, *, timing, quasi_static=False):
    """Newton-Euler moments of ``model`` moving as the reference (first phase; locked segments at their lock)."""
    ref = model_reference(model, timing=timing)
    ang, vel = ref.angles_rad.copy(), ref.velocities_rps.copy()
    acc = CubicSpline(ref.t_s, vel, axis=0)(ref.t_s, 1)
    phase = model.phases[0].name
    for seg, lock in model.phase(phase).locked_rad.items():
        j = model.segment_names.index(seg)
        ang[:, j], vel[:, j], acc[:, j] = lock, 0.0, 0.0
    if quasi_static:
        vel, acc = np.zeros_like(vel), np.zeros_like(acc)
    return ref, inverse_dynamics(model, ang, vel, acc, phase=phase)


def _agreement(ref, idr, joint):
    j = ref.model.moment_joints.index(joint)
    w, m = ref.moments_nm[:, j], idr.moments_nm[:, j]
    large = np.abs(w) > LARGE_FRACTION * np.abs(w).max()
    return float(np.mean(np.sign(w[large]) == np.sign(m[large])))


@pytest.mark.parametrize("timing", ["paper", "natural"])
@pytest.mark.parametrize("number", [1, 2, 3, 4, 5])
def test_stance_hip_moment_sign_agrees_with_winter(number, timing, model_of):
    ref, idr = _reference_inverse_dynamics(model_of(number), timing=timing)
    agree = _agreement(ref, idr, "stance_hip")
    print(f"model {number} {timing}: stance_hip sign agreement {agree:.2f}")
    assert agree > SIGN_AGREEMENT


@pytest.mark.parametrize("timing", ["paper", "natural"])
@pytest.mark.parametrize("joint", ["swing_hip", "swing_knee"])
def test_swing_leg_moment_signs_agree_with_winter(joint, timing, model_of):
    ref, idr = _reference_inverse_dynamics(model_of(5), timing=timing)
    agree = _agreement(ref, idr, joint)
    print(f"model 5 {timing}: {joint} sign agreement {agree:.2f}")
    assert agree > SIGN_AGREEMENT


@pytest.mark.parametrize("number, joint", [(2, "stance_knee"), (3, "stance_ankle"), (3, "stance_knee"),
                                           (5, "stance_ankle"), (5, "stance_knee")])
def test_stance_ankle_and_knee_signs_agree_with_winter_under_gravity(number, joint, model_of):
    # Quasi-static (the reference posture, at rest): checks the sign conversion of the distal stance moments
    # free of the reference's inertial terms, which dominate them (see the xfail below).
    ref, idr = _reference_inverse_dynamics(model_of(number), timing="natural", quasi_static=True)
    agree = _agreement(ref, idr, joint)
    print(f"model {number} quasi-static: {joint} sign agreement {agree:.2f}")
    assert agree > SIGN_AGREEMENT


@pytest.mark.xfail(strict=True, reason=(
    "The reference kinematics (HAT vertical, stance foot flat, Winter's joint angles) imply COM accelerations "
    "far from Winter's GRF (inverse dynamics gives -60..-80 % BW braking at the window start vs Winter's -20 %, "
    "and the vertical GRF falls to ~50 % BW at its end vs 103 %); the resulting inertial terms flip the full "
    "inverse-dynamics ankle and knee moments (correlation with Winter about -0.9). Reported to the lead."))
@pytest.mark.parametrize("number, joint", [(3, "stance_ankle"), (3, "stance_knee"), (5, "stance_ankle"),
                                           (5, "stance_knee")])
def test_stance_ankle_and_knee_signs_agree_with_winter_full_dynamics(number, joint, model_of):
    ref, idr = _reference_inverse_dynamics(model_of(number), timing="natural")
    assert _agreement(ref, idr, joint) > SIGN_AGREEMENT
