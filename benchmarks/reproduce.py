"""Wall time of `gaitladder reproduce` (the main job) and of each model's fit.

Usage: python benchmarks/reproduce.py [--runs 3] [--starts 4] [--reference TRIAL.csv [--timing paper]]

With ``--reference`` it times ``reproduce --reference TRIAL.csv`` on a subject's gait
trial (made by ``gaitladder trial``; target <= 15 s), at the trial's default timing
(natural) unless ``--timing`` is given.

Each run is a fresh process of the command line, as a user would run it (the
derivation cache in ~/.cache/gaitladder is warm after the first run; the first
run's time is printed separately). Prints the median over the runs.
"""
import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _machine import machine_lines  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--starts", type=int, default=None, help="default: the command's own default")
    ap.add_argument("--reference", help="a gait trial CSV (gaitladder trial) instead of Winter's table")
    ap.add_argument("--timing", choices=("paper", "natural"), help="default: the reference's own default")
    args = ap.parse_args()
    for line in machine_lines():
        print(line)
    walls, fits = [], []
    for i in range(args.runs):
        with tempfile.TemporaryDirectory() as tmp:
            cmd = [sys.executable, "-m", "gaitladder.cli.main", "--quiet", "reproduce", "--out", f"{tmp}/results"]
            if args.starts:
                cmd += ["--starts", str(args.starts)]
            if args.reference:
                cmd += ["--reference", str(Path(args.reference).resolve())]
            if args.timing:
                cmd += ["--timing", args.timing]
            t0 = time.perf_counter()
            # A subject's fit that does not converge exits 3 but still writes its results (beside): time it anyway.
            done = subprocess.run(cmd, stdout=subprocess.DEVNULL)
            if done.returncode not in (0, 3):
                raise SystemExit(f"reproduce failed with exit code {done.returncode}")
            if done.returncode == 3:
                print(f"run {i + 1}: not every fit converged (exit 3)")
            walls.append(time.perf_counter() - t0)
            written = sorted(Path(tmp).glob("results*"))[-1]
            summary = json.loads((written / "reproduce.json").read_text())
            fits.append(summary["fit_wall_time_s"])
            print(f"run {i + 1}: {walls[-1]:.1f} s (starts {summary['starts']}); per model: "
                  + ", ".join(f"M{k} {v:.1f} s" for k, v in summary["fit_wall_time_s"].items()))
    print(f"median reproduce wall time over {args.runs} runs: {statistics.median(walls):.1f} s "
          f"(min {min(walls):.1f}, max {max(walls):.1f}); target <= {15 if args.reference else 30} s"
          + (f" (reference {args.reference})" if args.reference else ""))
    for k in fits[0]:
        print(f"  model {k} fit: median {statistics.median(f[k] for f in fits):.2f} s")


if __name__ == "__main__":
    main()
