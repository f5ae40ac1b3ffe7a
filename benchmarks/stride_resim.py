"""Re-simulation of Model 6's half-stride fit: the simulator, open loop under the fit's moments, against the fit.

For the default mesh and the refined one (:data:`gaitladder.fitting.stride.REFINED_INTERVALS`, solved by
:func:`~gaitladder.fitting.stride.refine_stride` from the default optimum) prints the largest angle deviation from
the fit at its points (a) following the model's events from the start, up to each switch and to the end, with the
event times against the fit's switches, (b) per phase, each started from the fit's state at its start (phase held).
Then the open-loop growth over each phase: the largest singular value of the finite-difference state-transition map
(consistent initial state perturbations of 1e-7 -> final angles, rad/rad and rad/(rad/s) mixed), beside the
linearised bound (:func:`~gaitladder.fitting.stride.open_loop_growth_rates`: the largest real eigenvalue of the
open-loop dynamics at each point, and exp of its integral over the phase).

Run: ``python benchmarks/stride_resim.py``.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _machine import machine_lines  # noqa: E402

from gaitladder.dynamics.lagrange import derive  # noqa: E402
from gaitladder.fitting.stride import (REFINED_INTERVALS, StrideOptions, fit_stride,  # noqa: E402
                                       open_loop_growth_rates, refine_stride, stride_schedule)
from gaitladder.model import build_model  # noqa: E402
from gaitladder.reference.gait_table import model_reference  # noqa: E402
from gaitladder.simulation import InitialState, simulate  # noqa: E402
from gaitladder.simulation.state import consistent_state  # noqa: E402


def _run(fit, i0, until_s, *, phase=None, q=None, qd=None):
    t0 = fit.t_s[i0]
    eq = derive(fit.model, phase or fit.model.phases[0].name)
    q = fit.q[i0] if q is None else q
    qd = fit.qd[i0] if qd is None else qd
    init = InitialState(angles_rad=dict(zip(eq.coordinates, q)), velocities_rps=dict(zip(eq.coordinates, qd)))
    moments = stride_schedule(fit, start_s=t0, duration_s=until_s - t0, node_interval_s=2.5e-4)
    return simulate(fit.model, moments=moments, initial=init, duration_s=until_s - t0, phase=phase), t0


def _deviation(fit, res, t0, until_s):
    pts = (fit.t_s >= t0) & (fit.t_s <= until_s + 1e-12)
    sim = np.column_stack([np.interp(fit.t_s[pts] - t0, res.t_s, res.angles_rad[:, c])
                           for c in range(res.angles_rad.shape[1])])
    return float(np.degrees(np.max(np.abs(sim - fit.angles_rad[pts]))))


def _phase_start(fit, name):
    return 0 if name == fit.model.phases[0].name else int(np.flatnonzero(np.array(fit.phase) == name)[0]) - 1


def report(label, fit):
    print(f"{label}: {fit.success} ({fit.iterations} iterations), switches (s) "
          + ", ".join(f"{t:.4f}" for t in fit.switch_times_s))
    res, _ = _run(fit, 0, fit.t_s[-1])
    print("  open loop with the model's events: " + ", ".join(f"{e.to_phase} {e.time_s:.4f} s" for e in res.events[:4]))
    for name, until in zip(("foot flat", "other toe-off", "heel rise", "end"), list(fit.switch_times_s) + [fit.t_s[-1]]):
        print(f"    max deviation up to {name} ({until:.4f} s): {_deviation(fit, res, 0.0, until):.4f} deg")
    for p in fit.model.phases:
        i0 = _phase_start(fit, p.name)
        end = fit.t_s[np.array(fit.phase) == p.name][-1]
        res, t0 = _run(fit, i0, end, phase=p.name)
        line = f"  phase {p.name} from the fit's state at {t0:.4f} s, held: {_deviation(fit, res, t0, end):.4f} deg"
        if p.name == "heel_rise":
            res, t0 = _run(fit, i0, t0 + 0.1, phase=p.name)
            line += f" (first 0.1 s: {_deviation(fit, res, t0, t0 + 0.1):.4f} deg)"
        print(line)


def growth(fit):
    n_seg = len(fit.model.segment_names)
    for p in fit.model.phases:
        if p.name == "flat_double":
            continue
        i0 = _phase_start(fit, p.name)
        end = fit.t_s[np.array(fit.phase) == p.name][-1]
        eq = derive(fit.model, p.name)

        def final(q, qd):
            q, qd = consistent_state(eq, q, qd)
            res, _ = _run(fit, i0, end, phase=p.name, q=q, qd=qd)
            return (np.concatenate([res.angles_rad[-1], res.velocities_rps[-1]]),
                    np.concatenate([res.angles_rad[0], res.velocities_rps[0]]))

        base, start = final(fit.q[i0], fit.qd[i0])
        ends, starts = [], []
        for j in range(2 * eq.n):
            d = np.zeros(2 * eq.n)
            d[j] = 1e-7
            e, s = final(fit.q[i0] + d[:eq.n], fit.qd[i0] + d[eq.n:])
            ends.append(e - base), starts.append(s - start)
        phi = np.array(ends).T @ np.linalg.pinv(np.array(starts).T, rcond=1e-6)
        _, rates, lin = open_loop_growth_rates(fit, p.name)
        print(f"  {p.name} ({end - fit.t_s[i0]:.3f} s): largest growth into the angles "
              f"{np.linalg.svd(phi[:n_seg], compute_uv=False)[0]:.3g}; linearised: max Re eig "
              f"{rates.min():.1f}-{rates.max():.1f} /s, exp(integral) {lin:.3g}")


def main() -> None:
    for line in machine_lines():
        print(line)
    model = build_model(6, mass_kg=80.0, height_m=1.8)
    ref = model_reference(model, timing="natural")
    fit = fit_stride(model, ref, options=StrideOptions())
    report("default mesh", fit)
    t0 = time.perf_counter()
    fine = refine_stride(fit, ref, options=StrideOptions(intervals=REFINED_INTERVALS))
    print(f"refinement: {time.perf_counter() - t0:.2f} s (IPOPT {fine.solve_time_s:.2f} s)")
    report("refined mesh " + ", ".join(f"{k} {v}" for k, v in REFINED_INTERVALS.items()), fine)
    print("open-loop growth of a 1e-7 state error over each phase (refined fit):")
    growth(fine)


if __name__ == "__main__":
    main()
