"""OpenSim's standard pair, a TRC of markers and a .mot of the forces, made from a lab C3D: ``trial`` finds the C3D's stride, plates and mass."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from gaitladder.frozen import FrozenMap
from gaitladder.reference.trial.format import read_trial_csv
from gaitladder.reference.trial.opensim_files import storage_text
from gaitladder.reference.trial.trc import trc_text

from test_trial_cli import _bad, _run
from test_trial_helpers import S2MLAB, S2MLAB_HEIGHT_M, need, recording

#: s2mLab's lab (x forward, z up) -> OpenSim's ground (x forward, y up, z = x cross y).
LAB_TO_OPENSIM = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
#: The TRC's clock starts here (s), as an export of a longer capture does; the .mot is on the same clock.
START_S = 2.5
#: Force identifiers of OpenSim's gait examples, in the C3D's plate order.
PREFIXES = ("ground_force_", "1_ground_force_")


def _opensim_pair(tmp_path, *, force_scale=1.0):
    """The s2mLab C3D's markers as walk.trc and its plates as grf.mot, both in OpenSim's axes."""
    rec = recording(need(S2MLAB).name)
    markers = {k: v @ LAB_TO_OPENSIM.T for k, v in rec.markers_m.items()}
    trc = tmp_path / "walk.trc"
    trc.write_text(trc_text(replace(rec, time_s=rec.time_s + START_S, markers_m=FrozenMap(markers))))
    t = rec.plates[0].time_s
    cols = {"time": t + START_S}
    for prefix, p in zip(PREFIXES, rec.plates):
        force = force_scale * p.force_n @ LAB_TO_OPENSIM.T
        cop = np.nan_to_num(p.cop_m @ LAB_TO_OPENSIM.T)  # OpenSim writes 0 where a plate is unloaded
        for k, axis in enumerate("xyz"):
            cols[f"{prefix}v{axis}"] = force[:, k]
        for k, axis in enumerate("xyz"):
            cols[f"{prefix}p{axis}"] = cop[:, k]
    grf = tmp_path / "grf.mot"
    grf.write_text(storage_text("grf.mot", cols, in_degrees=False))
    return trc, grf


def _c3d_trial(tmp_path, capsys, *more):
    out = tmp_path / f"c3d{len(more)}.csv"
    code, stdout, err = _run(["trial", str(need(S2MLAB)), "--height", str(S2MLAB_HEIGHT_M), *more, "--out", str(out)],
                             capsys)
    assert code == 0, err
    return read_trial_csv(out), stdout


@pytest.mark.parametrize("with_xml", [False, True])
def test_trc_with_grf_gives_the_c3d_trial(tmp_path, capsys, with_xml):
    trc, grf = _opensim_pair(tmp_path)
    argv = ["trial", str(trc), "--grf", str(grf), "--height", str(S2MLAB_HEIGHT_M), "--out", str(tmp_path / "t.csv")]
    if with_xml:
        xml = tmp_path / "loads.xml"
        # As the C3D's plates go (by the feet over the COP): plate 1 to the right foot, plate 2 to the left.
        xml.write_text("<OpenSimDocument><ExternalLoads><objects>"
                       + "".join(f"<ExternalForce><applied_to_body>calcn_{s}</applied_to_body>"
                                 f"<force_identifier>{p}v</force_identifier></ExternalForce>"
                                 for p, s in zip(PREFIXES, "rl"))
                       + "</objects></ExternalLoads></OpenSimDocument>")
        argv[4:4] = ["--external-loads", str(xml)]
    code, said, err = _run(argv, capsys)
    assert code == 0, err
    trial = read_trial_csv(tmp_path / "t.csv")
    assert "axes: up +y from the force plates' mean force; forward +x from the pelvis's travel" in said
    assert ("applies ground_force_v to the right foot" in said) == with_xml
    assert "estimated: mean total vertical plate force" in trial.mass_from
    assert trial.sources == (str(trc), str(grf)) + ((str(tmp_path / "loads.xml"),) if with_xml else ())
    # The C3D without its EVENT group takes its events from the plates and markers, as the pair must:
    # the same trial, to the CSV's 6 significant digits.
    same, _ = _c3d_trial(tmp_path, capsys, "--ignore-events")
    assert trial.stride_time_s == same.stride_time_s and trial.mass_kg == same.mass_kg
    assert set(trial.columns) == set(same.columns)
    for col, v in trial.columns.items():
        np.testing.assert_allclose(v, same.columns[col], atol=2e-4, err_msg=col)
    # The C3D's own trial (its EVENT group): the second right heel strike is off the plates, found from the
    # markers 35 ms early (0.891 s stride, the lab's 0.925 s); the mass 69.42 kg against 69.60 kg.
    own, _ = _c3d_trial(tmp_path, capsys)
    assert trial.stride_time_s == pytest.approx(own.stride_time_s, abs=0.04)
    assert trial.mass_kg == pytest.approx(own.mass_kg, rel=0.01)
    assert trial.contralateral_toe_off_pct == pytest.approx(own.contralateral_toe_off_pct, abs=5.0)


def test_trc_with_a_grf_that_ends_early_is_refused(tmp_path, capsys):
    trc, grf = _opensim_pair(tmp_path)
    lines = grf.read_text().splitlines()
    end = lines.index("endheader")
    grf.write_text("\n".join(lines[:end + 2 + 150]) + "\n")  # 0.75 s of forces, the stride ends at 1.42 s
    out = tmp_path / "t.csv"
    _bad(["trial", str(trc), "--grf", str(grf), "--height", "1.75", "--out", str(out)], out, capsys,
         "grf.mot: the ground_force_v samples cover")


def test_trc_with_forces_scaled_out_of_range_is_refused(tmp_path, capsys):
    trc, grf = _opensim_pair(tmp_path, force_scale=1e12)
    out = tmp_path / "t.csv"
    _bad(["trial", str(trc), "--grf", str(grf), "--height", "1.75", "--out", str(out)], out, capsys,
         "is outside the plausible range 10 to 300 kg; check the plates' scaling (N), or give --mass KG")


def test_grf_with_a_c3d_or_id_with_a_trc_is_refused(tmp_path, capsys):
    out = tmp_path / "t.csv"
    _bad(["trial", str(need(S2MLAB)), "--grf", "grf.mot", "--out", str(out)], out, capsys,
         "has its own force plates: --grf and --external-loads go with a TRC or --ik")
    _bad(["trial", "walk.trc", "--id", "id.sto", "--out", str(out)], out, capsys, "--id goes with --ik")
