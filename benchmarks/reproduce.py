"""Wall time of `gaitladder reproduce` (the main job), two processes (the default) against one, and of each model's fit.

Usage: python benchmarks/reproduce.py [--runs 5] [--starts 16] [--serial/--no-serial]
                                     [--reference TRIAL.csv [--timing paper|natural]] [--baseline SRC]

With ``--reference`` it times ``reproduce --reference TRIAL.csv`` on a subject's gait
trial (made by ``gaitladder trial``; target <= 15 s), at the trial's default timing
(natural) unless ``--timing`` is given.

Each run is a fresh process of the command line, as a user would run it (the
derivation cache in ~/.cache/gaitladder is warm after a first, untimed run).
The default runs fit the last model and draw Figure 3 in a forked worker
(:mod:`gaitladder.study.workers`); the serial runs (``GAITLADDER_WORKERS=1``)
alternate with them, so the ratio is measured under the same load. Prints the
medians over the runs; target <= 6 s.

With ``--baseline SRC`` (another checkout's ``src`` directory, e.g. the main branch's) each
default run is paired with one of the same command importing gaitladder from SRC, alternating,
and the median of the per-pair ratios is printed with the per-model fit times and costs of
both: a before/after comparison under the same load.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _machine import machine_lines  # noqa: E402


def one_run(tmp, starts, *, serial: bool, reference=None, timing=None, src=None):
    cmd = [sys.executable, "-m", "gaitladder.cli.main", "--quiet", "reproduce", "--out", f"{tmp}/results"]
    if starts:
        cmd += ["--starts", str(starts)]
    if reference:
        cmd += ["--reference", str(Path(reference).resolve())]
    if timing:
        cmd += ["--timing", timing]
    env = {**os.environ, **({"GAITLADDER_WORKERS": "1"} if serial else {}),
           **({"PYTHONPATH": str(Path(src).resolve())} if src else {})}
    t0 = time.perf_counter()
    # A subject's fit that does not converge exits 3 but still writes its results (beside): time it anyway.
    done = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    wall = time.perf_counter() - t0
    if done.returncode not in (0, 3):
        raise SystemExit(f"reproduce failed with exit code {done.returncode}")
    if done.returncode == 3:
        print("  (not every fit converged: exit 3)")
    written = sorted(Path(tmp).glob("results*"))[-1]
    summary = json.loads((written / "reproduce.json").read_text())
    # Each fit's cost and re-simulation deviation (its fit.json), for a comparison with a baseline.
    summary["fit_cost"] = {}
    for k in summary["fit_wall_time_s"]:
        fit_json = written / f"model{k}" / "fit.json"
        if fit_json.is_file():
            own = json.loads(fit_json.read_text())
            summary["fit_cost"][k] = (own["cost"], own["resim_max_deviation_deg"])
    return wall, summary


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--starts", type=int, default=None, help="default: the command's own default")
    ap.add_argument("--serial", action=argparse.BooleanOptionalAction, default=True,
                    help="also time one-process runs, alternating with the default ones (default: yes)")
    ap.add_argument("--reference", help="a gait trial CSV (gaitladder trial) instead of Winter's table")
    ap.add_argument("--timing", choices=("paper", "natural"), help="default: the reference's own default")
    ap.add_argument("--baseline", help="another checkout's src directory: alternate runs with it and compare")
    args = ap.parse_args()
    for line in machine_lines():
        print(line)
    with tempfile.TemporaryDirectory() as tmp:
        one_run(tmp, args.starts, serial=False, reference=args.reference, timing=args.timing)  # warms the disk caches; not counted
        if args.baseline:
            one_run(tmp, args.starts, serial=False, reference=args.reference, timing=args.timing, src=args.baseline)
    walls, serial_walls, fits, base_walls, base_summaries, summaries = [], [], [], [], [], []
    for i in range(args.runs):
        if args.baseline:
            with tempfile.TemporaryDirectory() as tmp:
                wall, summary = one_run(tmp, args.starts, serial=False, reference=args.reference,
                                        timing=args.timing, src=args.baseline)
            base_walls.append(wall)
            base_summaries.append(summary)
            print(f"run {i + 1} baseline     : {wall:.2f} s; per model: "
                  + ", ".join(f"M{k} {v:.2f} s" for k, v in summary["fit_wall_time_s"].items()))
        for serial in ((False, True) if args.serial else (False,)):
            with tempfile.TemporaryDirectory() as tmp:
                wall, summary = one_run(tmp, args.starts, serial=serial, reference=args.reference,
                                        timing=args.timing)
            (serial_walls if serial else walls).append(wall)
            if not serial:
                fits.append(summary["fit_wall_time_s"])
                summaries.append(summary)
            print(f"run {i + 1} {'one process ' if serial else 'two processes'}: {wall:.2f} s "
                  f"(starts {summary['starts']}); per model: "
                  + ", ".join(f"M{k} {v:.2f} s" for k, v in summary["fit_wall_time_s"].items()))
    print(f"median reproduce wall time over {args.runs} runs: {statistics.median(walls):.2f} s "
          f"(min {min(walls):.2f}, max {max(walls):.2f}); target <= {15 if args.reference else 6} s"
          + (f" (reference {args.reference})" if args.reference else ""))
    if serial_walls:
        ratios = [s / p for s, p in zip(serial_walls, walls)]
        print(f"one process: median {statistics.median(serial_walls):.2f} s; one process / two processes, "
              f"same run pair: median {statistics.median(ratios):.2f}x")
    for k in fits[0]:
        print(f"  model {k} fit (two processes): median {statistics.median(f[k] for f in fits):.2f} s")
    if base_walls:
        ratios = [w / b for w, b in zip(walls, base_walls)]
        print(f"baseline ({args.baseline}): median {statistics.median(base_walls):.2f} s (min {min(base_walls):.2f}, "
              f"max {max(base_walls):.2f}); this / baseline, same run pair: median {statistics.median(ratios):.2f}x")
        for k in fits[0]:
            b = statistics.median(s["fit_wall_time_s"][k] for s in base_summaries)
            (c, d), (bc, bd) = (x["fit_cost"].get(k, (float("nan"),) * 2) for x in (summaries[-1], base_summaries[-1]))
            print(f"  model {k} fit: median {statistics.median(f[k] for f in fits):.2f} s, baseline {b:.2f} s; cost "
                  f"{c:.8g}, baseline {bc:.8g}; re-simulation {d:.3g} deg, baseline {bd:.3g} deg")


if __name__ == "__main__":
    main()
