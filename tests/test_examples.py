"""The examples/ scripts run as a student would run them (python examples/NAME.py --out DIR) and do what they say."""
from __future__ import annotations

import json
import math
from pathlib import Path
import subprocess
import sys

import pytest

from gaitladder.reference.gait_table import load_gait_table

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SHARED_MARKERS = Path(__file__).resolve().parents[2] / "shared" / "data" / "winter2009_table_a1_markers.txt"
PNG = b"\x89PNG\r\n\x1a\n"


def run_example(name: str, out: Path, *extra: str) -> str:
    """Run ``examples/<name>.py --out out``; returns its stdout (fails the test on a non-zero exit)."""
    proc = subprocess.run([sys.executable, str(EXAMPLES / f"{name}.py"), "--out", str(out), *extra],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Traceback" not in proc.stderr
    return proc.stdout


def test_user_pendulum_period_matches_analytic(tmp_path):
    stdout = run_example("user_pendulum", tmp_path)
    rows = json.loads((tmp_path / "pendulum.json").read_text())
    assert [r["release_deg"] for r in rows] == [2.0, 30.0, 90.0]
    for r in rows:
        # The simulated period against the exact (elliptic-integral) one, at every amplitude.
        assert abs(r["relative_error"]) < 1e-6, r
        assert r["energy_drift_j"] < 1e-6 * 2.0 * 9.81 * 1.0
    # Large swings are slower than the small-angle formula says; at 2 deg it is within 0.01 %.
    assert rows[0]["simulated_period_s"] == pytest.approx(rows[0]["small_angle_period_s"], rel=1e-4)
    assert rows[2]["simulated_period_s"] > 1.15 * rows[2]["small_angle_period_s"]
    assert "wrote" in stdout


def test_heel_rise_and_grf(tmp_path):
    stdout = run_example("heel_rise_and_grf", tmp_path)
    s = json.loads((tmp_path / "heel_rise_grf.json").read_text())
    assert set(s) == {"Winter (1991)", "with heel rise", "foot held flat"}
    hr, flat = s["with heel rise"], s["foot held flat"]
    # Heel rise is what makes the late vertical force and the push-off: the flat foot has less of both.
    assert hr["late_vertical_max_bw_pct"] > flat["late_vertical_max_bw_pct"] + 5.0
    assert hr["grf_x_max_bw_pct"] > flat["grf_x_max_bw_pct"]
    assert hr["second_peak_bw_pct"] is not None
    assert (tmp_path / "heel_rise_grf.png").read_bytes()[:8] == PNG
    assert "heel rise at t =" in stdout


def test_remove_the_knee(tmp_path):
    stdout = run_example("remove_the_knee", tmp_path)
    s = json.loads((tmp_path / "knee_comparison.json").read_text())
    assert set(s) == {"model5", "model5_no_stance_knee"}
    full, kneeless = s["model5"], s["model5_no_stance_knee"]
    assert full["success"] and kneeless["success"]
    assert "stance_leg" in kneeless["angle_rms_deg"] and "stance_shank" not in kneeless["angle_rms_deg"]
    assert set(full["angle_rms_deg"]) - set(kneeless["angle_rms_deg"]) == {"stance_shank", "stance_thigh"}
    assert all(math.isfinite(v) for v in kneeless["angle_rms_deg"].values())
    assert (tmp_path / "knee_comparison.png").read_bytes()[:8] == PNG
    assert "total mass 80.000 kg (full model 80.000 kg)" in stdout


def test_own_subject_without_markers_exits_cleanly(tmp_path):
    stdout = run_example("own_subject_from_markers", tmp_path / "o", "--markers", str(tmp_path / "none.txt"))
    assert "Nothing to do" in stdout and not (tmp_path / "o").exists()


@pytest.mark.skipif(not SHARED_MARKERS.is_file(), reason="../shared/data marker table absent")
def test_own_subject_from_markers(tmp_path):
    stdout = run_example("own_subject_from_markers", tmp_path)
    table = load_gait_table(tmp_path / "reference.csv")
    assert table.stride_time_s == pytest.approx(0.9865, abs=2e-3)
    summary = json.loads((tmp_path / "fit_model3" / "fit.json").read_text())
    assert summary["mass_kg"] == 56.7 and summary["height_m"] == 1.73 and summary["success"]
    assert summary["timing"] == "natural" and summary["duration_s"] == pytest.approx(0.4 * table.stride_time_s)
    # The subject's stride is close to Winter's mean curves (a correlation for each joint is printed).
    corr = [float(ln.split("correlation")[1].split(",")[0]) for ln in stdout.splitlines() if "correlation" in ln]
    assert len(corr) == 3 and min(corr) > 0.9
