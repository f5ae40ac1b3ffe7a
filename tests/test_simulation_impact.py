"""The rigid-impact reset: a compass whose swing heel strikes the ground (free base, contact pins)."""
from __future__ import annotations

import numpy as np
from scipy.linalg import null_space

from gaitladder.dynamics.actuation import MomentSchedule
from gaitladder.dynamics.lagrange import derive
from gaitladder.frozen import FrozenMap
from gaitladder.model import Contact, ModelDescription, Phase, Segment, Transition
from gaitladder.simulation import InitialState, simulate
from gaitladder.simulation.state import impact_velocities

LEG_M = 0.9


def _contact_jacobian(eq, q) -> np.ndarray:
    """``J`` (2C, n): the contacts' velocities are ``J q'`` (columns: responses to unit rates)."""
    anchors = np.zeros(2 * len(eq.contacts))
    return np.column_stack([np.asarray(eq.constraint_residuals_fn(q, e, anchors)[1]).ravel() for e in np.eye(eq.n)])


def _compass() -> ModelDescription:
    """A stiff stance leg and a kneed swing leg joined at the hip; the swing heel becomes a contact at heel strike."""
    stance = Segment(name="stance_leg", parent=None, joint="ground", joint_position_in_parent_m=(0.0, 0.0),
                     com_m=(0.0, 0.5), mass_kg=8.0, inertia_kgm2=0.5, actuated=False,
                     points_m=FrozenMap({"foot": (0.0, 0.0), "hip": (0.0, LEG_M)}))
    thigh = Segment(name="swing_thigh", parent="stance_leg", joint="hip", joint_position_in_parent_m=(0.0, LEG_M),
                    com_m=(0.0, -0.2), mass_kg=6.0, inertia_kgm2=0.1, actuated=True,
                    points_m=FrozenMap({"knee": (0.0, -LEG_M / 2)}))
    shank = Segment(name="swing_shank", parent="swing_thigh", joint="knee", joint_position_in_parent_m=(0.0, -LEG_M / 2),
                    com_m=(0.0, -0.2), mass_kg=3.0, inertia_kgm2=0.05, actuated=True,
                    points_m=FrozenMap({"heel": (0.0, -LEG_M / 2)}))
    return ModelDescription(
        name="compass", segments=(stance, thigh, shank),
        phases=(Phase("single", contacts=(Contact("stance_leg", "foot"),)),
                Phase("double", contacts=(Contact("stance_leg", "foot"), Contact("swing_shank", "heel")))),
        transitions=(Transition("single", "double", "heel_strike", reset="impact"),),
        gravity_mps2=9.81, root_origin_m=(0.0, 0.0), foot_contact=None, root="free")


def test_impact_stops_the_contacts_by_a_contact_impulse_and_loses_energy():
    eq = derive(_compass(), "double")
    rng = np.random.default_rng(7)
    q = np.array([0.0, 0.0, -0.3, 0.3, 0.3])  # legs spread symmetrically, swing knee straight: heel down
    for _ in range(5):
        qd_minus = rng.normal(size=5)
        qd_plus = impact_velocities(eq, q, qd_minus)
        jac = _contact_jacobian(eq, q)
        assert jac.shape == (4, 5)  # foot x, y; heel x, y
        np.testing.assert_allclose(jac @ qd_plus, 0.0, atol=1e-12)
        m = np.asarray(eq.mass_fn(q))
        # The momentum change lies in the span of J^T: no generalised impulse along free motions.
        np.testing.assert_allclose(null_space(jac).T @ m @ (qd_plus - qd_minus), 0.0, atol=1e-10)
        assert 0.5 * qd_plus @ m @ qd_plus < 0.5 * qd_minus @ m @ qd_minus


def test_heel_strike_with_impact_in_a_simulation():
    model = _compass()
    zero = MomentSchedule.zeros(model.moment_joints, duration_s=0.6, n_nodes=5)
    # Falling forward (hip towards +x) with the swing leg ahead: its heel comes down.
    start = InitialState(
        angles_rad={"root_x": 0.0, "root_y": 0.0, "stance_leg": -0.1, "swing_thigh": 0.3, "swing_shank": 0.2},
        velocities_rps={"root_x": 0.0, "root_y": 0.0, "stance_leg": -1.0, "swing_thigh": 0.0, "swing_shank": 0.0})
    res = simulate(model, moments=zero, initial=start, duration_s=0.6)
    assert res.success
    (event,) = res.events
    assert event.name == "heel_strike" and event.to_phase == "double"
    before = np.flatnonzero(res.t_s < event.time_s)[-1]
    after = before + 1
    energy = res.kinetic_energy_j + res.potential_energy_j
    assert energy[after] < energy[before] - 1e-3  # the plastic impact dissipates
    assert np.max(np.abs(energy[:before + 1] - energy[0])) < 1e-6 * abs(energy[0])  # conserved before it
    eq = derive(model, "double")
    heel = eq.point_names.index("swing_shank.heel")
    q = np.column_stack([res.root_m, res.angles_rad])
    heights = [float(np.asarray(eq.points_fn(qq))[1, heel]) for qq in q[after:]]
    assert np.max(np.abs(heights)) < 1e-6  # the heel stays on the ground after the strike


def _hopper() -> ModelDescription:
    """The compass in single support, lifting off (toe_off) into flight when its foot's vertical load vanishes."""
    compass = _compass()
    return ModelDescription(
        name="hopper", segments=compass.segments,
        phases=(Phase("single", contacts=(Contact("stance_leg", "foot"),)), Phase("flight")),
        transitions=(Transition("single", "flight", "toe_off"),),
        gravity_mps2=9.81, root_origin_m=(0.0, 0.0), foot_contact=None, root="free")


def test_toe_off_fires_where_the_vertical_grf_crosses_zero_and_flight_is_ballistic():
    model = _hopper()
    duration = 0.3
    # A hip moment flinging the swing leg up pulls the stance foot off the ground.
    moments = MomentSchedule(joints=model.moment_joints, times_s=np.linspace(0.0, duration, 5),
                             nodes_nm=np.column_stack([np.full(5, 400.0), np.zeros(5)]))
    start = InitialState(
        angles_rad={"root_x": 0.0, "root_y": 0.0, "stance_leg": 0.0, "swing_thigh": 0.0, "swing_shank": 0.0},
        velocities_rps={"root_x": 0.0, "root_y": 0.0, "stance_leg": 0.0, "swing_thigh": 0.0, "swing_shank": 0.0})
    held = simulate(model, moments=moments, initial=start, duration_s=duration, phase="single")
    k = np.flatnonzero(held.grf_n[:, 1] < 0)[0]
    window = slice(k - 2, k + 2)  # the cubic through the four samples around the sign change
    roots = np.roots(np.polyfit(held.t_s[window] - held.t_s[k], held.grf_n[window, 1], 3)).real
    crossing = held.t_s[k] + roots[np.argmin(np.abs(roots + 5e-4))]
    for method in ("cvodes", "DOP853"):
        res = simulate(model, moments=moments, initial=start, duration_s=duration, method=method)
        (event,) = res.events
        assert event.name == "toe_off" and event.to_phase == "flight"
        assert abs(event.time_s - crossing) < 1e-6
        assert not [w for w in res.warnings if w.code == "negative_vertical_grf"]  # in flight nothing touches
        flight = np.flatnonzero(res.t_s > event.time_s + 2e-3)
        com_y = res.com_m[flight, 1]
        acc = np.diff(com_y, 2) / np.diff(res.t_s[flight])[:-1] ** 2
        np.testing.assert_allclose(acc, -model.gravity_mps2, rtol=1e-4)  # only gravity acts in flight
        np.testing.assert_allclose(res.grf_n[flight], 0.0, atol=1e-9)
        on_ground = res.t_s < event.time_s
        np.testing.assert_allclose(res.root_m[on_ground], 0.0, atol=1e-9)  # the pinned foot stays put ...
        assert res.root_m[-1, 1] > 1e-3  # ... until it leaves the ground
