"""Reference gait data: Winter's 1991 natural-cadence table (or a user's table of the same format) and its conversion to each model's reference.

The table gives one stride of joint angles (deg), GRF (N/kg) and joint moments
(N*m/kg, + extensor/plantarflexor) against percent of stride from heel strike.
For a model the reference is converted as the paper does:

* segment angles from joint angles with the HAT vertical
  (:func:`gaitladder.conventions.segment_angles_from_joint_angles`); the Model 1
  leg angle is that of the ankle-to-hip line;
* the swing leg is the same curves shifted by 50 % of the stride;
* angular velocities are the time derivative of a cubic spline through the
  stride, wrapped periodically so the window edges are interior;
* moments into the project's convention times body mass; GRF in % body weight.

Timing: ``paper`` maps single support, taken as 10 %-50 % of the stride (40 %,
from contralateral toe-off), onto 0.36 s as the paper does; ``natural`` uses
the table's own stride time (Winter: 1.1396 s, so 0.456 s).
"""
from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
import csv
import math
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

from gaitladder.conventions import DEG_PER_RAD, GRAVITY_MPS2, segment_angles_from_joint_angles, winter_moment_to_model
from gaitladder.model.description import ModelDescription

WINTER_STRIDE_TIME_S = 1.1396
"""Winter's (1991) natural-cadence stride duration, s."""
SINGLE_SUPPORT_START_PCT = 10.0
"""Contralateral toe-off, % of stride: start of the single-support window."""
SINGLE_SUPPORT_END_PCT = 50.0
"""Contralateral heel strike, % of stride: end of the single-support window."""
PAPER_DURATION_S = 0.36
"""The paper's simulated single-support duration, s."""
TIMINGS = ("paper", "natural")

REQUIRED_COLUMNS = ("percent_stride", "hip_flexion_deg", "knee_flexion_deg", "ankle_dorsiflexion_deg")
OPTIONAL_COLUMNS = (
    "hip_flexion_sd_deg", "knee_flexion_sd_deg", "ankle_dorsiflexion_sd_deg",
    "grf_anterior_N_per_kg", "grf_vertical_N_per_kg", "grf_vertical_sd_N_per_kg",
    "hip_extensor_moment_Nm_per_kg", "knee_extensor_moment_Nm_per_kg", "ankle_plantarflexor_moment_Nm_per_kg",
)
_MOMENT_COLUMN = {"hip_flexion": "hip_extensor_moment_Nm_per_kg", "knee_flexion": "knee_extensor_moment_Nm_per_kg",
                  "ankle_dorsiflexion": "ankle_plantarflexor_moment_Nm_per_kg"}


class ReferenceError(ValueError):
    """A reference table that cannot be used; the message names the problem and the fix."""


@dataclass(frozen=True)
class GaitTable:
    """One stride of gait curves.

    Attributes
    ----------
    source : str
        Where the table came from (file path or ``winter1991``).
    columns : dict of str to ndarray, shape (P,)
        ``percent_stride`` (%), angles (deg), GRF (N/kg), moments (N*m/kg); NaN = unknown.
    stride_time_s : float
        Duration of the stride, s.
    """

    source: str
    columns: dict
    stride_time_s: float

    def has(self, column: str) -> bool:
        return column in self.columns and np.any(np.isfinite(self.columns[column]))


def load_winter1991() -> GaitTable:
    """Winter's 1991 natural-cadence table, shipped with the package."""
    text = resources.files("gaitladder").joinpath("data/winter1991_natural_cadence.csv").read_text()
    return parse_gait_table(text.splitlines(), source="winter1991", stride_time_s=WINTER_STRIDE_TIME_S)


def load_gait_table(path, *, stride_time_s: float | None = None) -> GaitTable:
    """A user's gait table (CSV in the Winter column format; see the README). Raises ReferenceError.

    The stride time (s) is ``stride_time_s`` if given, else a ``# stride_time_s = ...``
    comment in the file, else Winter's 1.1396 s.
    """
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            lines = fh.read().splitlines()
    except OSError as exc:
        raise ReferenceError(f"cannot read reference file {path}: {exc.strerror}; check the path") from None
    if stride_time_s is None:
        stride_time_s = _stride_time_comment(lines, path)
    return parse_gait_table(lines, source=str(Path(path).resolve()),
                            stride_time_s=WINTER_STRIDE_TIME_S if stride_time_s is None else stride_time_s)


def _stride_time_comment(lines, path) -> float | None:
    """The stride time (s) from a ``# stride_time_s = 0.98`` comment line, if the file has one."""
    for line in lines:
        text = line.strip()
        if text.startswith("#") and "stride_time_s" in text and "=" in text:
            try:
                return float(text.split("=", 1)[1].split()[0])
            except (ValueError, IndexError):
                raise ReferenceError(f"reference {path}: cannot read the stride time in {text!r}; "
                                     "write it as '# stride_time_s = 1.05'") from None
    return None


def parse_gait_table(lines, *, source: str, stride_time_s: float) -> GaitTable:
    """Parse and validate CSV lines of a gait table. Raises ReferenceError naming the problem."""
    rows = list(csv.reader(line for line in lines if line.strip() and not line.startswith("#")))
    if not rows:
        raise ReferenceError(f"reference {source} is empty; give a CSV with columns {', '.join(REQUIRED_COLUMNS)}")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise ReferenceError(f"reference {source} lacks column(s) {', '.join(missing)}; "
                             f"required: {', '.join(REQUIRED_COLUMNS)}")
    unknown = [c for c in header if c not in REQUIRED_COLUMNS + OPTIONAL_COLUMNS]
    if unknown:
        raise ReferenceError(f"reference {source} has unknown column(s) {', '.join(unknown)}; "
                             f"allowed: {', '.join(REQUIRED_COLUMNS + OPTIONAL_COLUMNS)}")
    data = {h: [] for h in header}
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise ReferenceError(f"reference {source} line {i} has {len(row)} fields, the header has {len(header)}")
        for h, v in zip(header, row):
            v = v.strip()
            try:
                data[h].append(float(v) if v else math.nan)
            except ValueError:
                raise ReferenceError(f"reference {source} line {i}: {h} = {v!r} is not a number") from None
    cols = {h: np.asarray(v, dtype=float) for h, v in data.items()}
    _validate(cols, source, stride_time_s)
    return GaitTable(source=source, columns=cols, stride_time_s=float(stride_time_s))


def _validate(cols, source, stride_time_s):
    pct = cols["percent_stride"]
    if pct.size < 10:
        raise ReferenceError(f"reference {source} has {pct.size} rows; give at least 10 samples over the stride")
    if not np.all(np.isfinite(pct)) or np.any(np.diff(pct) <= 0):
        raise ReferenceError(f"reference {source}: percent_stride must increase strictly, without gaps or NaN")
    if pct[0] > 0.0 + 1e-9 or pct[-1] < 100.0 - 1e-9 or pct[-1] > 100.0 + 1e-9:
        raise ReferenceError(f"reference {source}: percent_stride must run from 0 to 100 "
                             f"(got {pct[0]:g} to {pct[-1]:g})")
    for c in REQUIRED_COLUMNS[1:]:
        if not np.all(np.isfinite(cols[c])):
            raise ReferenceError(f"reference {source}: {c} has empty or NaN values; fill every row")
    span = max(np.ptp(cols[c]) for c in REQUIRED_COLUMNS[1:])
    if span < 5.0:
        raise ReferenceError(f"reference {source}: joint angles vary by at most {span:.2f} over the stride; "
                             "they look like radians: give degrees")
    if not (isinstance(stride_time_s, (int, float)) and 0.3 <= stride_time_s <= 3.0):
        raise ReferenceError(f"stride time {stride_time_s!r} s is implausible; give the stride duration in s "
                             "(0.3-3)")


@dataclass(frozen=True)
class ModelReference:
    """A model's reference over single support.

    Attributes
    ----------
    model : ModelDescription
    timing : str
        ``paper`` or ``natural``.
    duration_s : float
    percent_start, percent_end : float
        Window in % of the stance leg's stride.
    t_s : ndarray, shape (N,)
        Sample times (1 ms), s.
    angles_rad, velocities_rps : ndarray, shape (N, S)
        Every segment of the model, in ``model.segment_names`` order.
    moments_nm : ndarray, shape (N, m)
        Project convention, ``model.moment_joints`` order (NaN where the table has none).
    grf_bw_pct : ndarray, shape (N, 2)
        Ground reaction force (x, y), % body weight (NaN where the table has none).
    joint_angles_deg : dict of str to ndarray, shape (N,)
        ``stance_hip_flexion`` etc.: Winter's joint angles in the window.
    joint_angle_sd_deg : dict of str to ndarray, shape (N,)
        Their SD where known, NaN elsewhere.
    grf_y_sd_bw_pct : ndarray, shape (N,)
        SD of the vertical GRF where known.
    source : str
    moments_source : str
        Where ``moments_nm`` came from: ``table``, or ``inverse dynamics`` when the
        table has no joint moments (the model's Newton-Euler inverse dynamics of the
        reference kinematics, with locked segments held at their locked angle).
    """

    model: ModelDescription
    timing: str
    duration_s: float
    percent_start: float
    percent_end: float
    t_s: np.ndarray
    angles_rad: np.ndarray
    velocities_rps: np.ndarray
    moments_nm: np.ndarray
    grf_bw_pct: np.ndarray
    joint_angles_deg: dict
    joint_angle_sd_deg: dict
    grf_y_sd_bw_pct: np.ndarray
    source: str
    moments_source: str
    _splines: dict

    def at(self, t_s):
        """Angles (rad), velocities (rad/s) and moments (N*m) at times ``t_s``: arrays (len(t), S), (len(t), S), (len(t), m)."""
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        return self._splines["angles"](t), self._splines["velocities"](t), self._splines["moments"](t)

    def initial_state(self, phase: str | None = None):
        """The reference angles and velocities at t = 0 of the free segments of ``phase`` (default: the first)."""
        from gaitladder.simulation.simulator import InitialState
        phase = phase or self.model.phases[0].name
        names = self.model.segment_names
        free = self.model.free_segments(phase)
        ang, vel = self.angles_rad[0], self.velocities_rps[0]
        return InitialState(angles_rad={s: float(ang[names.index(s)]) for s in free},
                            velocities_rps={s: float(vel[names.index(s)]) for s in free})


def _periodic_spline(pct, values):
    """Cubic spline over the stride, extended one stride each side so a window edge is interior."""
    keep = pct < 100.0 - 1e-9  # the 100 % row is the next stride's 0 %
    p, v = pct[keep], values[keep]
    p3 = np.concatenate([p - 100.0, p, p + 100.0])
    v3 = np.concatenate([v, v, v])
    return CubicSpline(p3, v3, bc_type="not-a-knot")


def model_reference(model: ModelDescription, *, table: GaitTable | None = None, timing: str = "paper",
                    sample_interval_s: float = 0.001) -> ModelReference:
    """Convert ``table`` (default Winter 1991) into ``model``'s reference over single support."""
    if timing not in TIMINGS:
        raise ReferenceError(f"unknown timing {timing!r}; choose paper or natural")
    if model.mass_kg is None:
        raise ReferenceError(f"model {model.name} has no body mass; build it with mass_kg and height_m")
    table = table or load_winter1991()
    window = SINGLE_SUPPORT_END_PCT - SINGLE_SUPPORT_START_PCT
    duration = PAPER_DURATION_S if timing == "paper" else table.stride_time_s * window / 100.0
    pct_per_s = window / duration
    n = int(math.floor(duration / sample_interval_s + 1e-9))
    t = np.arange(n + 1) * sample_interval_s
    if duration - t[-1] > 1e-12:  # the simulator's grid: every interval, and the end point
        t = np.append(t, duration)
    pct = SINGLE_SUPPORT_START_PCT + pct_per_s * t
    cols = table.columns
    spl = {c: _periodic_spline(cols["percent_stride"], cols[c]) for c in REQUIRED_COLUMNS[1:]}

    def joint(name, shift, deriv=0):
        """Joint angle (deg) or its time derivative (deg/s^k) at window times, for the leg shifted by ``shift`` %."""
        return spl[f"{name}_deg"](pct + shift, deriv) * pct_per_s ** deriv

    seg_deg = {}
    for leg, shift in (("stance", 0.0), ("swing", 50.0)):
        for k in (0, 1):
            angles = segment_angles_from_joint_angles(joint("hip_flexion", shift, k), joint("knee_flexion", shift, k),
                                                      joint("ankle_dorsiflexion", shift, k), hat=0.0)
            for part, v in angles.items():
                seg_deg[(f"{leg}_{part}", k)] = v
    seg_deg[("hat", 0)] = np.zeros_like(t)
    seg_deg[("hat", 1)] = np.zeros_like(t)
    seg_deg[("stance_leg", 0)], seg_deg[("stance_leg", 1)] = _leg_angle(model, seg_deg, t)

    names = model.segment_names
    angles = np.column_stack([seg_deg[(s, 0)] for s in names]) / DEG_PER_RAD
    velocities = np.column_stack([seg_deg[(s, 1)] for s in names]) / DEG_PER_RAD
    moments = _moments(model, table, pct)
    moments_source = "table"
    if moments.size and not np.all(np.isfinite(moments)):
        moments = _inverse_dynamics_moments(model, t, angles, velocities, moments)
        moments_source = "inverse dynamics"
    grf = np.column_stack([_column_at(table, "grf_anterior_N_per_kg", pct),
                           _column_at(table, "grf_vertical_N_per_kg", pct)]) / GRAVITY_MPS2 * 100.0
    jangles, jsd = {}, {}
    for leg, shift in (("stance", 0.0), ("swing", 50.0)):
        for name in ("hip_flexion", "knee_flexion", "ankle_dorsiflexion"):
            jangles[f"{leg}_{name}"] = joint(name, shift)
            jsd[f"{leg}_{name}"] = _column_at(table, f"{name}_sd_deg", pct + shift, allow_gaps=True)
    grf_sd = _column_at(table, "grf_vertical_sd_N_per_kg", pct, allow_gaps=True) / GRAVITY_MPS2 * 100.0
    splines = {
        "angles": CubicSpline(t, angles, axis=0),
        "velocities": CubicSpline(t, velocities, axis=0),
        "moments": CubicSpline(t, moments, axis=0),
    }
    return ModelReference(
        model=model, timing=timing, duration_s=duration, percent_start=SINGLE_SUPPORT_START_PCT,
        percent_end=SINGLE_SUPPORT_END_PCT, t_s=t, angles_rad=angles, velocities_rps=velocities,
        moments_nm=moments, grf_bw_pct=grf, joint_angles_deg=jangles, joint_angle_sd_deg=jsd,
        grf_y_sd_bw_pct=grf_sd, source=table.source, moments_source=moments_source, _splines=splines)


def _inverse_dynamics_moments(model, t, angles, velocities, moments):
    """Fill unknown moment columns (N*m) with the model's inverse dynamics of the reference kinematics."""
    from gaitladder.dynamics.inverse import inverse_dynamics
    phase = model.phases[0]
    ang, vel = angles.copy(), velocities.copy()
    for seg, value in phase.locked_rad.items():  # e.g. the stance foot held flat
        i = model.segment_names.index(seg)
        ang[:, i], vel[:, i] = value, 0.0
    acc = np.gradient(vel, t, axis=0)
    ids = inverse_dynamics(model, ang, vel, acc, phase=phase.name).moments_nm
    return np.where(np.isfinite(moments), moments, ids)


def _leg_angle(model, seg_deg, t):
    """Model 1 leg angle (deg) and rate (deg/s): the ankle-to-hip line, from the thigh and shank angles."""
    if "stance_leg" not in model.segment_names:
        return np.zeros_like(t), np.zeros_like(t)
    leg = model.segment("stance_leg")
    hip_y = leg.points_m["hip"][1] - leg.points_m["ankle"][1]
    knee_y = leg.points_m["knee"][1] - leg.points_m["ankle"][1]
    l_s, l_t = knee_y, hip_y - knee_y
    ts, tt = seg_deg[("stance_shank", 0)] / DEG_PER_RAD, seg_deg[("stance_thigh", 0)] / DEG_PER_RAD
    from gaitladder.dynamics.kinematics import rotate
    (sx, sy), (tx, ty) = rotate(ts, (0.0, l_s)), rotate(tt, (0.0, l_t))  # ankle -> knee -> hip
    x, y = sx + tx, sy + ty
    ang = np.arctan2(-x, y) * DEG_PER_RAD
    rate = CubicSpline(t, ang)(t, 1)
    return ang, rate


def _column_at(table, column, pct, allow_gaps=False):
    if not table.has(column):
        return np.full_like(pct, np.nan)
    v = table.columns[column]
    if allow_gaps and not np.all(np.isfinite(v)):
        # SDs with unknown entries: interpolate linearly, NaN where a neighbour is unknown.
        p = table.columns["percent_stride"]
        return np.interp(np.mod(pct, 100.0), p, v)
    return _periodic_spline(table.columns["percent_stride"], v)(pct)


def _moments(model, table, pct):
    from gaitladder.conventions import ANATOMICAL_SIGN
    out = []
    mass = model.mass_kg
    for j in model.moment_joints:
        anatomical, _ = ANATOMICAL_SIGN[j]
        shift = 50.0 if j.startswith("swing") else 0.0
        w = _column_at(table, _MOMENT_COLUMN[anatomical], pct + shift)
        out.append(winter_moment_to_model(j, w * mass))
    return np.column_stack(out) if out else np.zeros((pct.size, 0))


def reference_from_trajectory(model: ModelDescription, *, t_s, angles_rad, velocities_rps, moments_nm,
                              grf_bw_pct=None, source: str = "synthetic") -> ModelReference:
    """A reference made from a known trajectory (e.g. a simulation), for synthetic-truth fits.

    Parameters
    ----------
    model : ModelDescription
    t_s : ndarray, shape (N,)
        From 0 to the duration, s.
    angles_rad, velocities_rps : ndarray, shape (N, S)
        Every segment of ``model``, in ``model.segment_names`` order.
    moments_nm : ndarray, shape (N, m)
    grf_bw_pct : ndarray, shape (N, 2), optional
    source : str
    """
    t = np.asarray(t_s, dtype=float)
    if abs(t[0]) > 1e-12 or np.any(np.diff(t) <= 0):
        raise ReferenceError("a trajectory reference needs strictly increasing times from 0 s")
    grf = np.full((t.size, 2), np.nan) if grf_bw_pct is None else np.asarray(grf_bw_pct, dtype=float)
    nan = np.full(t.size, np.nan)
    splines = {"angles": CubicSpline(t, angles_rad, axis=0), "velocities": CubicSpline(t, velocities_rps, axis=0),
               "moments": CubicSpline(t, moments_nm, axis=0)}
    return ModelReference(
        model=model, timing=source, duration_s=float(t[-1]), percent_start=math.nan, percent_end=math.nan,
        t_s=t, angles_rad=np.asarray(angles_rad, dtype=float), velocities_rps=np.asarray(velocities_rps, dtype=float),
        moments_nm=np.asarray(moments_nm, dtype=float), grf_bw_pct=grf, joint_angles_deg={}, joint_angle_sd_deg={},
        grf_y_sd_bw_pct=nan, source=source, moments_source="trajectory", _splines=splines)
