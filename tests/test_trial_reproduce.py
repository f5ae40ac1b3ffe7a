"""The whole ladder on the two real trials (``reproduce`` with the subject's gait trial as reference): convergence, re-simulation and tracking, with the numbers printed."""
from __future__ import annotations

import pytest

from tests.test_trial_helpers import S2MLAB, SCHREIBER, built

STARTS = 2
"""Fewer starts than the command's 16 keep the test short; the report quotes the default run."""


def _ladder(tmp_path, name, timing):
    from gaitladder.reference.gait_table import parse_gait_table
    from gaitladder.study.reproduce import reproduce
    trial, _ = built(name)
    csv = tmp_path / f"{name}.csv"
    csv.write_text(trial.to_csv_text())
    table = parse_gait_table(trial.to_csv_text().splitlines(), source=str(csv), stride_time_s=trial.stride_time_s)
    result = reproduce(tmp_path / "out", table=table, starts=STARTS, timing=timing)
    rows = {}
    for n, r in result.fits.items():
        foot = r.model.foot_contact.segment if r.model.foot_contact else None
        tracked = {s: v for s, v in r.angle_rms_deg.items() if s != foot}
        worst = max(tracked, key=tracked.get)
        rows[n] = (r.success, r.resim_max_deviation_deg, worst, tracked[worst])
        print(f"{name} ({timing}) M{n}: converged {r.success}, re-simulation {r.resim_max_deviation_deg:.4f} deg, "
              f"worst tracked {worst} {tracked[worst]:.2f} deg RMS")
    return result, rows


# s2mLab: normal speed (single support 0.355 s), own timing. Schreiber & Moissenet C1: their slowest
# speed, 0.39 m/s, whose own single support lasts 0.90 s; see the natural-timing case below.
CASES = [pytest.param(S2MLAB.name, None, id="s2mlab-natural"),
         pytest.param(SCHREIBER.name, "paper", id="schreiber-paper")]


@pytest.mark.parametrize("name, timing", CASES)
def test_ladder_on_a_real_trial_converges_resimulates_and_tracks(tmp_path, name, timing):
    result, rows = _ladder(tmp_path, name, timing)
    assert result.complete and all(ok for ok, *_ in rows.values())
    assert all(dev <= 0.1 for _, dev, _, _ in rows.values())
    assert all(rows[n][3] <= 2.0 for n in (2, 3, 4, 5)), rows
    text = (result.out_dir / "table1.md").read_text()
    assert "subject's reference" in text and "/ " not in text.split("|---|")[1]
    findings = (result.out_dir / "findings.md").read_text()
    assert "below Winter's 111 % BW" not in findings and "below the subject's own first peak" in findings
    assert "own stance-foot GRF" in findings


def test_schreiber_slow_trial_at_its_own_timing_is_true_or_refused(tmp_path):
    """0.90 s of single support (0.39 m/s): Models 1, 3-5 succeed, re-simulated by segments where single shooting
    cannot; Model 2 (no ankle moment) cannot track the stride and is refused: no number of it in Table 1."""
    result, rows = _ladder(tmp_path, SCHREIBER.name, None)
    assert not result.complete
    assert {n for n, (ok, *_) in rows.items() if not ok} == {2}
    assert result.fits[2].failed_checks == ("tracking",)
    assert all(rows[n][1] <= 0.1 for n in (1, 2, 3, 4, 5))
    assert all(rows[n][3] <= 1.0 for n in (3, 4, 5)), rows
    for n in (3, 4, 5):
        assert result.fits[n].resimulation.startswith("multiple shooting")
        assert result.fits[n].single_shooting_deviation_deg > 1.0
    text = (result.out_dir / "table1.md").read_text()
    assert "failed" in text and "Model 2: worst tracked segment" in text
    assert "finding(s) that need them are left out" in (result.out_dir / "findings.md").read_text()
