"""Sagittal marker trajectories to a gait table: readers (Winter's Table A.1, CSV, TRC, C3D), Winter's filter, joint angles, gait events and one time-normalised stride.

Pipeline (:func:`gait_table_from_markers`)
------------------------------------------
1. **Read** the markers into :class:`MarkerTrajectories` (m, s). Formats:

   * Winter (2009) Appendix A Table A.1 text (:func:`read_winter_table`):
     quoted header names, a units row, then ``frame time x y x y ...`` in cm.
   * CSV of named markers (:func:`read_marker_csv`): a header row
     ``time_s,<marker>_x_m,<marker>_y_m,...`` (optional ``frame`` column;
     ``#`` lines are comments), x forward and y up, in metres.
   * TRC (:func:`read_trc`) and C3D (:func:`read_c3d`, needs the optional
     ``ezc3d`` package): 3-D lab data; the caller says which lab axis is
     forward and which is up (the sagittal plane).

2. **Filter** every coordinate with a zero-lag 4th-order Butterworth low-pass
   (:func:`butterworth_zero_lag`). As in Winter's processing this is a
   2nd-order Butterworth run forward and then backward (``filtfilt``): the
   two passes square the magnitude response (4th order) and cancel the phase
   (zero lag). The two passes would move the -3 dB point below the requested
   cut-off, so the 2nd-order design cut-off is raised by Winter's correction
   ``1 / (2**(1/2) - 1)**(1/4) = 1.247`` (applied to the pre-warped
   frequency), which puts the combined -3 dB point exactly at ``cutoff_hz``.

3. **Joint angles** (:func:`sagittal_joint_angles`) from segment angles in the
   project convention (:mod:`gaitladder.conventions`): each segment's
   absolute angle is the anticlockwise rotation of its marker line from its
   pose in upright standing, with walking mirrored to +x when needed.

   * trunk: hip -> rib cage line, vertical in standing;
   * thigh: knee -> hip line, vertical in standing;
   * shank: ankle -> knee (or ankle -> fibula head) line, vertical in standing;
   * foot: heel -> 5th metatarsal (or ankle -> 5th metatarsal) line. Foot
     markers sit at arbitrary heights on the shoe, so the line is not level
     when the foot is flat: its angle is measured from its *neutral* angle,
     the angle it makes with the floor when the foot is flat on the ground.
     By default (``foot_neutral_deg="flat"``) the neutral angle is taken from
     the data, as the median foot-line angle over 15-30 % of the stride (after
     heel strike: foot flat in normal gait); a number gives it explicitly
     (e.g. from a standing trial).

   Then, via :func:`gaitladder.conventions.joint_angles_from_segment_angles`:
   hip flexion = thigh - trunk, knee flexion = thigh - shank, ankle
   dorsiflexion = foot - shank; all zero in the neutral pose (segments
   vertical, foot flat), as in Winter's (1991) curves.

4. **Events** (:func:`detect_gait_events`), from the filtered foot markers, to
   a fraction of a frame by linear interpolation:

   * swing peaks: local maxima of the heel height above the middle of its
     range (the heel is high only in swing);
   * heel strike: the first time after a swing peak that the heel marker's
     forward speed falls below ``heel_speed_fraction`` (default 0.3) of the
     walking speed (the hip marker's mean forward speed): the heel decelerates
     to near rest as it lands. 0.3 is a stated choice: on Winter's record it
     puts the heel strikes at frames 27.9 and 96.9 (his notes: 28 and 97).
     (The zero crossing of the heel's vertical velocity, tried first, put the
     second one at frame 92: the heel's descent paused there, then it sank
     another 3 mm until frame 97.)
     Needs overground walking (a hip that progresses);
   * toe-off: the last time before a swing peak (and after the previous heel
     strike) that the toe marker rises through its floor height plus
     ``toe_clearance_m``; the floor height is the toe's lowest height in the
     record. A height threshold rather than a velocity peak makes a toe-off at
     the very start of a record detectable.

5. **Stride**: from the first heel strike to the next one, angles (cubic
   spline in time) at 0, 2, ..., 100 % of the stride, written by
   :func:`write_gait_table` as the CSV that
   :func:`gaitladder.reference.gait_table.load_gait_table` reads, with ``#`` comment
   lines giving the source, the stride time and the events.

Bad input raises :class:`MarkerError` with one line naming the problem and the fix.
"""
from __future__ import annotations

from dataclasses import dataclass
import csv
import math
import os
import re
import shlex
from gaitladder.errors import InputError
from gaitladder.frozen import FrozenMap
from typing import Mapping

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.signal import butter, filtfilt

from gaitladder.storage.atomic import atomic_path
from gaitladder.conventions import DEG_PER_RAD, joint_angles_from_segment_angles

#: Winter's correction of the design cut-off for a filter applied twice (forward and back).
TWO_PASS_CUTOFF_CORRECTION = (2.0 ** 0.5 - 1.0) ** 0.25
MIN_FRAMES = 20
"""Fewest frames accepted: the filter's edge padding and one stride need at least this many."""
FOOT_FLAT_WINDOW_PCT = (15.0, 30.0)
"""Part of the stride (% after heel strike) taken as foot flat for ``foot_neutral_deg="flat"``."""
JOINT_COLUMNS = ("hip_flexion_deg", "knee_flexion_deg", "ankle_dorsiflexion_deg")

#: Marker roles and the names each may have in a file (after :func:`normalise_name`), side prefix optional.
MARKER_ALIASES = FrozenMap({
    "trunk": ("rib_cage", "ribcage", "rib", "shoulder", "trunk"),
    "hip": ("hip", "greater_trochanter", "trochanter", "gtr"),
    "knee": ("knee", "lateral_knee", "knee_lat", "lat_knee", "lfe"),
    "fibula": ("fibula", "fibula_head", "fib"),
    "ankle": ("ankle", "lateral_malleolus", "malleolus", "ank", "lma"),
    "heel": ("heel", "calcaneus", "hee", "cal"),
    "mt5": ("mt5", "met5", "fifth_metatarsal", "5th_metatarsal", "vmh", "mh5"),
    "toe": ("toe", "hallux", "toe_tip"),
})
SIDES = ("right", "left")
_LENGTH_UNITS_M = {"m": 1.0, "cm": 0.01, "mm": 0.001}


class MarkerError(InputError):
    """Marker data that cannot be used; the message names the problem and the fix."""


def normalise_name(name: str) -> str:
    """Marker name as used here: lower case, runs of other characters replaced by ``_`` (``'RIGHT MT5'`` -> ``'right_mt5'``)."""
    return re.sub(r"[^0-9a-z]+", "_", name.strip().lower()).strip("_")


@dataclass(frozen=True)
class MarkerTrajectories:
    """Sagittal marker trajectories sampled at a constant rate.

    Attributes
    ----------
    source : str
        Where the data came from.
    time_s : ndarray, shape (N,)
        Sample times, s (strictly increasing, constant step).
    frames : ndarray, shape (N,)
        Frame numbers as in the file.
    positions_m : mapping of str to ndarray, shape (N, 2)
        Marker name (normalised, see :func:`normalise_name`) -> (x forward, y up) position, m.
    """

    source: str
    time_s: np.ndarray
    frames: np.ndarray
    positions_m: Mapping[str, np.ndarray]

    def __post_init__(self):
        t = np.asarray(self.time_s, dtype=float)
        if t.ndim != 1 or t.size < MIN_FRAMES:
            raise MarkerError(f"{self.source}: {t.size} frames; give at least {MIN_FRAMES} frames (more than one stride)")
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise MarkerError(f"{self.source}: time must increase strictly from frame to frame; check the time column")
        step = (t[-1] - t[0]) / (t.size - 1)
        # Files round time (Winter's to 1 ms); accept rounding up to 40 % of a step.
        if np.max(np.abs(t - (t[0] + step * np.arange(t.size)))) > 0.4 * step:
            raise MarkerError(f"{self.source}: frames are not equally spaced in time; resample to a constant rate first")
        if not self.positions_m:
            raise MarkerError(f"{self.source}: no markers found; check the header row")
        for name, xy in self.positions_m.items():
            xy = np.asarray(xy)
            if xy.shape != (t.size, 2):
                raise MarkerError(f"{self.source}: marker {name} has shape {xy.shape}, expected ({t.size}, 2)")
            bad = int(np.count_nonzero(~np.isfinite(xy).all(axis=1)))
            if bad:
                raise MarkerError(f"{self.source}: marker {name} is missing in {bad} frame(s); fill the gaps "
                                  "(e.g. spline interpolation) or trim the record first")

    @property
    def rate_hz(self) -> float:
        """Sampling rate, Hz, from the first and last times."""
        return (self.time_s.size - 1) / (self.time_s[-1] - self.time_s[0])

    @property
    def marker_names(self) -> tuple[str, ...]:
        return tuple(self.positions_m)

    def marker(self, name: str) -> np.ndarray:
        """(N, 2) position (m) of marker ``name``."""
        return self.positions_m[name]

    def with_positions(self, positions_m: Mapping[str, np.ndarray]) -> "MarkerTrajectories":
        return MarkerTrajectories(source=self.source, time_s=self.time_s, frames=self.frames,
                                  positions_m=FrozenMap(dict(positions_m)))


# --------------------------------------------------------------------------- readers

def _read_lines(path) -> list[str]:
    try:
        with open(path, newline="") as fh:
            return fh.read().splitlines()
    except OSError as exc:
        raise MarkerError(f"cannot read marker file {path}: {exc.strerror}; check the path") from None
    except UnicodeDecodeError:
        raise MarkerError(f"marker file {path} is not text; give a TRC, CSV or Winter table (C3D: use .c3d)") from None


def _float(v: str, where: str) -> float:
    try:
        return float(v)
    except ValueError:
        raise MarkerError(f"{where}: {v!r} is not a number") from None


def read_winter_table(path, *, length_unit: str = "cm") -> MarkerTrajectories:
    """Read Winter's (2009) Appendix A Table A.1 raw-marker text.

    Format: a header of quoted names (``'FRAME' 'TIME' 'RIB CAGE' 'RIGHT HIP' ...``),
    a units row (``'N' 'S' 'X' 'Y' ...``), then one row per frame: frame number,
    time (s), then x and y of every marker in the header order.

    Parameters
    ----------
    path : str or path-like
    length_unit : {"cm", "mm", "m"}
        Unit of the coordinates; Winter's table is in cm.

    Returns
    -------
    MarkerTrajectories
    """
    scale = _unit_scale(length_unit, path)
    lines = [ln for ln in _read_lines(path) if ln.strip()]
    if len(lines) < 3:
        raise MarkerError(f"{path}: expected a header row, a units row and data rows (Winter Table A.1 format)")
    try:
        names = shlex.split(lines[0])
    except ValueError:
        raise MarkerError(f"{path}: the header row has unbalanced quotes; quote every name as in Table A.1") from None
    if len(names) < 3 or normalise_name(names[0]) != "frame" or normalise_name(names[1]) != "time":
        raise MarkerError(f"{path}: the header must start with 'FRAME' 'TIME' then marker names (Winter Table A.1 format)")
    markers = [normalise_name(n) for n in names[2:]]
    width = 2 + 2 * len(markers)
    rows = []
    for i, ln in enumerate(lines[2:], start=3):
        parts = ln.split()
        if len(parts) != width:
            raise MarkerError(f"{path} line {i}: {len(parts)} fields, expected {width} (frame, time, x and y of "
                              f"{len(markers)} markers)")
        rows.append([_float(p, f"{path} line {i}") for p in parts])
    data = np.asarray(rows)
    pos = {m: data[:, 2 + 2 * k: 4 + 2 * k] * scale for k, m in enumerate(markers)}
    return MarkerTrajectories(source=str(path), time_s=data[:, 1], frames=data[:, 0],
                              positions_m=FrozenMap(pos))


def read_marker_csv(path) -> MarkerTrajectories:
    """Read a CSV of named sagittal markers.

    Format: ``#`` lines are comments; the header row holds ``time_s``, an
    optional ``frame``, and for every marker ``<marker>_x_m`` and
    ``<marker>_y_m`` (x forward in the walking direction, y up, m); one row per
    frame at a constant rate.

    Returns
    -------
    MarkerTrajectories
    """
    lines = [ln for ln in _read_lines(path) if ln.strip() and not ln.lstrip().startswith("#")]
    rows = list(csv.reader(lines))
    if len(rows) < 2:
        raise MarkerError(f"{path}: no data rows; give a header time_s,<marker>_x_m,<marker>_y_m,... and one row per frame")
    header = [h.strip() for h in rows[0]]
    if "time_s" not in header:
        raise MarkerError(f"{path}: no time_s column; the header must be time_s,<marker>_x_m,<marker>_y_m,...")
    xs = {h[:-4]: i for i, h in enumerate(header) if h.endswith("_x_m")}
    ys = {h[:-4]: i for i, h in enumerate(header) if h.endswith("_y_m")}
    lonely = sorted(set(xs) ^ set(ys))
    if lonely:
        raise MarkerError(f"{path}: marker(s) {', '.join(lonely)} lack an _x_m or _y_m column; give both")
    other = [h for h in header if h not in ("time_s", "frame") and not h.endswith(("_x_m", "_y_m"))]
    if other:
        raise MarkerError(f"{path}: unknown column(s) {', '.join(other)}; columns are time_s, frame, "
                          "<marker>_x_m, <marker>_y_m (metres)")
    data = []
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise MarkerError(f"{path} data row {i}: {len(row)} fields, the header has {len(header)}")
        data.append([_float(v, f"{path} data row {i}") if v.strip() else math.nan for v in row])
    data = np.asarray(data)
    t = data[:, header.index("time_s")]
    frames = data[:, header.index("frame")] if "frame" in header else np.arange(1, t.size + 1, dtype=float)
    pos = {normalise_name(m): data[:, [xs[m], ys[m]]] for m in xs}
    return MarkerTrajectories(source=str(path), time_s=t, frames=frames, positions_m=FrozenMap(pos))


def _unit_scale(unit: str, source) -> float:
    u = str(unit).strip().lower()
    if u in ("millimeters", "millimetres"):
        u = "mm"
    elif u in ("meters", "metres"):
        u = "m"
    elif u in ("centimeters", "centimetres"):
        u = "cm"
    if u not in _LENGTH_UNITS_M:
        raise MarkerError(f"{source}: unknown length unit {unit!r}; use mm, cm or m")
    return _LENGTH_UNITS_M[u]


def _axis(spec: str, what: str) -> tuple[int, float]:
    m = re.fullmatch(r"\s*([+-]?)\s*([xyzXYZ])\s*", str(spec))
    if not m:
        raise MarkerError(f"{what} axis {spec!r} is not one of +x, -x, +y, -y, +z, -z")
    return "xyz".index(m.group(2).lower()), (-1.0 if m.group(1) == "-" else 1.0)


def _sagittal(xyz: np.ndarray, forward_axis: str, up_axis: str) -> np.ndarray:
    """(N, 2) sagittal (forward, up) coordinates from (N, 3) lab coordinates."""
    fi, fs = _axis(forward_axis, "forward")
    ui, us = _axis(up_axis, "up")
    if fi == ui:
        raise MarkerError(f"forward axis {forward_axis} and up axis {up_axis} must be different lab axes")
    return np.column_stack([fs * xyz[:, fi], us * xyz[:, ui]])


def read_trc(path, *, forward_axis: str = "+x", up_axis: str = "+y") -> MarkerTrajectories:
    """Read a TRC marker file (tab-separated text, as written by motion-capture systems and OpenSim).

    Layout: line 1 ``PathFileType ...``; line 2 the names of line 3's values
    (``DataRate CameraRate NumFrames NumMarkers Units ...``); line 4
    ``Frame# Time <marker> <marker> ...`` (each name heads three columns);
    line 5 ``X1 Y1 Z1 ...``; then data rows (blank lines skipped). Empty
    fields are missing samples.

    Parameters
    ----------
    path : str or path-like
    forward_axis, up_axis : str
        Lab axes (``"+x"``, ``"-z"``, ...) that point in the walking direction
        and up. The defaults are OpenSim's lab convention (X forward, Y up).

    Returns
    -------
    MarkerTrajectories
        Sagittal coordinates in m (the file's ``Units`` are converted).
    """
    lines = _read_lines(path)
    if len(lines) < 6 or not lines[0].startswith("PathFileType"):
        raise MarkerError(f"{path}: not a TRC file (the first line must start with PathFileType)")
    keys = lines[1].split("\t")
    vals = lines[2].split("\t")
    meta = {k.strip(): v.strip() for k, v in zip(keys, vals)}
    if "Units" not in meta:
        raise MarkerError(f"{path}: TRC header line 3 has no Units value; add mm or m")
    scale = _unit_scale(meta["Units"], path)
    head = lines[3].split("\t")
    if len(head) < 3 or not head[0].strip().lower().startswith("frame"):
        raise MarkerError(f"{path}: TRC line 4 must be Frame#, Time, then marker names")
    names = [normalise_name(h) for h in head[2:] if h.strip()]
    if not names:
        raise MarkerError(f"{path}: TRC line 4 names no markers")
    width = 2 + 3 * len(names)
    rows = []
    for i, ln in enumerate(lines[5:], start=6):
        if not ln.strip():
            continue
        parts = ln.rstrip("\r\n").split("\t")
        if len(parts) < width:
            parts += [""] * (width - len(parts))
        rows.append([_float(p, f"{path} line {i}") if p.strip() else math.nan for p in parts[:width]])
    if not rows:
        raise MarkerError(f"{path}: TRC file has no data rows")
    data = np.asarray(rows)
    pos = {n: _sagittal(data[:, 2 + 3 * k: 5 + 3 * k] * scale, forward_axis, up_axis) for k, n in enumerate(names)}
    return MarkerTrajectories(source=str(path), time_s=data[:, 1], frames=data[:, 0], positions_m=FrozenMap(pos))


def read_c3d(path, *, forward_axis: str = "+x", up_axis: str = "+z",
             length_unit: str | None = None) -> MarkerTrajectories:
    """Read marker trajectories from a C3D file with the optional ``ezc3d`` package.

    Parameters
    ----------
    path : str or path-like
    forward_axis, up_axis : str
        Lab axes pointing in the walking direction and up; the defaults are the
        usual C3D lab convention (Z up).
    length_unit : {"mm", "cm", "m"}, optional
        Unit of the coordinates when the file has no ``POINT:UNITS``; a file's
        own unit always wins.

    Returns
    -------
    MarkerTrajectories
        Sagittal coordinates in m (``POINT:UNITS`` converted); time from
        ``POINT:RATE`` and the first frame.
    """
    from gaitladder.reference.trial.c3d import MARKERS_EXTRA, have_ezc3d, open_c3d
    if not have_ezc3d():
        raise MarkerError(f"reading C3D needs the ezc3d package: {MARKERS_EXTRA} "
                          "(or export the markers to TRC/CSV)")
    if not os.path.isfile(path):
        raise MarkerError(f"cannot read marker file {path}: no such file; check the path")
    # In a child process: a damaged file that crashes ezc3d (SIGSEGV) is then this file's error.
    c = open_c3d(path)
    pt = c["parameters"]["POINT"]
    labels = [normalise_name(s) for s in pt["LABELS"]["value"]]
    rate = float(np.ravel(pt["RATE"]["value"])[0])
    units = list(pt["UNITS"]["value"]) if "UNITS" in pt else []
    unit = units[0] if units and str(units[0]).strip() else length_unit
    if unit is None:
        raise MarkerError(f"{path}: the C3D file has no POINT:UNITS; give length_unit (mm, cm or m)")
    scale = _unit_scale(unit, path)
    pts = np.asarray(c["data"]["points"], dtype=float)  # (4, nmarkers, nframes)
    first = int(c["header"]["points"]["first_frame"])
    n = pts.shape[2]
    frames = np.arange(first, first + n, dtype=float) + 1.0
    pos = {lab: _sagittal(pts[:3, k, :].T * scale, forward_axis, up_axis) for k, lab in enumerate(labels) if lab}
    return MarkerTrajectories(source=str(path), time_s=(frames - frames[0]) / rate, frames=frames,
                              positions_m=FrozenMap(pos))


def read_markers(path, **options) -> MarkerTrajectories:
    """Read a marker file by its extension: ``.trc``, ``.c3d``, ``.csv``, or ``.txt`` (Winter Table A.1).

    ``options`` go to the reader (``forward_axis``/``up_axis`` for TRC and C3D,
    ``length_unit`` for the Winter table).
    """
    ext = os.path.splitext(str(path))[1].lower()
    readers = {".trc": read_trc, ".c3d": read_c3d, ".csv": read_marker_csv, ".txt": read_winter_table}
    if ext not in readers:
        raise MarkerError(f"{path}: unknown marker file type {ext or '(none)'}; use .trc, .c3d, .csv or .txt "
                          "(Winter Table A.1)")
    try:
        return readers[ext](path, **options)
    except TypeError as exc:
        raise MarkerError(f"{path}: option not understood by the {ext} reader ({exc})") from None


# --------------------------------------------------------------------------- filter

def butterworth_zero_lag(values, *, rate_hz: float, cutoff_hz: float) -> np.ndarray:
    """Zero-lag 4th-order Butterworth low-pass: a 2nd-order filter run forward and back (Winter).

    The 2nd-order design cut-off is Winter's corrected one, so that the
    *combined* response is -3 dB (gain 1/sqrt(2)) at ``cutoff_hz``.

    Parameters
    ----------
    values : array, shape (N, ...)
        Samples along axis 0.
    rate_hz : float
        Sampling rate, Hz.
    cutoff_hz : float
        -3 dB frequency of the combined (two-pass) filter, Hz; below Nyquist.

    Returns
    -------
    ndarray, shape (N, ...)
    """
    v = np.asarray(values, dtype=float)
    if not (cutoff_hz > 0 and math.isfinite(cutoff_hz)):
        raise MarkerError(f"filter cut-off must be > 0 Hz, got {cutoff_hz!r}")
    warped = math.tan(math.pi * cutoff_hz / rate_hz) / TWO_PASS_CUTOFF_CORRECTION
    design_hz = math.atan(warped) * rate_hz / math.pi
    if not cutoff_hz < 0.5 * rate_hz or not design_hz < 0.5 * rate_hz * 0.999:
        raise MarkerError(f"filter cut-off {cutoff_hz} Hz is too close to the Nyquist frequency "
                          f"({0.5 * rate_hz:.1f} Hz) of {rate_hz:.1f} Hz data; lower the cut-off")
    b, a = butter(2, design_hz / (0.5 * rate_hz))
    if v.shape[0] <= 3 * max(len(a), len(b)):
        raise MarkerError(f"{v.shape[0]} samples are too few to filter; give at least {MIN_FRAMES} frames")
    return filtfilt(b, a, v, axis=0)


def filter_markers(traj: MarkerTrajectories, *, cutoff_hz: float) -> MarkerTrajectories:
    """Every marker coordinate through :func:`butterworth_zero_lag` at ``cutoff_hz`` (Hz)."""
    rate = traj.rate_hz
    return traj.with_positions({k: butterworth_zero_lag(v, rate_hz=rate, cutoff_hz=cutoff_hz)
                                for k, v in traj.positions_m.items()})


# --------------------------------------------------------------------------- marker roles and angles

def resolve_markers(traj: MarkerTrajectories, *, side: str, roles, marker_names: Mapping[str, str] | None = None
                    ) -> dict[str, str]:
    """Map each role (``hip``, ``knee``, ...) to a marker of ``traj``.

    Names tried for a role, in order: ``marker_names[role]``, then each alias in
    :data:`MARKER_ALIASES` as ``<side>_<alias>``, ``<s>_<alias>``,
    ``<s><alias>`` (``s`` = first letter of the side) and ``<alias>``.

    Raises
    ------
    MarkerError
        Naming the roles no marker was found for.
    """
    if side not in SIDES:
        raise MarkerError(f"side {side!r} is not right or left")
    given = {k: normalise_name(v) for k, v in (marker_names or {}).items()}
    unknown = sorted(set(given) - set(MARKER_ALIASES))
    if unknown:
        raise MarkerError(f"marker_names has unknown role(s) {', '.join(unknown)}; roles are "
                          f"{', '.join(MARKER_ALIASES)}")
    have = set(traj.marker_names)
    out, missing = {}, []
    for role in roles:
        if role in given:
            if given[role] not in have:
                raise MarkerError(f"{traj.source}: marker {given[role]!r} (given for {role}) is not in the file; "
                                  f"markers are {', '.join(traj.marker_names)}")
            out[role] = given[role]
            continue
        s = side[0]
        for alias in MARKER_ALIASES[role]:
            hit = next((c for c in (f"{side}_{alias}", f"{s}_{alias}", f"{s}{alias}", alias) if c in have), None)
            if hit:
                out[role] = hit
                break
        else:
            missing.append(role)
    if missing:
        raise MarkerError(f"{traj.source}: no marker found for {', '.join(missing)} ({side} side); markers are "
                          f"{', '.join(traj.marker_names)}; name them with marker_names={{role: marker}}")
    return out


def _line_angle_from_vertical(lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Anticlockwise angle (rad) of the lower->upper line from straight up."""
    d = upper - lower
    return np.arctan2(-d[:, 0], d[:, 1])


def _line_angle_from_horizontal(back: np.ndarray, front: np.ndarray) -> np.ndarray:
    """Anticlockwise angle (rad) of the back->front line from the forward horizontal."""
    d = front - back
    return np.arctan2(d[:, 1], d[:, 0])


def walking_direction(traj: MarkerTrajectories, names: Mapping[str, str]) -> float:
    """+1 when the subject faces +x (the foot's toe ahead of its heel), -1 when it faces -x.

    Uses the foot rather than the progression of the hip so that treadmill
    walking (no net progression) is handled too.
    """
    d = np.median(traj.marker(names["mt5"])[:, 0] - traj.marker(names["heel"])[:, 0])
    return 1.0 if d >= 0 else -1.0


def _mirrored(traj: MarkerTrajectories, direction: float) -> MarkerTrajectories:
    if direction > 0:
        return traj
    return traj.with_positions({k: v * np.array([-1.0, 1.0]) for k, v in traj.positions_m.items()})


@dataclass(frozen=True)
class SegmentAngles:
    """Absolute sagittal segment angles (rad, project convention) of the trunk, thigh and shank, and the foot line's angle.

    Attributes
    ----------
    trunk_rad, thigh_rad, shank_rad : ndarray, shape (N,)
    foot_line_rad : ndarray, shape (N,)
        The foot marker line's angle above the forward horizontal, rad (before the neutral offset).
    """

    trunk_rad: np.ndarray
    thigh_rad: np.ndarray
    shank_rad: np.ndarray
    foot_line_rad: np.ndarray


def segment_angles(traj: MarkerTrajectories, names: Mapping[str, str], *, shank_proximal: str = "knee",
                   foot_proximal: str = "heel") -> SegmentAngles:
    """Segment angles from resolved markers (``names``: role -> marker), walking mirrored to +x.

    Parameters
    ----------
    shank_proximal : {"knee", "fibula"}
        Upper marker of the shank line (the lower is the ankle).
    foot_proximal : {"heel", "ankle"}
        Rear marker of the foot line (the front is the 5th metatarsal).
    """
    if shank_proximal not in ("knee", "fibula"):
        raise MarkerError(f"shank_proximal {shank_proximal!r} is not knee or fibula")
    if foot_proximal not in ("heel", "ankle"):
        raise MarkerError(f"foot_proximal {foot_proximal!r} is not heel or ankle")
    tr = _mirrored(traj, walking_direction(traj, names))
    p = {role: tr.marker(m) for role, m in names.items()}
    return SegmentAngles(
        trunk_rad=_line_angle_from_vertical(p["hip"], p["trunk"]),
        thigh_rad=_line_angle_from_vertical(p["knee"], p["hip"]),
        shank_rad=_line_angle_from_vertical(p["ankle"], p[shank_proximal]),
        foot_line_rad=_line_angle_from_horizontal(p[foot_proximal], p["mt5"]),
    )


def sagittal_joint_angles(seg: SegmentAngles, *, foot_neutral_deg: float) -> dict[str, np.ndarray]:
    """Hip flexion, knee flexion and ankle dorsiflexion (deg, shape (N,)) from segment angles.

    ``foot_neutral_deg`` is the foot line's angle above horizontal (deg) when
    the foot is flat; the foot's segment angle is the line angle minus it.
    """
    foot = seg.foot_line_rad - foot_neutral_deg / DEG_PER_RAD
    j = joint_angles_from_segment_angles(seg.trunk_rad, seg.thigh_rad, seg.shank_rad, foot)
    return {f"{k}_deg": v * DEG_PER_RAD for k, v in j.items()}


# --------------------------------------------------------------------------- events

@dataclass(frozen=True)
class GaitEvent:
    """A gait event at a fraction of a frame.

    Attributes
    ----------
    name : str
        ``heel_strike`` or ``toe_off``.
    frame : float
        Frame number as in the file, interpolated between frames.
    time_s : float
    """

    name: str
    frame: float
    time_s: float


def _crossings(v: np.ndarray, level: float, *, upward: bool) -> np.ndarray:
    """Fractional sample indices where ``v`` crosses ``level`` (upward or downward)."""
    a, b = v[:-1] - level, v[1:] - level
    idx = np.nonzero((a < 0) & (b >= 0))[0] if upward else np.nonzero((a > 0) & (b <= 0))[0]
    return idx + a[idx] / (a[idx] - b[idx])


def detect_gait_events(traj: MarkerTrajectories, names: Mapping[str, str], *, toe_clearance_m: float,
                       heel_speed_fraction: float) -> tuple[tuple[GaitEvent, ...], tuple[GaitEvent, ...]]:
    """Heel strikes and toe-offs from filtered foot markers (method in the module docstring).

    Parameters
    ----------
    traj : MarkerTrajectories
        Filtered markers.
    names : mapping
        Role -> marker; needs ``hip``, ``heel``, ``mt5`` and ``toe``.
    toe_clearance_m : float
        Height (m) above its floor level that the toe marker must rise through at toe-off.
    heel_speed_fraction : float
        Heel strike when the heel's forward speed falls below this fraction of the walking speed.

    Returns
    -------
    (heel_strikes, toe_offs) : tuple of GaitEvent each, in time order
    """
    if not toe_clearance_m > 0:
        raise MarkerError(f"toe clearance must be > 0 m, got {toe_clearance_m!r}")
    if not 0 < heel_speed_fraction < 1:
        raise MarkerError(f"heel_speed_fraction must be between 0 and 1, got {heel_speed_fraction!r}")
    t, fr = traj.time_s, traj.frames
    direction = walking_direction(traj, names)
    heel_xy = traj.marker(names["heel"])
    heel = heel_xy[:, 1]
    toe = traj.marker(names["toe"])[:, 1]
    heel_vx = direction * np.gradient(heel_xy[:, 0], t)
    hip_x = direction * traj.marker(names["hip"])[:, 0]
    speed = (hip_x[-1] - hip_x[0]) / (t[-1] - t[0])
    if speed < 0.1:
        raise MarkerError(f"{traj.source}: the hip marker progresses at {speed:.2f} m/s; events need overground "
                          "walking (treadmill data: add the belt speed to x first)")
    lo, span = heel.min(), np.ptp(heel)
    if span < 0.02:
        raise MarkerError(f"{traj.source}: the heel marker rises by only {span * 100:.1f} cm; no stride found "
                          "(is this walking, and is the up axis right?)")
    interior = np.arange(1, heel.size - 1)
    is_peak = (heel[interior] >= heel[interior - 1]) & (heel[interior] > heel[interior + 1])
    peaks = interior[is_peak & (heel[interior] > lo + 0.5 * span)]
    slows = _crossings(heel_vx, heel_speed_fraction * speed, upward=False)

    def at(x):
        i = int(math.floor(x))
        f = x - i
        j = min(i + 1, t.size - 1)
        return fr[i] + f * (fr[j] - fr[i]), t[i] + f * (t[j] - t[i])

    strikes = []
    for k, pk in enumerate(peaks):
        nxt = peaks[k + 1] if k + 1 < len(peaks) else heel.size
        cand = [u for u in slows if pk < u < nxt]
        if cand:
            strikes.append(cand[0])
    floor = toe.min()
    rises = _crossings(toe, floor + toe_clearance_m, upward=True)
    offs = []
    for pk in peaks:
        before = [s for s in strikes if s < pk]
        start = before[-1] if before else -1.0
        cand = [r for r in rises if start < r < pk]
        if cand:
            offs.append(cand[-1])
    hs = tuple(GaitEvent("heel_strike", *map(float, at(x))) for x in strikes)
    to = tuple(GaitEvent("toe_off", *map(float, at(x))) for x in offs)
    return hs, to


# --------------------------------------------------------------------------- pipeline

@dataclass(frozen=True)
class MarkerGaitResult:
    """One time-normalised stride from marker data, with what produced it.

    Attributes
    ----------
    source : str
    side : str
    markers_used : mapping of str to str
        Role -> marker name.
    cutoff_hz : float
        Low-pass cut-off of the zero-lag filter, Hz.
    filtered : MarkerTrajectories
        The filtered markers (file coordinates, not mirrored).
    time_s : ndarray, shape (N,)
    joint_angles_deg : mapping of str to ndarray, shape (N,)
        ``hip_flexion_deg``, ``knee_flexion_deg``, ``ankle_dorsiflexion_deg`` at every frame.
    foot_neutral_deg : float
        The foot line's angle above horizontal taken as foot flat, deg.
    heel_strikes, toe_offs : tuple of GaitEvent
        Every event found in the record.
    stride : (GaitEvent, GaitEvent)
        The heel strikes that start and end the normalised stride.
    percent_stride : ndarray, shape (P,)
        0 to 100 %.
    stride_angles_deg : mapping of str to ndarray, shape (P,)
        The joint angles at ``percent_stride``.
    """

    source: str
    side: str
    markers_used: Mapping[str, str]
    cutoff_hz: float
    filtered: MarkerTrajectories
    time_s: np.ndarray
    joint_angles_deg: Mapping[str, np.ndarray]
    foot_neutral_deg: float
    heel_strikes: tuple
    toe_offs: tuple
    stride: tuple
    percent_stride: np.ndarray
    stride_angles_deg: Mapping[str, np.ndarray]

    @property
    def stride_time_s(self) -> float:
        return self.stride[1].time_s - self.stride[0].time_s

    def toe_off_percent(self) -> float | None:
        """Toe-off within the stride, % of stride (``None`` if none was found in it)."""
        for e in self.toe_offs:
            if self.stride[0].time_s < e.time_s < self.stride[1].time_s:
                return 100.0 * (e.time_s - self.stride[0].time_s) / self.stride_time_s
        return None

    def to_csv_text(self) -> str:
        """The gait-table CSV (see :func:`write_gait_table`)."""
        s0, s1 = self.stride
        lines = [
            f"# gait table from markers: {self.source} ({self.side} side)",
            f"# stride_time_s = {self.stride_time_s:.4f}",
            f"# stride: heel strike at frame {s0.frame:.2f} (t = {s0.time_s:.4f} s) to frame {s1.frame:.2f} "
            f"(t = {s1.time_s:.4f} s)",
            f"# toe_off_percent = {self.toe_off_percent():.1f}" if self.toe_off_percent() is not None
            else "# toe_off_percent = unknown",
            f"# processing: zero-lag 4th-order Butterworth low-pass at {self.cutoff_hz:g} Hz; "
            f"foot neutral (flat) line angle {self.foot_neutral_deg:.2f} deg",
            "# markers: " + ", ".join(f"{k}={v}" for k, v in self.markers_used.items()),
            ",".join(("percent_stride",) + JOINT_COLUMNS),
        ]
        for i, p in enumerate(self.percent_stride):
            lines.append(",".join([f"{p:g}"] + [f"{self.stride_angles_deg[c][i]:.4f}" for c in JOINT_COLUMNS]))
        return "\n".join(lines) + "\n"


def gait_table_from_markers(traj: MarkerTrajectories, *, side: str = "right", cutoff_hz: float = 6.0,
                            marker_names: Mapping[str, str] | None = None, shank_proximal: str = "knee",
                            foot_proximal: str = "heel", foot_neutral_deg: float | str = "flat",
                            toe_clearance_m: float = 0.01, heel_speed_fraction: float = 0.3,
                            step_pct: float = 2.0) -> MarkerGaitResult:
    """Marker trajectories -> one stride of hip, knee and ankle angles against percent of stride.

    Parameters
    ----------
    traj : MarkerTrajectories
        Raw (unfiltered) markers; needs trunk (rib cage), hip, knee, ankle,
        heel, 5th metatarsal and toe markers of ``side`` (fibula if
        ``shank_proximal="fibula"``).
    side : {"right", "left"}
        Which leg's markers to use (prefix of the marker names).
    cutoff_hz : float
        Cut-off (Hz) of the zero-lag 4th-order Butterworth low-pass (Winter: 6 Hz).
    marker_names : mapping of role to marker name, optional
        Overrides for the marker lookup (see :func:`resolve_markers`).
    shank_proximal : {"knee", "fibula"}
    foot_proximal : {"heel", "ankle"}
        Rear marker of the foot line to the 5th metatarsal.
    foot_neutral_deg : float or "flat"
        The foot line's angle above horizontal (deg) when the foot is flat;
        ``"flat"`` measures it as the median over 15-30 % of the stride.
    toe_clearance_m : float
        Toe-off threshold above the toe's floor height, m.
    heel_speed_fraction : float
        Heel-strike threshold on the heel's forward speed, as a fraction of the walking speed.
    step_pct : float
        Spacing of the output, % of stride (must divide 100).

    Returns
    -------
    MarkerGaitResult

    Raises
    ------
    MarkerError
        Missing markers, too few frames, no complete stride, bad options.
    """
    n_steps = 100.0 / step_pct
    if not (step_pct > 0 and abs(n_steps - round(n_steps)) < 1e-9 and round(n_steps) >= 10):
        raise MarkerError(f"step_pct {step_pct!r} must divide 100 into at least 10 steps (e.g. 2)")
    roles = ("trunk", "hip", "knee", "ankle", "heel", "mt5", "toe") + (("fibula",) if shank_proximal == "fibula" else ())
    names = resolve_markers(traj, side=side, roles=roles, marker_names=marker_names)
    filt = filter_markers(traj.with_positions({names[r]: traj.marker(names[r]) for r in roles}), cutoff_hz=cutoff_hz)
    strikes, offs = detect_gait_events(filt, names, toe_clearance_m=toe_clearance_m,
                                       heel_speed_fraction=heel_speed_fraction)
    if len(strikes) < 2:
        raise MarkerError(f"{traj.source}: no complete stride found ({len(strikes)} heel strike(s) detected); "
                          "give a record from one heel strike past the next of the same foot")
    s0, s1 = strikes[0], strikes[1]
    seg = segment_angles(filt, names, shank_proximal=shank_proximal, foot_proximal=foot_proximal)
    t = filt.time_s
    duration = s1.time_s - s0.time_s
    if foot_neutral_deg == "flat":
        lo, hi = (s0.time_s + f / 100.0 * duration for f in FOOT_FLAT_WINDOW_PCT)
        window = (t >= lo) & (t <= hi)
        if np.count_nonzero(window) < 2:
            raise MarkerError(f"{traj.source}: too few frames in foot flat to find the foot's neutral angle; "
                              "give foot_neutral_deg")
        neutral = float(np.median(seg.foot_line_rad[window]) * DEG_PER_RAD)
    elif isinstance(foot_neutral_deg, (int, float)) and math.isfinite(foot_neutral_deg):
        neutral = float(foot_neutral_deg)
    else:
        raise MarkerError(f"foot_neutral_deg {foot_neutral_deg!r} must be a number (deg) or 'flat'")
    angles = sagittal_joint_angles(seg, foot_neutral_deg=neutral)
    pct = np.linspace(0.0, 100.0, int(round(n_steps)) + 1)
    t_out = s0.time_s + pct / 100.0 * duration
    stride_angles = {c: CubicSpline(t, angles[c])(t_out) for c in JOINT_COLUMNS}
    return MarkerGaitResult(
        source=traj.source, side=side, markers_used=FrozenMap(dict(names)), cutoff_hz=float(cutoff_hz),
        filtered=filt, time_s=t, joint_angles_deg=FrozenMap(angles), foot_neutral_deg=neutral,
        heel_strikes=strikes, toe_offs=offs, stride=(s0, s1), percent_stride=pct,
        stride_angles_deg=FrozenMap(stride_angles))


def write_gait_table(result: MarkerGaitResult, path) -> None:
    """Write the stride as a gait-table CSV (read by :func:`gaitladder.reference.gait_table.load_gait_table`).

    Columns ``percent_stride`` (%), ``hip_flexion_deg``, ``knee_flexion_deg``,
    ``ankle_dorsiflexion_deg`` (deg, + flexion / dorsiflexion); ``#`` lines
    give the source, ``stride_time_s = <s>``, the events and the processing.
    Written atomically (temporary file in the same folder, then renamed).
    """
    text = result.to_csv_text()
    with atomic_path(path, suffix=".csv") as tmp, open(tmp, "w", newline="") as fh:
        fh.write(text)


__all__ = [
    "MarkerError", "MarkerTrajectories", "GaitEvent", "MarkerGaitResult", "SegmentAngles",
    "read_winter_table", "read_marker_csv", "read_trc", "read_c3d", "read_markers",
    "butterworth_zero_lag", "filter_markers", "resolve_markers", "segment_angles", "sagittal_joint_angles",
    "detect_gait_events", "gait_table_from_markers", "write_gait_table", "walking_direction", "normalise_name",
]
