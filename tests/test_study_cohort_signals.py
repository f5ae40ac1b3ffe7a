"""Stopping a cohort: a signal ends it within seconds, in one line, exit 130/143, with no process left behind.

Each case starts a real 2-worker LocalCluster on a cohort far longer than the test (400 Model 1-2 tasks) and
signals it: the whole process group (as Ctrl-C at a terminal does) or only the command.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest

pytest.importorskip("distributed")

SRC = Path(__file__).resolve().parents[1] / "src"
WINTER = (SRC / "gaitladder" / "data" / "winter1991_natural_cadence.csv").read_text()


def _alive(pgid: int) -> list[str]:
    """Processes of the group that still run (zombies waiting for init to reap them do not count)."""
    out = subprocess.run(["ps", "-o", "stat=", "-g", str(pgid)], capture_output=True, text=True).stdout.split()
    return [s for s in out if not s.startswith("Z")]


@pytest.mark.parametrize("when, target, sig, code", [
    ("running", "group", signal.SIGINT, 130),
    ("running", "command", signal.SIGTERM, 143),
    ("starting", "group", signal.SIGINT, 130),
])
def test_a_signal_stops_a_cohort_at_once_in_one_line(tmp_path, when, target, sig, code):
    (tmp_path / "t.csv").write_text("# mass_kg = 70\n# height_m = 1.7\n" + WINTER)
    (tmp_path / "m.csv").write_text("subject_id,trial\n" + "".join(f"s{i:03d},t.csv\n" for i in range(200)))
    out = tmp_path / "out"
    p = subprocess.Popen([sys.executable, "-m", "gaitladder", "cohort", tmp_path / "m.csv", "--out", out,
                          "--workers", "2", "--models", "1,2", "--starts", "1", "--timing", "paper", "--quiet",
                          "--no-figures"], env=dict(os.environ, PYTHONPATH=str(SRC)), stderr=subprocess.PIPE,
                         text=True, start_new_session=True)
    try:
        t_end = time.monotonic() + 120
        if when == "running":  # cohort.json: the cluster is up and the tasks are submitted
            while not (out / "cohort.json").is_file() and p.poll() is None and time.monotonic() < t_end:
                time.sleep(0.1)
            time.sleep(1.0)
        else:  # while the workers start
            time.sleep(2.0)
        assert p.poll() is None
        t0 = time.monotonic()
        os.killpg(p.pid, sig) if target == "group" else p.send_signal(sig)
        err = p.communicate(timeout=60)[1]
        took = time.monotonic() - t0
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.communicate()
    print(f"{when}, {sig.name} to the {target}: exit {p.returncode} after {took:.2f} s: {err.strip()}")
    assert p.returncode == code and took < 5.0, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"gaitladder: stopped by {sig.name}; "), err
    time.sleep(0.5)
    assert _alive(p.pid) == []
    if when == "running":
        assert "--resume" in lines[0]
        json.loads((out / "cohort.json").read_text())  # whole, as the last finished task left it
        assert not [f for f in out.rglob("*") if ".tmp" in f.name]
