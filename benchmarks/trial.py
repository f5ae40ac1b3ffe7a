"""Benchmark: wall time of ``gaitladder trial`` on a real C3D (a fresh process each run, so imports count).

Target: <= 2 s median. Runs the command ``--repeats`` times on each of the two trials in
``../shared/data/trials/`` (or ``GAITLADDER_TRIALS``) and prints the median and the range.

Run: ``python benchmarks/trial.py [--repeats 7]``.
"""
from __future__ import annotations

import argparse
import os
import resource
from pathlib import Path
import statistics
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine_lines  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TRIALS = Path(os.environ.get("GAITLADDER_TRIALS") or ROOT.parent / "shared" / "data" / "trials")
CASES = {"schreiber_moissenet_2014001_C1_01.c3d": [], "s2mlab_normal01_out.c3d": ["--height", "1.75"]}
# The sub-command registers on import; until cli/main.py imports it, import it here first.
RUNNER = "import sys, gaitladder.cli.trial; from gaitladder.cli.main import main; sys.exit(main(sys.argv[1:]))"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))
    for line in machine_lines():
        print(line)
    with tempfile.TemporaryDirectory() as tmp:
        for name, extra in CASES.items():
            argv = [sys.executable, "-c", RUNNER, "trial", str(TRIALS / name), *extra, "--out", str(Path(tmp) / "t.csv")]
            times, cpu = [], []
            for _ in range(args.repeats):
                before = resource.getrusage(resource.RUSAGE_CHILDREN)
                t0 = time.perf_counter()
                subprocess.run(argv, env=env, check=True, capture_output=True)
                times.append(time.perf_counter() - t0)
                after = resource.getrusage(resource.RUSAGE_CHILDREN)
                cpu.append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
            # CPU time beside wall time: on a shared machine the wall time includes waiting for a CPU.
            print(f"gaitladder trial {name}: median {statistics.median(times):.2f} s wall "
                  f"(min {min(times):.2f}, max {max(times):.2f}), median {statistics.median(cpu):.2f} s CPU, "
                  f"{args.repeats} runs; target <= 2 s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
