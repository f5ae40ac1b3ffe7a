"""Benchmark: how Models 1-5 track the shared cohort's real strides, and how many fits are a success.

The shared people: Schreiber & Moissenet (2019, Sci Data 6, 111; CC BY 4.0) -- six adults at comfortable and
fast speed (``../shared/data/cohort_schreiber_moissenet_2019``) and the slow 0.39 m/s trial
(``../shared/data/trials``), both legs: 26 strides. Each stride is read by ``gaitladder trial`` and fitted by
every model at its own timing with the defaults (16 starts, seed 0). Prints per model: the strides whose every
tracked segment (all but the stance foot) is within 2 deg RMS, the successes, the median worst tracked segment,
the median moment RMS against the subject's own inverse dynamics, and which strides fail and why; then the
slow trial's fit time over the median comfortable-speed fit time (Models 2-5, target <= 3x).

``--src DIR`` fits with another checkout's package (e.g. an older commit checked out beside) for a before/after
in the same run. Run: ``python benchmarks/cohort_fidelity.py [--workers 2] [--models 1,2,3,4,5] [--src DIR]``.
"""
from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
import json
import os
from pathlib import Path
import statistics
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine_lines  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"
SLOW = "schreiber_moissenet_2014001_C1_01"


def trials() -> list:
    cohort = sorted((SHARED / "cohort_schreiber_moissenet_2019").glob("*.c3d"))
    return cohort + [SHARED / "trials" / f"{SLOW}.c3d"]


def fit_one(job: tuple) -> dict:
    """One (stride CSV, model) fit's figures (run in a worker process)."""
    csv, n = job
    from gaitladder import FitOptions, build_model, fit, model_reference
    from gaitladder.reference.gait_table import load_gait_table
    table = load_gait_table(str(csv))
    model = build_model(n, mass_kg=table.header.mass_kg, height_m=table.header.height_m)
    ref = model_reference(model, table=table, timing="natural")
    t0 = time.perf_counter()
    r = fit(model, ref, options=FitOptions(seed=0))
    wall = time.perf_counter() - t0
    foot = model.foot_contact.segment if model.foot_contact else None
    worst = max(v for s, v in r.angle_rms_deg.items() if s != foot)
    moments = list(r.moment_rms_nm.values())
    return {"stride": Path(csv).stem, "model": n, "window_s": ref.duration_s, "success": bool(r.success),
            "failed": list(getattr(r, "failed_checks", ())), "worst_deg": worst,
            "moment_rms_nm": sum(moments) / len(moments), "wall_s": wall}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--models", default="1,2,3,4,5")
    ap.add_argument("--src", help="fit with this checkout's src/ instead of this one's")
    ap.add_argument("--json", help="also write every row to this JSON file")
    args = ap.parse_args()
    src = Path(args.src).resolve() / "src" if args.src else ROOT / "src"
    os.environ["PYTHONPATH"] = str(src) + os.pathsep + os.environ.get("PYTHONPATH", "")
    sys.path.insert(0, str(src))
    models = [int(m) for m in args.models.split(",")]
    for line in machine_lines():
        print(line)
    with tempfile.TemporaryDirectory() as tmp:
        jobs = []
        for c3d in trials():
            for side in ("right", "left"):
                csv = Path(tmp) / f"{c3d.stem}_{side}.csv"
                p = subprocess.run([sys.executable, "-m", "gaitladder", "trial", str(c3d), "--side", side, "--out",
                                    str(csv), "--quiet"], capture_output=True, text=True)
                if p.returncode:
                    print(f"{c3d.name} {side}: trial failed: {p.stderr.strip().splitlines()[-1:]}")
                    continue
                jobs += [(csv, n) for n in models]
        t0 = time.perf_counter()
        with ProcessPoolExecutor(args.workers) as ex:
            rows = list(ex.map(fit_one, jobs))
        wall = time.perf_counter() - t0
    print(f"{len(jobs)} fits on {args.workers} worker(s): {wall:.0f} s wall")
    for n in models:
        mine = [r for r in rows if r["model"] == n]
        within = sum(r["worst_deg"] <= 2.0 for r in mine)
        print(f"Model {n}: {len(mine)} strides; within 2 deg {within} ({100 * within / len(mine):.0f} %); success "
              f"{sum(r['success'] for r in mine)}; median worst tracked {statistics.median(r['worst_deg'] for r in mine):.2f}"
              f" deg; median moment RMS {statistics.median(r['moment_rms_nm'] for r in mine):.2f} N*m")
        for r in mine:
            if not r["success"] or r["worst_deg"] > 2.0:
                print(f"    {r['stride']}: worst {r['worst_deg']:.2f} deg, "
                      + ("success" if r["success"] else f"failed {', '.join(r['failed']) or 'not converged'}"))
    for n in [m for m in models if m >= 2]:
        comfortable = [r["wall_s"] for r in rows if r["model"] == n and "_C4_" in r["stride"]]
        slow = [r["wall_s"] for r in rows if r["model"] == n and r["stride"].startswith(SLOW)]
        if comfortable and slow:
            print(f"Model {n}: slow-trial fit {statistics.median(slow):.2f} s = "
                  f"{statistics.median(slow) / statistics.median(comfortable):.2f}x the median comfortable fit")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
