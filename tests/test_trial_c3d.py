"""The two real C3D trials: events (EVENT group and plates), plate -> foot, COP in the foot, SUBJECT, angles vs stored."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from gaitladder.conventions import GRAVITY_MPS2
from test_trial_helpers import S2MLAB, SCHREIBER, built, recording

BOTH = [SCHREIBER.name, S2MLAB.name]


def _frames(a_s, b_s, rate_hz):
    return abs(a_s - b_s) * rate_hz


@pytest.mark.parametrize("name", BOTH)
def test_events_found_are_the_files_own_within_one_frame(name):
    rec = recording(name)
    trial, report = built(name)
    own = rec.events
    assert len(own) == 7
    for e in own:
        match = [f for f in report.events if f.side == e.side and f.kind == e.kind]
        d = min(_frames(f.time_s, e.time_s, rec.rate_hz) for f in match)
        print(f"{name}: {e.side} {e.kind} {e.time_s:.3f} s -> {d:.2f} frames")
        assert d <= 1.0
    # The stride and its headers follow from those events.
    s0, s1 = report.stride_s
    assert trial.stride_time_s == pytest.approx(s1 - s0)
    assert 0 < trial.contralateral_toe_off_pct < trial.contralateral_heel_strike_pct < trial.toe_off_pct < 100


@pytest.mark.parametrize("name", BOTH)
def test_plate_events_agree_with_the_event_group(name):
    """With EVENT ignored, plate heel strikes fall within two frames of the file's; toe-offs are printed.

    The labs' toe-offs come later than the 20 N unloading (Schreiber & Moissenet's plate data are
    zeroed below 50 N): 1-9 frames, asserted within 10 so that a wrong plate or clock still fails.
    """
    rec = recording(name)
    _, report = built(name, ignore_events=True)
    plate_events = [e for e in report.events if e.source.startswith("plate")]
    assert len(plate_events) == 4
    for e in plate_events:
        ref = min((r for r in rec.events if r.side == e.side and r.kind == e.kind),
                  key=lambda r: abs(r.time_s - e.time_s))
        d = (e.time_s - ref.time_s) * rec.rate_hz
        print(f"{name}: plate {e.side} {e.kind} {e.time_s:.3f} s vs EVENT {ref.time_s:.3f} s: {d:+.2f} frames")
        assert abs(d) <= (2.0 if e.kind == "heel_strike" else 10.0)


@pytest.mark.parametrize("name", BOTH)
def test_each_plate_goes_to_the_foot_the_event_group_says_is_down(name):
    rec = recording(name)
    _, report = built(name)
    assert len(report.contacts) == 2
    for c in report.contacts:
        strike = min((e for e in rec.events if e.kind == "heel_strike"), key=lambda e: abs(e.time_s - c.on_s))
        print(f"{name}: {c.plate} loaded at {c.on_s:.3f} s -> {c.side}; EVENT heel strike {strike.side} "
              f"at {strike.time_s:.3f} s")
        assert c.side == strike.side


@pytest.mark.parametrize("name", BOTH)
def test_cop_stays_inside_the_foot_during_stance(name):
    """The COP (forward) lies between the heel and toe markers (+/- 3 cm) wherever the foot bears > 100 N."""
    from gaitladder.reference.trial.build import filtered_markers
    trial, report = built(name)
    rec = recording(name)
    axes = report.axes
    for c in report.contacts:
        side = c.side
        prefix = "R_" if side == "right" else "L_"
        m = filtered_markers(rec, [prefix + "FCC", prefix + "FM2"], 6.0)
        plate = next(p for p in rec.plates if p.name == c.plate)
        loaded = plate.force_n[:, 2] > 100.0
        t = plate.time_s[loaded]
        cop = axes.sagittal(plate.cop_m[loaded])[:, 0]
        heel = np.interp(t, rec.time_s, axes.sagittal(m[prefix + "FCC"])[:, 0])
        toe = np.interp(t, rec.time_s, axes.sagittal(m[prefix + "FM2"])[:, 0])
        behind = np.max(heel - cop)
        ahead = np.max(cop - toe)
        print(f"{name} {side}: COP at most {behind * 100:.1f} cm behind the heel, {ahead * 100:.1f} cm past the toe")
        assert behind < 0.03 and ahead < 0.03
    # and the table's COP columns are finite in stance and relative to the stated origin
    col = trial.columns["contralateral_cop_x_m"]
    assert np.isfinite(col).any()
    assert any("cop_origin" in n for n in trial.notes)


def test_mass_and_height_from_the_subject_group():
    trial, report = built(SCHREIBER.name)
    print(report.mass_from, "|", report.height_from)
    assert trial.mass_kg == pytest.approx(67.0)
    assert trial.height_m == pytest.approx(1.655, abs=1e-6)
    assert "SUBJECT" in report.mass_from and "SUBJECT" in report.height_from


def test_mass_from_the_plates_when_the_file_has_none():
    """s2mLab states no mass: the mean total vertical force over the steps with every stance on a plate / g."""
    rec = recording(S2MLAB.name)
    trial, report = built(S2MLAB.name)
    print(report.mass_from)
    assert "estimated" in report.mass_from
    # Recompute independently from the raw plates over the stated step (right heel strike to left heel strike).
    rhs = next(e.time_s for e in rec.events if e.side == "right" and e.kind == "heel_strike")
    lhs = next(e.time_s for e in rec.events if e.side == "left" and e.kind == "heel_strike" and e.time_s > rhs)
    t = rec.plates[0].time_s
    inside = (t >= rhs) & (t <= lhs)
    fz = sum(p.force_n[inside, 2] for p in rec.plates)
    assert trial.mass_kg == pytest.approx(fz.mean() / GRAVITY_MPS2, rel=0.01)
    assert 50 < trial.mass_kg < 90


def test_sagittal_angles_from_markers_match_the_stored_s2mlab_angles():
    """Component 0 (rotation about the medio-lateral axis) of R_Hip/R_Knee/R_Ankle is sagittal; R_Knee is
    negative in flexion. After removing a constant offset: RMS <= 5 deg and r >= 0.95."""
    rec = recording(S2MLAB.name)
    trial, report = built(S2MLAB.name)
    s0, s1 = report.stride_s
    tq = s0 + trial.percent_stride / 100.0 * (s1 - s0)
    for col, label, sign in (("hip_flexion_deg", "R_Hip", 1), ("knee_flexion_deg", "R_Knee", -1),
                             ("ankle_dorsiflexion_deg", "R_Ankle", 1)):
        stored = sign * CubicSpline(rec.time_s, rec.stored_angles_deg[label][:, 0])(tq)
        ours = trial.columns[col]
        diff = ours - stored
        offset = diff.mean()
        rms = float(np.sqrt(np.mean((diff - offset) ** 2)))
        r = float(np.corrcoef(ours, stored)[0, 1])
        print(f"{col} vs {label}[0]: offset {offset:+.2f} deg, RMS {rms:.2f} deg, r {r:.3f}")
        assert rms <= 5.0 and r >= 0.95


def test_walking_direction_and_up_detected_for_both_labs():
    assert (built(SCHREIBER.name)[1].axes.forward, built(SCHREIBER.name)[1].axes.up) == ("-x", "+z")
    assert (built(S2MLAB.name)[1].axes.forward, built(S2MLAB.name)[1].axes.up) == ("+x", "+z")
    # walking speed positive along the detected direction: slow (C1) for Schreiber & Moissenet
    assert 0.2 < built(SCHREIBER.name)[0].speed_mps < 0.6
    assert 1.0 < built(S2MLAB.name)[0].speed_mps < 1.8


def test_an_event_group_without_toe_offs_is_completed_from_the_plates():
    from dataclasses import replace
    from gaitladder.reference.trial.build import build_trial
    rec = recording(S2MLAB.name)
    strikes_only = replace(rec, events=tuple(e for e in rec.events if e.kind == "heel_strike"))
    trial, report = build_trial(strikes_only, height_m=1.75)
    full, _ = built(S2MLAB.name)
    assert any("has no" in n and "toe off" in n for n in report.notes)
    assert report.stride_s == built(S2MLAB.name)[1].stride_s
    print("toe-off %:", trial.toe_off_pct, "with the file's:", full.toe_off_pct)
    assert trial.toe_off_pct == pytest.approx(full.toe_off_pct, abs=100 * 2.5 / 200 / trial.stride_time_s)
