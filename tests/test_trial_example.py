"""examples/lab_trial.py runs as a student would run it and writes a trial that loads as a gait table."""
from __future__ import annotations

import os
from pathlib import Path
import subprocess
import sys

from gaitladder.reference.gait_table import load_gait_table

from test_trial_helpers import SCHREIBER, need

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "lab_trial.py"


def test_lab_trial_example(tmp_path):
    need(SCHREIBER)
    env = dict(os.environ, GAITLADDER_TRIALS=str(SCHREIBER.parent))
    proc = subprocess.run([sys.executable, str(EXAMPLE), "--out", str(tmp_path)], capture_output=True, text=True,
                          timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    print(proc.stdout)
    assert "correlation" in proc.stdout and "mass: 67.00 kg" in proc.stdout
    assert load_gait_table(tmp_path / "trial.csv").stride_time_s > 2.0  # the slow (C1) walk
    assert (tmp_path / "trial.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # knee and hip shapes are gait's: strongly correlated with Winter's even at 0.4 m/s
    corr = {line.split(":")[0]: float(line.rsplit(" ", 1)[1]) for line in proc.stdout.splitlines()
            if "correlation" in line}
    assert corr["hip_flexion_deg"] > 0.9 and corr["knee_flexion_deg"] > 0.8
