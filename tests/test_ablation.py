"""Ablations as description transforms: valid descriptions, the expected locks, and derived equations that agree with the transform."""
from __future__ import annotations

import numpy as np
import pytest

from gaitladder.dynamics.kinematics import world_points
from gaitladder.dynamics.lagrange import derive
from gaitladder.model.ablation import MECHANISMS, ablate, weld
from gaitladder.model.description import ModelDescription
from gaitladder.model.ladder import build_model


@pytest.fixture(scope="module")
def model5():
    return build_model(5, mass_kg=80.0, height_m=1.8)


def test_every_mechanism_gives_a_valid_description_that_round_trips(model5):
    for mech in MECHANISMS:
        ab = ablate(model5, mech)
        again = ModelDescription.from_dict(ab.model.to_dict())
        assert again == ab.model
        assert ab.model.total_mass_kg == pytest.approx(model5.total_mass_kg, rel=1e-12)
        for p in ab.model.phases:
            derive(ab.model, p.name)  # the derivation accepts it


def test_expected_segments_joints_and_phases_are_gone(model5):
    knees = ablate(model5, "knees")
    assert "stance_knee" not in knees.model.moment_joints and "swing_knee" not in knees.model.moment_joints
    assert dict(knees.welded) == {"stance_thigh": "stance_shank", "swing_shank": "swing_thigh"}
    ankle = ablate(model5, "swing_ankle")
    assert ankle.model.moment_joints == tuple(j for j in model5.moment_joints if j != "swing_ankle")
    assert dict(ankle.welded) == {"swing_foot": "swing_shank"}
    flat = ablate(model5, "heel_rise")
    assert [p.name for p in flat.model.phases] == ["foot_flat"] and flat.model.transitions == ()
    assert all("stance_foot" in p.locked_rad for p in flat.model.phases)


@pytest.mark.parametrize("mechanism", ["knees", "swing_ankle"])
def test_welded_pose_is_the_original_pose_with_the_joint_straight(model5, mechanism):
    """Every landmark of the welded model is where the original puts it with the welded segments moving together."""
    ab = ablate(model5, mechanism)
    rng = np.random.default_rng(3)
    q = rng.uniform(-0.6, 0.6, size=(5, len(ab.model.segment_names)))
    ours = world_points(ab.model, q)
    theirs = world_points(model5, ab.expand_angles(q))
    for key, xy in theirs.items():
        seg, label = key.split(".")
        if label in ("joint", "com"):
            continue
        owner = ab.welded.get(seg, seg)
        mine = f"{owner}.{label}" if f"{owner}.{label}" in ours else f"{owner}.{seg}_{label}"
        np.testing.assert_allclose(ours[mine], xy, atol=1e-12, err_msg=key)


@pytest.mark.parametrize("mechanism,phase", [("knees", "foot_flat"), ("knees", "heel_rise"),
                                             ("swing_ankle", "heel_rise")])
def test_derivation_agrees_with_the_transform(model5, mechanism, phase):
    """The welded model's residual is the original's projected onto the welded motion: ``G^T r(Gq, Gq', Gq'', tau)``.

    With the welded segments moving together (q_full = G q), the joint moments of the welded joints are internal
    and drop out of ``G^T``, whatever their value.
    """
    ab = ablate(model5, mechanism)
    full, small = derive(model5, phase), derive(ab.model, phase)
    G = np.zeros((full.n, small.n))
    for i, s in enumerate(full.coordinates):
        G[i, small.coordinates.index(ab.welded.get(s, s))] = 1.0
    rng = np.random.default_rng(7)
    for _ in range(3):
        q, qd, qdd = (rng.uniform(-0.5, 0.5, small.n) for _ in range(3))
        tau_small = rng.normal(0.0, 30.0, len(ab.model.moment_joints))
        tau_full = rng.normal(0.0, 30.0, len(model5.moment_joints))  # welded joints: any moment
        for j, name in enumerate(model5.moment_joints):
            if name in ab.model.moment_joints:
                tau_full[j] = tau_small[ab.model.moment_joints.index(name)]
        r_full = np.asarray(full.implicit(G @ q, G @ qd, G @ qdd, tau_full)).ravel()
        r_small = np.asarray(small.implicit(q, qd, qdd, tau_small)).ravel()
        np.testing.assert_allclose(G.T @ r_full, r_small, rtol=1e-10, atol=1e-9)


def test_the_projection_test_can_fail(model5):
    """A transform that misplaces the welded thigh's centre of mass by 5 cm is caught by the projection check."""
    from dataclasses import replace
    bent = replace(model5, segments=tuple(replace(s, com_m=(s.com_m[0] + 0.05, s.com_m[1]))
                                          if s.name == "stance_thigh" else s for s in model5.segments))
    ab = ablate(bent, "knees")
    full, small = derive(model5, "foot_flat"), derive(ab.model, "foot_flat")
    G = np.zeros((full.n, small.n))
    for i, s in enumerate(full.coordinates):
        G[i, small.coordinates.index(ab.welded.get(s, s))] = 1.0
    q = np.full(small.n, 0.3)
    r_full = np.asarray(full.implicit(G @ q, G @ q, G @ q, np.zeros(6))).ravel()
    r_small = np.asarray(small.implicit(q, q, q, np.zeros(4))).ravel()
    assert np.max(np.abs(G.T @ r_full - r_small)) > 1e-3


def test_bad_ablations_are_refused():
    m1 = build_model(1, mass_kg=80.0, height_m=1.8)
    with pytest.raises(ValueError, match="no stance foot"):
        ablate(m1, "heel_rise")
    with pytest.raises(ValueError, match="no knee"):
        ablate(m1, "knees")
    with pytest.raises(ValueError, match="unknown mechanism"):
        ablate(m1, "arms")
    with pytest.raises(ValueError, match="root"):
        weld(m1, "stance_leg")


def test_model6_knees_ablation_keeps_a_valid_swap_and_agrees_with_the_derivation():
    """On the half-stride swap model: the merged legs are swap partners, and the projection check holds with a free root."""
    m6 = build_model(6, mass_kg=80.0, height_m=1.8)
    ab = ablate(m6, "knees")
    assert ab.model.swap_pairs == (("stance_foot", "swing_foot"), ("stance_shank", "swing_thigh"))
    assert ModelDescription.from_dict(ab.model.to_dict()) == ab.model
    full, small = derive(m6, "foot_flat"), derive(ab.model, "foot_flat")
    G = np.zeros((full.n, small.n))
    for i, s in enumerate(full.coordinates):
        G[i, small.coordinates.index(ab.welded.get(s, s))] = 1.0
    rng = np.random.default_rng(11)
    q, qd, qdd = (rng.uniform(-0.4, 0.4, small.n) for _ in range(3))
    tau_small = rng.normal(0.0, 30.0, len(ab.model.moment_joints))
    tau_full = np.array([tau_small[ab.model.moment_joints.index(j)] if j in ab.model.moment_joints else 17.0
                         for j in m6.moment_joints])
    r_full = np.asarray(full.implicit(G @ q, G @ qd, G @ qdd, tau_full)).ravel()
    r_small = np.asarray(small.implicit(q, qd, qdd, tau_small)).ravel()
    np.testing.assert_allclose(G.T @ r_full, r_small, rtol=1e-10, atol=1e-9)


def test_model6_heel_rise_and_swing_ankle_ablations_are_per_phase_and_derive():
    """Without heel rise the swing heel strike ends foot flat (the swap closes from there, the stance heel released
    unloaded); without the swing ankle the description is unchanged and the swinging foot is welded to its shank in
    the phases it touches nothing (whichever leg swings, through the swap)."""
    m6 = build_model(6, mass_kg=80.0, height_m=1.8)
    flat = ablate(m6, "heel_rise")
    assert [p.name for p in flat.model.phases] == ["loading", "flat_double", "foot_flat"]
    assert [(t.from_phase, t.to_phase, t.swap) for t in flat.model.transitions] == [
        ("loading", "flat_double", False), ("flat_double", "foot_flat", False), ("foot_flat", "loading", True)]
    assert flat.release_at_swap and flat.phase_welds == ()
    assert all("heel" in {c.point for c in p.contacts if c.segment == "stance_foot"} for p in flat.model.phases)
    ankle = ablate(m6, "swing_ankle")
    assert ankle.model.segments == m6.segments and ankle.model.phases == m6.phases
    assert ankle.phase_welds == (("foot_flat", "swing_foot", "swing_shank"), ("heel_rise", "swing_foot", "swing_shank"))
    for ab in (flat, ankle):
        assert ModelDescription.from_dict(ab.model.to_dict()) == ab.model
        for p in ab.model.phases:
            derive(ab.model, p.name)
    from gaitladder.study.prediction import applicable_mechanisms
    assert applicable_mechanisms(m6) == MECHANISMS
