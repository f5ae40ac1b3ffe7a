"""Cohort throughput on Dask: 8 synthetic subjects x Models 1-5 on 1 and 2 single-threaded worker processes.

Usage: python benchmarks/cohort.py [--runs 2] [--starts 2] [--subjects 8] [--threads]

Prints, per worker count, the median wall time over the runs (the cluster's
start-up excluded, printed separately), the speed-up of 2 workers over 1
(target >= 1.7x on 2 cores), the per-task overhead -- scheduling, transfer
and writing, as % of the fit time (target <= 5 %) -- and the memory of each
worker. ``--threads`` also runs one worker process with 2 threads, the
alternative the engine rejects (for safety and reproducibility, see
``gaitladder.study.engine``), and a probe of two IPOPT solves from two threads.
With threads, a task's CPU time counts the whole process, so only the wall time
of that row compares.

Overhead: with one worker the tasks run back to back, so
``wall - sum(task times)`` is what the engine adds (submitting, pickling the
spec and the result, the client writing the fit directory and cohort.json);
the write time is also measured directly. With two workers the same sum is
taken over ``2 * wall`` and includes the idle tail at the end.
"""
import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _machine import machine_lines  # noqa: E402

from gaitladder.fitting import FitOptions  # noqa: E402
from gaitladder.study.cohort import run_cohort_dir  # noqa: E402
from gaitladder.study.engine import dask_executor  # noqa: E402
from gaitladder.study.manifest import read_manifest  # noqa: E402

WINTER = (Path(__file__).resolve().parents[1] / "src" / "gaitladder" / "data" /
          "winter1991_natural_cadence.csv").read_text()


def make_cohort(folder: Path, n: int) -> Path:
    """``n`` subjects spread over 55-95 kg and 1.55-1.95 m, as gait-table CSVs and a manifest."""
    rows = ["subject_id,trial"]
    for i in range(n):
        f = i / max(n - 1, 1)
        mass, height = 55.0 + 40.0 * f, 1.55 + 0.40 * f
        (folder / f"s{i + 1:02d}.csv").write_text(f"# mass_kg = {mass:.1f}\n# height_m = {height:.3f}\n" + WINTER)
        rows.append(f"s{i + 1:02d},s{i + 1:02d}.csv")
    (folder / "manifest.csv").write_text("\n".join(rows) + "\n")
    return folder / "manifest.csv"


def rss_mb():
    import psutil
    return psutil.Process().memory_info().rss / 1e6


def one_run(specs, workers: int, threads: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        with dask_executor(workers=workers, threads_per_worker=threads) as ex:
            ex.client.wait_for_workers(workers)
            start = time.perf_counter() - t0
            outcome = run_cohort_dir(specs, Path(tmp) / "out", ex)
            mem = sorted(ex.client.run(rss_mb).values())
        results = [m for s in outcome.subjects for m in s.models]
        import json
        state = json.loads((Path(tmp) / "out" / "cohort.json").read_text())
    task = sum(r.wall_time_s for r in results)
    cpu = sum(r.cpu_time_s for r in results)
    fit_s = sum(r.fit.wall_time_s + (r.unregularised.wall_time_s if r.unregularised else 0.0)
                for r in results if r.ok)
    write = sum(t["write_time_s"] for t in state["tasks"].values())
    return {"start_s": start, "wall_s": outcome.wall_time_s, "task_s": task, "cpu_s": cpu, "fit_s": fit_s,
            "write_s": write, "load": os.getloadavg()[0],
            "failed": len(outcome.failed), "mem_mb": mem, "n": len(results)}


THREAD_PROBE = """
import sys, time, threading, casadi as ca, numpy as np
N, shared = 3000, sys.argv[1] == "shared"
def make():
    x = ca.MX.sym("x", N)
    f = ca.sumsqr(1 - x[:-1]) + 100 * ca.sumsqr(x[1:] - x[:-1] ** 2)
    return ca.nlpsol("s", "ipopt", {"x": x, "f": f},
                     {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-12})
S = [make()] * 2 if shared else [make(), make()]
solve = lambda i: S[i](x0=np.full(N, -1.0))
solve(0); solve(1)
def timed(fn):
    w, c = time.perf_counter(), time.process_time(); fn(); return time.perf_counter() - w, time.process_time() - c
def both():
    ts = [threading.Thread(target=solve, args=(i,)) for i in range(2)]
    [t.start() for t in ts]; [t.join() for t in ts]
ws, cs = timed(lambda: (solve(0), solve(1)))
wt, ct = timed(both)
print(f"serial {ws:.2f} s wall, CPU/wall {cs / ws:.2f}; 2 threads {wt:.2f} s wall, CPU/wall {ct / wt:.2f}")
"""


def thread_probe():
    """Two IPOPT solves (3000-variable Rosenbrock) from two threads of one process, each in a fresh interpreter."""
    import subprocess
    for mode, what in (("own", "each thread its own solver"), ("shared", "both threads one solver object")):
        p = subprocess.run([sys.executable, "-c", THREAD_PROBE, mode], capture_output=True, text=True,
                           env=dict(os.environ, OMP_NUM_THREADS="1"), timeout=600)
        said = p.stdout.strip() if p.returncode == 0 else f"crashed (exit code {p.returncode})"
        print(f"  threads, {what}: {said}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=2)
    ap.add_argument("--starts", type=int, default=2)
    ap.add_argument("--subjects", type=int, default=8)
    ap.add_argument("--threads", action="store_true", help="also 1 worker x 2 threads")
    args = ap.parse_args()
    for line in machine_lines():
        print(line)
    with tempfile.TemporaryDirectory() as tmp:
        manifest = make_cohort(Path(tmp), args.subjects)
        specs = read_manifest(manifest, options=FitOptions(seed=0, starts=args.starts), models=(1, 2, 3, 4, 5),
                              timing="paper")
        configs = [(1, 1), (2, 1)] + ([(1, 2)] if args.threads else [])
        runs = {c: [] for c in configs}
        for i in range(args.runs):
            for c in configs:
                r = one_run(specs, *c)
                runs[c].append(r)
                print(f"run {i + 1}, {c[0]} worker(s) x {c[1]} thread(s): wall {r['wall_s']:.1f} s (cluster start "
                      f"{r['start_s']:.1f} s), {r['n']} tasks, task time {r['task_s']:.1f} s, fit time "
                      f"{r['fit_s']:.1f} s, task CPU {r['cpu_s']:.1f} s, writing {r['write_s']:.2f} s, failed "
                      f"{r['failed']}, load {r['load']:.1f}, worker RSS "
                      + ", ".join(f"{m:.0f}" for m in r["mem_mb"]) + " MB", flush=True)
    med = {c: {k: statistics.median(r[k] for r in rs) for k in ("wall_s", "task_s", "cpu_s", "fit_s", "write_s")}
           for c, rs in runs.items()}
    one, two = med[(1, 1)], med[(2, 1)]
    print(f"\n{args.subjects} subjects x Models 1-5, {args.starts} starts, median of {args.runs} run(s):")
    print(f"  1 worker: {one['wall_s']:.1f} s; 2 workers: {two['wall_s']:.1f} s; speed-up "
          f"{one['wall_s'] / two['wall_s']:.2f}x (target >= 1.7x on 2 cores)")
    over1 = (one["wall_s"] - one["task_s"]) / one["fit_s"] * 100
    over2 = (2 * two["wall_s"] - two["task_s"]) / two["fit_s"] * 100
    print(f"  per-task overhead (scheduling, transfer, writing) with 1 worker: {over1:.1f} % of the fit time "
          f"(target <= 5 %); writing alone {one['write_s'] / one['fit_s'] * 100:.1f} %; in-task, outside the fit "
          f"(reading the trial, building the model and reference): "
          f"{(one['task_s'] - one['fit_s']) / one['fit_s'] * 100:.1f} %")
    print(f"  2 workers: idle + overhead {over2:.1f} % of the fit time (includes the tail where one worker waits)")
    print(f"  CPU time / wall time inside the tasks: 1 worker {one['cpu_s'] / one['task_s']:.2f}, 2 workers "
          f"{two['cpu_s'] / two['task_s']:.2f} (below 1: the cores are shared with other processes, so the "
          f"speed-up above understates the engine)")
    print(f"  task CPU time summed over the cohort: 1 worker {one['cpu_s']:.1f} s, 2 workers {two['cpu_s']:.1f} s "
          f"(each worker derives each model structure once)")
    mems = [m for r in runs[(2, 1)] for m in r["mem_mb"]]
    print(f"  memory per worker (RSS after the run): {min(mems):.0f}-{max(mems):.0f} MB")
    if args.threads:
        thread_probe()
    if (1, 2) in med:
        th = med[(1, 2)]
        print(f"  1 worker x 2 threads: {th['wall_s']:.1f} s, task CPU / task wall {th['cpu_s'] / th['task_s']:.2f} "
              f"({one['wall_s'] / th['wall_s']:.2f}x over 1 thread, vs {one['wall_s'] / two['wall_s']:.2f}x "
              f"for 2 processes)")


if __name__ == "__main__":
    main()
