"""Model 6 on every stride of the Schreiber & Moissenet (2019) cohort: 12 trials x right/left = 24 strides.

Command (one process, one fit at a time; 35-80 s on the shared 2 cores, depending on their load)::

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=src python benchmarks/stride_cohort.py \\
        [--data ../shared/data/cohort_schreiber_moissenet_2019] [--only 2014004_C4_02:right ...] [--json out.json] [--phase-order events]

Each stride goes through the cohort task runner, :func:`gaitladder.study.subject.run_stride_task` (the C3D read by
``gaitladder trial``'s reader, side right/left, mass and height from the file's SUBJECT group as in subjects.csv),
so a stride whose other foot is on no plate over the half stride is refused in one line, as in a cohort. Per
stride: IPOPT's status, iterations and solve time; worst joint angle RMS (deg); each foot's vertical GRF RMS
(% BW: the stance foot, the other foot); whether the fit is a success (:func:`gaitladder.fitting.stride.stride_checks`:
converged, GRF >= 0, flat foot's COP in the foot, joints within 5 deg RMS; the failed checks named); the two
stride findings (T: weight transfer in double support, H: the two humps) on the fit vs on the stride's own plates.
"""
from __future__ import annotations

import argparse
import csv
import json
import statistics
import sys
import time
from pathlib import Path

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "cohort_schreiber_moissenet_2019"


def strides(data: Path):
    with open(data / "subjects.csv", newline="") as fh:
        for row in csv.DictReader(fh):
            for side in ("right", "left"):
                yield row["trial"][:-4], side, float(row["mass_kg"]), float(row["height_m"])


def run_one(data: Path, trial: str, side: str, mass: float, height: float, phase_order: str | None = None) -> dict:
    from gaitladder.study.subject import one_line_reason
    from gaitladder.fitting.options import FitOptions
    from gaitladder.fitting.stride import StrideOptions
    from gaitladder.study.subject import SubjectSpec, run_stride_task
    spec = SubjectSpec(subject_id=f"{trial}_{side}", trial=str(data / f"{trial}.c3d"), mass_kg=mass,
                       height_m=height, options=FitOptions(), models=(6,), side=side, timing=None,
                       stride_options=None if phase_order is None else StrideOptions(phase_order=phase_order))
    t0 = time.perf_counter()
    try:
        fit, task = run_stride_task(spec)
    except Exception as exc:  # a refused stride: its one-line reason, as a cohort task records it
        return {"stride": spec.subject_id, "refused": one_line_reason(exc), "wall_s": time.perf_counter() - t0}
    tr = task.tracking
    joints = tr["joint_angle_rms_deg"]
    worst = max(joints, key=joints.get)
    return {"stride": spec.subject_id, "refused": None, "status": getattr(fit, "status", fit.message),
            "converged": bool(getattr(fit, "converged", fit.success)), "success": bool(fit.success),
            "message": fit.message, "failed_checks": list(getattr(fit, "failed_checks", ())),
            "checks": {c.name: c.value for c in getattr(fit, "checks", ())},
            "iterations": fit.iterations, "solve_s": fit.solve_time_s, "wall_s": time.perf_counter() - t0,
            "worst_joint": worst, "worst_joint_rms_deg": joints[worst], "joint_rms_deg": joints,
            "grf_y_stance_bw_pct": tr["grf_y_rms_bw_pct"]["stance_foot"],
            "grf_y_other_bw_pct": tr["grf_y_rms_bw_pct"]["swing_foot"],
            "grf_y_total_bw_pct": tr["grf_y_rms_bw_pct"]["total"],
            "half_stride_s": float(task.reference.duration_s),
            "switch_pct": [t / task.reference.duration_s * 50.0 for t in fit.switch_times_s],
            "findings_fit": [bool(f.reproduced) for f in task.findings],
            "findings_data": [bool(f.reproduced) for f in task.data_findings],
            "findings_fit_text": [f.measured for f in task.findings],
            "findings_data_text": [f.measured for f in task.data_findings]}


def yn(b) -> str:
    return "Y" if b else "n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DATA)
    ap.add_argument("--only", nargs="*", default=None, help="TRIAL:SIDE, e.g. 2014004_C4_02:right")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--phase-order", default=None, help="StrideOptions.phase_order (default: the cohort's default)")
    args = ap.parse_args(argv)
    rows = []
    print(f"{'stride':22s} {'status':28s} {'it':>4s} {'solve s':>7s} {'worst joint':>20s} {'GRFy st/oth %BW':>16s} "
          f"{'success (failed)':24s} T fit/data  H fit/data", flush=True)
    for trial, side, mass, height in strides(args.data):
        if args.only is not None and f"{trial}:{side}" not in args.only:
            continue
        r = run_one(args.data, trial, side, mass, height, args.phase_order)
        rows.append(r)
        if r["refused"]:
            print(f"{r['stride']:22s} refused: {r['refused']}", flush=True)
            continue
        ff, fd = r["findings_fit"], r["findings_data"]
        print(f"{r['stride']:22s} {r['status'][:28]:28s} {r['iterations']:4d} {r['solve_s']:7.1f} "
              f"{r['worst_joint_rms_deg']:6.2f} {r['worst_joint']:>13s} "
              f"{r['grf_y_stance_bw_pct']:7.2f}/{r['grf_y_other_bw_pct']:<7.2f} "
              f"{('yes' if r['success'] else 'NO ' + ','.join(r['failed_checks'])):24s} "
              f"{yn(ff[0])}/{yn(fd[0])}         {yn(ff[1])}/{yn(fd[1])}", flush=True)
    fitted = [r for r in rows if not r["refused"]]
    conv = [r for r in fitted if r["converged"]]
    ok = [r for r in fitted if r["success"]]
    print(f"\n{len(rows)} strides: {len(rows) - len(fitted)} refused, {len(conv)} converged, {len(ok)} a success")
    if ok:
        print(f"successes: median worst joint RMS {statistics.median(r['worst_joint_rms_deg'] for r in ok):.2f} deg, "
              f"median stance / other foot vertical GRF RMS "
              f"{statistics.median(r['grf_y_stance_bw_pct'] for r in ok):.2f} / "
              f"{statistics.median(r['grf_y_other_bw_pct'] for r in ok):.2f} % BW, "
              f"median IPOPT {statistics.median(r['iterations'] for r in ok):.0f} iterations, "
              f"{statistics.median(r['solve_s'] for r in ok):.1f} s")
        for i, name in enumerate(("weight transfer", "two humps")):
            print(f"{name}: holds on {sum(r['findings_fit'][i] for r in ok)} of {len(ok)} successful fits, "
                  f"on the data of those strides {sum(r['findings_data'][i] for r in ok)} of {len(ok)}, "
                  f"on the data of every fitted stride {sum(r['findings_data'][i] for r in fitted)} of {len(fitted)}")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1, default=float) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
