"""A model built by hand: one rigid segment hanging from a pin, simulated, its period against the analytic one.

Any ``ModelDescription`` can be simulated, not only the paper's five: here a
single segment (a bob on a light rod) pivots on a pin at the origin. Its angle
is the absolute segment angle of :mod:`gaitladder.conventions` (anticlockwise
from the pose the description is drawn in: hanging straight down).

For a compound pendulum of mass m, COM a distance L below the pivot and inertia
I about the COM, small swings have period ``T0 = 2 pi sqrt((I + m L^2) / (m g L))``;
from a release angle theta0 at rest the exact period is
``T = 4 sqrt((I + m L^2) / (m g L)) K(sin^2(theta0 / 2))`` (K: complete elliptic
integral of the first kind, parameter m = k^2). The script measures the period
from the simulated zero crossings and writes ``pendulum.json`` into ``--out``.

Run:  python examples/user_pendulum.py --out pendulum_out
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from types import MappingProxyType

import numpy as np
from scipy.special import ellipk

from gaitladder.dynamics.actuation import MomentSchedule
from gaitladder.model.description import ModelDescription, Phase, Segment
from gaitladder.simulation.simulator import InitialState, simulate

GRAVITY_MPS2 = 9.81
ROD_M = 1.0          # pivot to the bob's centre of mass, m
BOB_KG = 2.0
BOB_INERTIA_KGM2 = 0.01  # about its own centre of mass (a ball of radius ~0.11 m)


def pendulum() -> ModelDescription:
    """The one-segment description: the root segment, pinned at the origin, COM straight below it."""
    bob = Segment(name="bob", parent=None, joint="ground", joint_position_in_parent_m=(0.0, 0.0),
                  com_m=(0.0, -ROD_M), mass_kg=BOB_KG, inertia_kgm2=BOB_INERTIA_KGM2,
                  actuated=False,  # the root pivot carries no moment: a free pendulum
                  points_m=MappingProxyType({"pivot": (0.0, 0.0), "bob": (0.0, -ROD_M)}))
    return ModelDescription(name="pendulum", segments=(bob,), phases=(Phase(name="swinging"),), transitions=(),
                            gravity_mps2=GRAVITY_MPS2, root_origin_m=(0.0, 0.0), foot_contact=None)


def measured_period_s(t_s: np.ndarray, angle_rad: np.ndarray) -> float:
    """Mean period (s) from the downward zero crossings of the angle, located by linear interpolation."""
    a, b = angle_rad[:-1], angle_rad[1:]
    i = np.nonzero((a > 0) & (b <= 0))[0]
    crossings = t_s[i] + a[i] / (a[i] - b[i]) * (t_s[i + 1] - t_s[i])
    return float(np.mean(np.diff(crossings)))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="output directory (created)")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    model = pendulum()
    pivot_inertia = BOB_INERTIA_KGM2 + BOB_KG * ROD_M ** 2  # parallel-axis theorem, kg*m^2
    scale_s = math.sqrt(pivot_inertia / (BOB_KG * GRAVITY_MPS2 * ROD_M))
    duration_s = 10.0
    # No actuated joint: the moment schedule names no joints.
    moments = MomentSchedule.zeros(model.moment_joints, duration_s=duration_s, n_nodes=5)
    rows = []
    print(f"{'release (deg)':>14} {'simulated T (s)':>16} {'exact T (s)':>12} {'small-angle T0 (s)':>19} "
          f"{'error vs exact':>15}")
    for release_deg in (2.0, 30.0, 90.0):
        theta0 = math.radians(release_deg)
        result = simulate(model, moments=moments, duration_s=duration_s,
                          initial=InitialState(angles_rad={"bob": theta0}, velocities_rps={"bob": 0.0}))
        simulated = measured_period_s(result.t_s, result.angles_rad[:, 0])
        exact = 4.0 * scale_s * ellipk(math.sin(theta0 / 2.0) ** 2)
        small = 2.0 * math.pi * scale_s
        rows.append({"release_deg": release_deg, "simulated_period_s": simulated, "exact_period_s": exact,
                     "small_angle_period_s": small, "relative_error": simulated / exact - 1.0,
                     "energy_drift_j": float(np.ptp(result.kinetic_energy_j + result.potential_energy_j))})
        print(f"{release_deg:14.0f} {simulated:16.6f} {exact:12.6f} {small:19.6f} {simulated / exact - 1.0:15.2e}")
    (out / "pendulum.json").write_text(json.dumps(rows, indent=2) + "\n")
    print(f"wrote {out / 'pendulum.json'}")


if __name__ == "__main__":
    main()
