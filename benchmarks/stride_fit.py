"""Benchmark: Model 6's half-stride tracking fit of Winter's stride (target <= 20 s), with its tracking figures.

Prints, per run, the wall time of the whole fit (NLP construction + IPOPT) and of the IPOPT solve alone,
then the medians, the iteration count, the switch times and the RMS figures (at the collocation points).

Run: ``python benchmarks/stride_fit.py [--repeats 3]``.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

sys.path.insert(0, str(Path(__file__).parent))
from _machine import machine_lines  # noqa: E402

from gaitladder.fitting.stride import StrideOptions, fit_stride  # noqa: E402
from gaitladder.model import build_model  # noqa: E402
from gaitladder.reference.gait_table import model_reference  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    for line in machine_lines():
        print(line)
    model = build_model(6, mass_kg=80.0, height_m=1.8)
    ref = model_reference(model, timing="natural")
    totals, solves = [], []
    for k in range(args.repeats):
        t0 = time.perf_counter()
        fit = fit_stride(model, ref, options=StrideOptions())
        totals.append(time.perf_counter() - t0)
        solves.append(fit.solve_time_s)
        print(f"run {k + 1}: fit {totals[-1]:.2f} s (IPOPT {fit.solve_time_s:.2f} s, {fit.iterations} iterations, "
              f"{fit.message})")
    print(f"Model 6 tracking fit: median {statistics.median(totals):.2f} s (IPOPT {statistics.median(solves):.2f} s) "
          "-- target <= 20 s")
    bw = model.total_mass_kg * model.gravity_mps2
    ang = ref.at(fit.t_s)[0]
    rms = np.sqrt(np.mean(np.degrees(fit.angles_rad - ang) ** 2, axis=0))
    print("segment angle RMS (deg): " + ", ".join(f"{s} {v:.2f}" for s, v in zip(model.segment_names, rms)))
    names = model.segment_names
    err = np.degrees(fit.angles_rad - ang)
    print("joint angle RMS (deg): " + ", ".join(
        f"{sg.joint} {np.sqrt(np.mean((err[:, names.index(sg.name)] - err[:, names.index(sg.parent)]) ** 2)):.2f}"
        for sg in model.segments if sg.actuated))
    total = sum(f for f in fit.foot_grf_n.values()) / bw * 100.0
    rt = CubicSpline(ref.t_s, ref.grf_bw_pct, axis=0)(fit.t_s)
    print(f"total vertical GRF RMS {np.sqrt(np.mean((total[:, 1] - rt[:, 1]) ** 2)):.2f} % BW")
    for foot, f in fit.foot_grf_n.items():
        rf = CubicSpline(ref.t_s, ref.foot_grf_bw_pct[foot], axis=0)(fit.t_s)
        print(f"{foot} vertical GRF RMS {np.sqrt(np.mean((f[:, 1] / bw * 100.0 - rf[:, 1]) ** 2)):.2f} % BW")
    print("switch times (s): " + ", ".join(f"{t:.4f}" for t in fit.switch_times_s))


if __name__ == "__main__":
    main()
