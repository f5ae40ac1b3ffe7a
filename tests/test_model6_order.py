"""Model 6's phase order follows the subject's events: foot flat before the other toe-off (Winter), or after it (s2mLab).

The sequence is ``loading -> flat_double -> foot_flat -> heel_rise`` when the stance foot is flat before the other
foot leaves the ground, ``loading -> heel_single -> foot_flat -> heel_rise`` when it leaves first
(:func:`gaitladder.model.ladder.stride_with_order`, chosen by :func:`gaitladder.fitting.stride.stride_order`).
"""
from __future__ import annotations

import numpy as np
import pytest

from gaitladder.dynamics.lagrange import derive
from gaitladder.fitting.stride import StrideOptions, reference_events_pct, stride_order
from gaitladder.model import build_model
from gaitladder.model.description import ModelDescription
from gaitladder.model.ladder import HEEL_SINGLE, STRIDE_PHASES, stride_with_order
from gaitladder.products.stride import stride_event_names
from gaitladder.reference.gait_table import model_reference, parse_gait_table


@pytest.fixture(scope="module")
def model6():
    return build_model(6, mass_kg=70.0, height_m=1.75)


def test_toe_off_first_replaces_flat_double_by_single_support_on_the_heel(model6):
    m = stride_with_order(model6, "toe_off_first")
    assert [p.name for p in m.phases] == ["loading", HEEL_SINGLE, "foot_flat", "heel_rise"]
    assert [(c.segment, c.point) for c in m.phase(HEEL_SINGLE).contacts] == [("stance_foot", "heel")]
    steps = [(t.from_phase, t.to_phase, t.event, t.reset, t.swap) for t in m.transitions]
    assert steps == [("loading", HEEL_SINGLE, "toe_off", "continuous", False),
                     (HEEL_SINGLE, "foot_flat", "heel_strike", "impact", False),
                     ("foot_flat", "heel_rise", "toe_off", "continuous", False),
                     ("heel_rise", "loading", "heel_strike", "impact", True)]
    assert m.name == model6.name and m.segments == model6.segments and m.swap_pairs == model6.swap_pairs
    assert ModelDescription.from_dict(m.to_dict()) == m
    assert derive(m, HEEL_SINGLE).n == derive(model6, "loading").n  # the free root: every segment free
    assert stride_with_order(model6, "flat_first") is model6 and stride_with_order(m, "toe_off_first") is m
    with pytest.raises(ValueError, match="is not Model 6"):
        stride_with_order(build_model(5, mass_kg=70.0, height_m=1.75), "toe_off_first")
    with pytest.raises(ValueError, match="unknown stride order"):
        stride_with_order(model6, "sideways")


def test_the_switch_events_are_named_in_each_orders_own_time_order(model6):
    assert stride_event_names(model6) == ("foot_flat", "other_toe_off", "heel_rise")
    assert stride_event_names(stride_with_order(model6, "toe_off_first")) == ("other_toe_off", "foot_flat",
                                                                             "heel_rise")


def test_winters_stride_keeps_the_built_order(model6):
    """Winter's foot is flat (its angle reaches 0) at 5.7 % of the stride; the other foot's force falls below
    1 % BW at 13.6 %: foot flat first, so his fit is the one it always was."""
    flat, toe = reference_events_pct(model_reference(model6, timing="natural"))
    assert flat == pytest.approx(5.7, abs=0.2) and toe == pytest.approx(13.6, abs=0.2)
    assert stride_order(model_reference(model6, timing="natural")) == "flat_first"
    with pytest.raises(ValueError, match="phase_order"):
        StrideOptions(phase_order="random")


def s2mlab_reference(model6):
    from tests.test_trial_helpers import S2MLAB, built
    trial = built(S2MLAB.name)
    trial = trial[0] if isinstance(trial, tuple) else trial
    table = parse_gait_table(trial.to_csv_text().splitlines(), source="s2mlab", stride_time_s=trial.stride_time_s)
    # The subject the trial states (the plates' 69.6 kg, the given 1.75 m), as 'gaitladder fit --reference' builds.
    model = build_model(6, mass_kg=table.header.mass_kg, height_m=table.header.height_m)
    return model_reference(model, table=table, timing="natural")


def test_s2mlabs_other_foot_leaves_before_its_stance_foot_is_flat(model6):
    """s2mLab's right stride: the lab's contralateral toe-off at 11.35 %, the stance foot flat at ~12.1 %."""
    from tests.test_trial_helpers import S2MLAB, need
    need(S2MLAB)
    ref = s2mlab_reference(model6)
    flat, toe = reference_events_pct(ref)
    assert toe == pytest.approx(11.35, abs=0.05) and flat == pytest.approx(12.1, abs=0.3) and toe < flat
    foot = np.degrees(ref.angles_rad[:, ref.model.segment_names.index("stance_foot")])
    pct = ref.t_s / ref.duration_s * ref.percent_end
    assert np.interp(toe, pct, foot) > 0.0  # still tilted on its heel when the other foot leaves
    assert stride_order(ref) == "toe_off_first"


def test_s2mlabs_fit_in_its_own_order_converges_and_tracks_its_ankle_closer(model6):
    """With ``phase_order="events"`` the fit's other toe-off comes before its foot flat, as the subject's, it
    converges, and the stance ankle tracks within 1 deg RMS (the fixed order: 1.64 deg)."""
    from gaitladder.fitting.stride import fit_stride, stride_tracking
    from tests.test_trial_helpers import S2MLAB, need
    need(S2MLAB)
    ref = s2mlab_reference(model6)
    fit = fit_stride(ref.model, ref, options=StrideOptions(phase_order="events"))
    assert fit.success, (fit.message, fit.iterations)
    assert [p.name for p in fit.model.phases][1] == HEEL_SINGLE
    toe, flat, rise = fit.switch_times_s
    assert 0.0 < toe < flat < rise < ref.duration_s
    tracking = stride_tracking(fit, ref)
    assert tracking["joint_angle_rms_deg"]["stance_ankle"] < 1.0
    assert max(tracking["joint_angle_rms_deg"].values()) < 2.0
    assert max(tracking["grf_y_rms_bw_pct"].values()) < 5.0
