"""``gaitladder trial`` and ``markers`` on the user's own bad files and options: one line, exit 2, nothing written.

Each case was, before its fix, a traceback reported as a bug (exit 1), a crash without a word,
a refusal of the documented form, or nonsense written with exit 0.
"""
from __future__ import annotations

from dataclasses import replace
import os
import subprocess
import sys

import numpy as np
import pytest

from gaitladder.cli.main import build_parser
from gaitladder.cli.options import joined_axis_values
from gaitladder.errors import InputError
from gaitladder.reference.trial.opensim_files import storage_text

from test_trial_cli import _bad, _run, _trc
from test_trial_helpers import S2MLAB, SCHREIBER, need, recording
from test_trial_opensim import _write_files

#: The first bytes of a C3D header (parameter block 2, key 0x50) padded with zeros: enough to be recognised.
FAKE_C3D = bytes([2, 0x50]) + bytes(510)


def _ik(tmp_path, **change):
    """The synthetic IK/ID/GRF trio of test_trial_opensim with the IK's columns changed by ``change``."""
    paths, t, _ = _write_files(tmp_path)
    from gaitladder.reference.trial.opensim_files import read_storage
    _, labels, data = read_storage(paths["ik.mot"])
    cols = {lab: data[:, k].copy() for k, lab in enumerate(labels)}
    for name, f in change.items():
        cols[name] = f(cols[name])
    paths["ik.mot"].write_text(storage_text("ik.mot", cols, in_degrees=True))
    return paths


# --------------------------------------------------------------------------- nothing extrapolated, every angle checked

def test_a_c3d_cut_short_is_refused_not_extrapolated(tmp_path, capsys):
    data = need(SCHREIBER).read_bytes()
    for fraction in (0.6, 0.3):  # 0.6: a hip of thousands of degrees was written; 0.3: a traceback
        cut = tmp_path / f"cut{fraction}.c3d"
        cut.write_bytes(data[:int(len(data) * fraction)])
        _bad(["trial", str(cut), "--out", str(tmp_path / "t.csv")], tmp_path / "t.csv", capsys,
             "not the stride 1.330-3.810 s (a file cut short?)")


def test_an_ik_shorter_than_a_stride_is_refused(tmp_path, capsys):
    paths, t, _ = _write_files(tmp_path)
    text = paths["ik.mot"].read_text().splitlines()
    end = text.index("endheader")
    paths["ik.mot"].write_text("\n".join(text[:end + 2 + 150]) + "\n")  # 1.5 s of a 2.3 s record
    _bad(["trial", "--ik", str(paths["ik.mot"]), "--grf", str(paths["grf.mot"]), "--height", "1.8",
          "--out", str(tmp_path / "t.csv")], tmp_path / "t.csv", capsys,
         "the IK rows cover 0.000-1.490 s, not the stride")


def test_an_angle_outside_the_plausible_range_is_not_written(tmp_path, capsys):
    paths = _ik(tmp_path, hip_flexion_r=lambda v: v * 1e8)
    _bad(["trial", "--ik", str(paths["ik.mot"]), "--mass", "70", "--height", "1.8", "--out", str(tmp_path / "t.csv")],
         tmp_path / "t.csv", capsys, "hip_flexion_deg reaches")
    capsys.readouterr()
    main_err = _run(["trial", "--ik", str(paths["ik.mot"]), "--mass", "70", "--height", "1.8",
                     "--out", str(tmp_path / "t.csv")], capsys)[2]
    assert "outside the plausible joint angle range -180 to 180 deg" in main_err


# --------------------------------------------------------------------------- the user's own bad files

@pytest.mark.parametrize("case, match", [
    ("binary", "is not a text file (binary or not UTF-8), so not an OpenSim .mot or .sto file"),
    ("header only", "no column labels after 'endheader'"),
    ("nan", "column hip_flexion_r has 3 value(s) that are not finite"),
    ("time backwards", "the times must increase strictly"),
    ("c3d", "is a C3D file, not an OpenSim .mot or .sto file"),
])
def test_bad_ik_files_are_one_line(tmp_path, capsys, case, match):
    ik = tmp_path / "ik.mot"
    if case == "binary":
        ik.write_bytes(bytes(range(256)) * 8)
    elif case == "header only":
        ik.write_text("ik\nversion=1\ninDegrees=yes\nendheader\n")
    elif case == "c3d":
        ik.write_bytes(FAKE_C3D)
    elif case == "nan":
        ik = _ik(tmp_path, hip_flexion_r=lambda v: np.where(np.arange(v.size) % 90 == 5, np.nan, v))["ik.mot"]
    else:
        ik = _ik(tmp_path, time=lambda v: np.where(np.arange(v.size) == 40, v[38], v))["ik.mot"]
    _bad(["trial", "--ik", str(ik), "--mass", "70", "--height", "1.8", "--out", str(tmp_path / "t.csv")],
         tmp_path / "t.csv", capsys, match)


def test_a_c3d_named_trc_and_a_binary_marker_map_are_one_line(tmp_path, capsys):
    named = tmp_path / "walk.trc"
    named.write_bytes(FAKE_C3D)
    out = tmp_path / "t.csv"
    _bad(["trial", str(named), "--out", str(out)], out, capsys, "is a C3D file, not a TRC file")
    trc = _trc(tmp_path)
    (tmp_path / "map.json").write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff\xfe")
    _bad(["trial", str(trc), "--marker-map", str(tmp_path / "map.json"), "--mass", "70", "--height", "1.75",
          "--out", str(out)], out, capsys, "is not a text file")


def test_plates_scaled_to_an_implausible_mass_are_refused():
    from gaitladder.reference.trial.build import build_trial
    rec = recording(S2MLAB.name)
    scaled = replace(rec, plates=tuple(replace(p, force_n=p.force_n * 1e12) for p in rec.plates))
    with pytest.raises(InputError, match=r"body mass 6.9\d*e\+13 kg, estimated: .* outside the plausible range "
                                         r"10 to 300 kg; check the plates' scaling \(N\), or give --mass KG$"):
        build_trial(scaled, height_m=1.75)


def test_swapped_axes_are_one_line(tmp_path, capsys):
    out = tmp_path / "t.csv"
    _bad(["trial", str(_trc(tmp_path)), "--mass", "70", "--height", "1.75", "--forward-axis", "+z", "--up-axis", "+x",
          "--out", str(out)], out, capsys, "--up-axis +x: the pelvis markers sit")


# --------------------------------------------------------------------------- a C3D that crashes ezc3d

def _tiny_c3d(path):
    ezc3d = pytest.importorskip("ezc3d")
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("A", "B")
    c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    pts = np.ones((4, 2, 20))
    c["data"]["points"] = pts
    c.write(str(path))
    return path


def _damage_dimensions(path, name=b"LABELS"):
    """Set the dimension count of the first parameter ``name`` to 199 (ezc3d 1.5 then reads out of bounds)."""
    data = bytearray(path.read_bytes())
    start = (data[0] - 1) * 512 + 4
    i = data.index(name, start)
    data[i + len(name) + 3] = 199  # name, then a 2-byte offset, a type byte, then the dimension count
    path.write_bytes(bytes(data))
    return path


def test_a_crash_of_the_c3d_reader_is_the_files_error(monkeypatch, tmp_path):
    from gaitladder.reference.trial import c3d
    monkeypatch.setattr(c3d, "_CHILD", "import os, signal; os.kill(os.getpid(), signal.SIGSEGV)")
    (tmp_path / "x.c3d").write_bytes(FAKE_C3D)
    with pytest.raises(InputError, match=r"x.c3d: ezc3d crashed reading it \(SIGSEGV\): the file is damaged"):
        c3d.read_c3d_recording(tmp_path / "x.c3d")


@pytest.mark.parametrize("command", ["trial", "markers"])
def test_a_damaged_parameter_section_is_one_line_not_a_dead_process(tmp_path, capsys, command):
    path = _damage_dimensions(_tiny_c3d(tmp_path / "walk.c3d"))
    out = tmp_path / "t.csv"
    _bad([command, str(path), "--out", str(out)], out, capsys, "walk.c3d")


def test_the_isolated_reader_gives_the_same_recording():
    from gaitladder.reference.trial.c3d import read_c3d_recording
    a = read_c3d_recording(str(need(S2MLAB)))
    b = read_c3d_recording(str(need(S2MLAB)), isolated=False)
    assert list(a.markers_m) == list(b.markers_m) and a.events == b.events and a.subject == b.subject
    for k in a.markers_m:
        np.testing.assert_array_equal(a.markers_m[k], b.markers_m[k])
    for p, q in zip(a.plates, b.plates):
        np.testing.assert_array_equal(p.force_n, q.force_n)
        np.testing.assert_array_equal(p.cop_m, q.cop_m)


def test_ezc3d_missing_names_the_extra(tmp_path):
    fake = tmp_path / "walk.c3d"
    fake.write_bytes(FAKE_C3D)
    # One interpreter for both commands (each start costs ~1 s of imports); each prints its line, then its code.
    code = ("import sys; sys.modules['ezc3d'] = None\n"
            "from gaitladder.cli.main import main\n"
            f"for command in ('trial', 'markers'):\n"
            f"    print(main([command, {str(fake)!r}, '--out', {str(tmp_path / 'o.csv')!r}]), file=sys.stderr)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 4 and lines[1] == lines[3] == "2", done.stderr
    for line in lines[0], lines[2]:
        assert line.startswith("gaitladder: error: ") and "pip install 'gaitladder[markers]'" in line


# --------------------------------------------------------------------------- options

@pytest.mark.parametrize("cutoff", ["99", "0.4"])
def test_cutoff_outside_the_documented_range_is_refused(tmp_path, capsys, cutoff):
    out = tmp_path / "t.csv"
    _bad(["trial", "--ik", "ik.mot", "--cutoff", cutoff, "--out", str(out)], out, capsys,
         "filter cut-off must be a number in Hz in the plausible range 0.5 to 50 Hz")


def test_plot_must_be_a_png_other_than_the_out_file(tmp_path, capsys):
    trc = _trc(tmp_path)
    base = ["trial", str(trc), "--mass", "70", "--height", "1.75"]
    _bad(base + ["--plot", str(tmp_path / "p.txt"), "--out", str(tmp_path / "t.csv")], tmp_path / "t.csv", capsys,
         "give a name ending in .png")
    _bad(base + ["--plot", str(tmp_path / "t.png"), "--out", str(tmp_path / "t.png")], tmp_path / "t.png", capsys,
         "is the --out file")


def test_a_marker_map_with_heel_and_toe_on_one_marker_is_refused(tmp_path, capsys):
    trc = _trc(tmp_path)
    rec = recording(S2MLAB.name)
    from gaitladder.reference.trial.marker_sets import choose_marker_set
    heel = choose_marker_set(list(rec.markers_m))["right_heel"]
    (tmp_path / "map.json").write_text(f'{{"right_toe": "{heel}", "right_heel": "{heel}"}}')
    out = tmp_path / "t.csv"
    _bad(["trial", str(trc), "--marker-map", str(tmp_path / "map.json"), "--mass", "70", "--height", "1.75",
          "--out", str(out)], out, capsys, f"on one marker '{heel}'")


@pytest.mark.parametrize("command", ["trial", "markers"])
def test_forward_axis_minus_x_as_documented(command):
    args = build_parser().parse_args([command, "walk.trc", "--forward-axis", "-x", "--up-axis", "-z", "--out", "t.csv"])
    assert (args.forward_axis, args.up_axis) == ("-x", "-z")


def test_only_axis_values_are_joined():
    assert joined_axis_values(["--forward-axis", "-x", "--up-axis", "+z", "--", "--up-axis", "-y"]) == [
        "--forward-axis=-x", "--up-axis", "+z", "--", "--up-axis", "-y"]
    assert joined_axis_values(["--forward-axis", "-q"]) == ["--forward-axis", "-q"]


def test_forward_axis_minus_x_runs_a_trial(tmp_path, capsys):
    out = tmp_path / "t.csv"
    code, stdout, err = _run(["trial", str(need(SCHREIBER)), "--forward-axis", "-x", "--up-axis", "+z",
                              "--out", str(out)], capsys)
    assert code == 0, err
    assert "axes: up +z given; forward -x given" in stdout


@pytest.mark.parametrize("option, value, ok", [("--mass", "15", True), ("--mass", "280", True),
                                               ("--height", "0.6", True), ("--mass", "9", False),
                                               ("--height", "2.6", False)])
def test_mass_and_height_limits_are_the_documented_ones(tmp_path, capsys, option, value, ok):
    subject = {"--mass": "70", "--height": "1.75", option: value}
    out = tmp_path / "t.csv"
    argv = ["trial", str(_trc(tmp_path)), *[x for kv in subject.items() for x in kv], "--out", str(out)]
    if ok:
        code, _, err = _run(argv, capsys)
        assert code == 0, err
    else:
        _bad(argv, out, capsys, "outside the plausible range 10 to 300 kg" if option == "--mass"
             else "outside the plausible range 0.5 to 2.5 m")
