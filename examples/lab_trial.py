"""A real lab trial into the gait-trial format: a C3D -> one stride of both legs' angles, each foot's GRF and COP.

The trial used by default is Schreiber & Moissenet's (2019) participant 2014001 at the slowest
speed (CC BY 4.0; doi:10.1038/s41597-019-0124-4), read from ``../shared/data/trials/`` next to the
project (it is not shipped with it). Give your own with ``--trial FILE.c3d`` (or ``.trc``), plus
``--mass``/``--height`` if the file has no SUBJECT group.

Steps:

1. the C3D's markers, force plates, EVENT and SUBJECT groups are read (ezc3d);
2. :func:`gaitladder.reference.trial.build.build_trial` takes the first right stride: events
   (the file's own), which plate each foot stood on, hip/knee/ankle angles from the joint
   centres, the trunk, each foot's GRF and COP; the report says where everything came from;
3. the stride is written as ``trial.csv`` (it loads as a gait table: ``gaitladder fit
   --reference OUT/trial.csv`` reads it) with a figure ``trial.png``, and compared with
   Winter's (1991) natural-cadence curves (a slow walk: expect smaller knee flexion in stance).

Run:  python examples/lab_trial.py --out trial_out
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path
import sys

import numpy as np

from gaitladder.reference.gait_table import load_gait_table, load_winter1991
from gaitladder.reference.trial.build import build_trial
from gaitladder.reference.trial.format import write_trial_csv
from gaitladder.reference.trial.plot import plot_trial

DEFAULT_TRIAL = (Path(os.environ.get("GAITLADDER_TRIALS") or Path(__file__).resolve().parents[2] / "shared" / "data"
                      / "trials") / "schreiber_moissenet_2014001_C1_01.c3d")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trial", default=str(DEFAULT_TRIAL), help="C3D or TRC trial (default: Schreiber & Moissenet)")
    ap.add_argument("--mass", type=float, help="body mass, kg (default: the file's)")
    ap.add_argument("--height", type=float, help="body height, m (default: the file's)")
    ap.add_argument("--out", required=True, help="output directory")
    args = ap.parse_args(argv)
    if not os.path.isfile(args.trial):
        print(f"lab_trial: error: no trial at {args.trial}; give --trial FILE.c3d", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.trial.lower().endswith(".trc"):
        from gaitladder.reference.trial.trc import read_trc_recording as read
    else:
        from gaitladder.reference.trial.c3d import read_c3d_recording as read
    trial, report = build_trial(read(args.trial), mass_kg=args.mass, height_m=args.height)
    for line in report.lines():
        print(line)
    write_trial_csv(trial, out / "trial.csv")
    plot_trial(trial, out / "trial.png")
    table = load_gait_table(out / "trial.csv")
    winter = load_winter1991()
    print(f"stride {trial.stride_time_s:.3f} s at {trial.speed_mps:.2f} m/s; toe-off at {trial.toe_off_pct:.1f} %; "
          f"single support {trial.contralateral_toe_off_pct:.1f}-{trial.contralateral_heel_strike_pct:.1f} %")
    pct = winter.columns["percent_stride"]
    for col in ("hip_flexion_deg", "knee_flexion_deg", "ankle_dorsiflexion_deg"):
        ours = np.interp(pct, table.columns["percent_stride"], table.columns[col])
        rms = float(np.sqrt(np.mean((ours - winter.columns[col]) ** 2)))
        r = float(np.corrcoef(ours, winter.columns[col])[0, 1])
        print(f"{col}: RMS difference from Winter {rms:.1f} deg, correlation {r:.2f}")
    print(f"wrote {out / 'trial.csv'} and {out / 'trial.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
