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
from gaitladder.errors import GaitTableError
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
#: Gait-trial columns (:mod:`gaitladder.reference.trial.format`): the other leg, each foot's GRF and COP, the trunk.
TRIAL_COLUMNS = (
    "contralateral_hip_flexion_deg", "contralateral_knee_flexion_deg", "contralateral_ankle_dorsiflexion_deg",
    "contralateral_hip_extensor_moment_Nm_per_kg", "contralateral_knee_extensor_moment_Nm_per_kg",
    "contralateral_ankle_plantarflexor_moment_Nm_per_kg",
    "contralateral_grf_anterior_N_per_kg", "contralateral_grf_vertical_N_per_kg",
    "cop_x_m", "contralateral_cop_x_m", "trunk_angle_deg",
)
OPTIONAL_COLUMNS = OPTIONAL_COLUMNS + TRIAL_COLUMNS
_MOMENT_COLUMN = {"hip_flexion": "hip_extensor_moment_Nm_per_kg", "knee_flexion": "knee_extensor_moment_Nm_per_kg",
                  "ankle_dorsiflexion": "ankle_plantarflexor_moment_Nm_per_kg"}


def __getattr__(name):
    # The former name of GaitTableError, for modules not yet updated; looked up lazily so it never shadows the
    # builtin ReferenceError inside this module.
    if name == "ReferenceError":
        return GaitTableError
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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
    """A user's gait table (CSV in the Winter column format; see the README). Raises GaitTableError.

    The stride time (s) is ``stride_time_s`` if given, else a ``# stride_time_s = ...``
    comment in the file, else Winter's 1.1396 s.
    """
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            lines = fh.read().splitlines()
    except UnicodeDecodeError:
        raise GaitTableError(f"reference file {path} is not a text file (not UTF-8); give a CSV gait table "
                             "(see the README)") from None
    except IsADirectoryError:
        raise GaitTableError(f"reference file {path} is a directory; give the path of a CSV gait table") from None
    except OSError as exc:
        raise GaitTableError(f"cannot read reference file {path}: {exc.strerror}; check the path") from None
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
                raise GaitTableError(f"reference {path}: cannot read the stride time in {text!r}; "
                                     "write it as '# stride_time_s = 1.05'") from None
    return None


def parse_gait_table(lines, *, source: str, stride_time_s: float) -> GaitTable:
    """Parse and validate CSV lines of a gait table. Raises GaitTableError naming the problem."""
    rows = list(csv.reader(line for line in lines if line.strip() and not line.startswith("#")))
    if not rows:
        raise GaitTableError(f"reference {source} is empty; give a CSV with columns {', '.join(REQUIRED_COLUMNS)}")
    header = [h.strip() for h in rows[0]]
    dupes = sorted({h for h in header if header.count(h) > 1})
    if dupes:
        raise GaitTableError(f"reference {source} has duplicate column(s) {', '.join(dupes)}; give each column once")
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise GaitTableError(f"reference {source} lacks column(s) {', '.join(missing)}; "
                             f"give the required columns {', '.join(REQUIRED_COLUMNS)}")
    unknown = [c for c in header if c not in REQUIRED_COLUMNS + OPTIONAL_COLUMNS]
    if unknown:
        raise GaitTableError(f"reference {source} has unknown column(s) {', '.join(unknown)}; "
                             f"use only {', '.join(REQUIRED_COLUMNS + OPTIONAL_COLUMNS)}")
    data = {h: [] for h in header}
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise GaitTableError(f"reference {source} line {i} has {len(row)} fields, the header has {len(header)}; "
                                 "give one value per column")
        for h, v in zip(header, row):
            v = v.strip()
            try:
                data[h].append(float(v) if v else math.nan)
            except ValueError:
                raise GaitTableError(f"reference {source} line {i}: {h} = {v!r} is not a number; "
                                     "give numbers (empty for unknown)") from None
            bound = _column_range(h)
            if bound is not None and math.isfinite(data[h][-1]):  # NaN (unknown) is judged per column below
                bound.check(data[h][-1], where=f"reference {source} line {i}: {h}: ")
    cols = {h: np.asarray(v, dtype=float) for h, v in data.items()}
    _validate(cols, source, stride_time_s)
    return GaitTable(source=source, columns=cols, stride_time_s=float(stride_time_s))


def _column_range(column: str):
    """The plausible range (:mod:`gaitladder.storage.limits`) of a gait-table column's values (None: unchecked)."""
    from gaitladder.storage import limits
    if column.endswith("_sd_deg"):
        return limits.GAIT_ANGLE_SD_DEG
    if column.endswith("_deg"):
        return limits.GAIT_ANGLE_DEG
    if "_N_per_kg" in column:
        return limits.GRF_N_PER_KG
    if "_moment_Nm_per_kg" in column:
        return limits.MOMENT_NM_PER_KG
    if column.endswith("_m"):
        return limits.GROUND_POSITION_M
    return None


def _validate(cols, source, stride_time_s):
    pct = cols["percent_stride"]
    if pct.size < 10:
        raise GaitTableError(f"reference {source} has {pct.size} rows; give at least 10 samples over the stride")
    if not np.all(np.isfinite(pct)) or np.any(np.diff(pct) <= 0):
        raise GaitTableError(f"reference {source}: percent_stride must increase strictly; give one finite value per row")
    if pct[0] > 0.0 + 1e-9 or pct[-1] < 100.0 - 1e-9 or pct[-1] > 100.0 + 1e-9:
        raise GaitTableError(f"reference {source}: percent_stride must run from 0 to 100 "
                             f"(got {pct[0]:g} to {pct[-1]:g}); give one whole stride from heel strike")
    for c in REQUIRED_COLUMNS[1:]:
        if not np.all(np.isfinite(cols[c])):
            raise GaitTableError(f"reference {source}: {c} has empty or NaN values; fill every row")
    span = max(np.ptp(cols[c]) for c in REQUIRED_COLUMNS[1:])
    if span < 5.0:
        raise GaitTableError(f"reference {source}: joint angles vary by at most {span:.2f} over the stride; "
                             "they look like radians: give degrees")
    if not (isinstance(stride_time_s, (int, float)) and 0.3 <= stride_time_s <= 3.0):
        raise GaitTableError(f"stride time {stride_time_s!r} s is implausible; give the stride duration in s "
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
    foot_grf_bw_pct : mapping of str to ndarray (N, 2), or None
        Each foot segment's own GRF (x, y), % body weight, for a model with both
        feet on the ground (Model 6: the stance foot is the table's leg, the
        swing foot the same curves shifted by 50 %); ``grf_bw_pct`` is then their
        sum. None for Models 1-5.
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
    foot_grf_bw_pct: dict | None = None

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
        if self.model.root == "free":
            return self._contact_initial_state(phase)
        return InitialState(angles_rad={s: float(ang[names.index(s)]) for s in free},
                            velocities_rps={s: float(vel[names.index(s)]) for s in free})

    def _contact_initial_state(self, phase: str):
        """A free base's start: the reference pose moved the least onto the phase's contacts, at rest there.

        The root joint starts at x = 0 and the height that puts the contacts on
        the ground; the angles change by the least-norm correction that puts
        every contact at y = 0 (:func:`gaitladder.simulation.state.consistent_state`),
        the velocities by the projection that stops the contacts.
        """
        from gaitladder.dynamics.lagrange import derive
        from gaitladder.simulation.simulator import InitialState
        from gaitladder.simulation.state import consistent_state
        eq = derive(self.model, phase)
        names = self.model.segment_names
        ang, vel = self.angles_rad[0], self.velocities_rps[0]
        q = np.array([0.0 if c in ("root_x", "root_y") else ang[names.index(c)] for c in eq.coordinates])
        qd = np.array([0.0 if c in ("root_x", "root_y") else vel[names.index(c)] for c in eq.coordinates])
        if "root_y" in eq.coordinates and eq.contacts:  # first the height alone, then the least-norm correction
            pos, _ = eq.constraint_residuals_fn(q, qd, np.zeros(2 * len(eq.contacts)))
            q[eq.coordinates.index("root_y")] -= float(np.asarray(pos).ravel()[1])
        if eq.contacts:
            q, qd = consistent_state(eq, q, qd)
        return InitialState(angles_rad=dict(zip(eq.coordinates, map(float, q))),
                            velocities_rps=dict(zip(eq.coordinates, map(float, qd))))


def _periodic_spline(pct, values):
    """Cubic spline over the stride, extended one stride each side so a window edge is interior."""
    keep = pct < 100.0 - 1e-9  # the 100 % row is the next stride's 0 %
    p, v = pct[keep], values[keep]
    p3 = np.concatenate([p - 100.0, p, p + 100.0])
    v3 = np.concatenate([v, v, v])
    return CubicSpline(p3, v3, bc_type="not-a-knot")


HALF_STRIDE_PCT = (0.0, 50.0)
"""Model 6's window, % of the stance leg's stride: its heel strike to the other heel strike (closed by the swap)."""


def reference_window_pct(model: ModelDescription) -> tuple[float, float]:
    """The window of ``model``'s reference, % of stride: single support, or the half stride of a swap model."""
    if model.swap_pairs:
        return HALF_STRIDE_PCT
    return SINGLE_SUPPORT_START_PCT, SINGLE_SUPPORT_END_PCT


def model_reference(model: ModelDescription, *, table: GaitTable | None = None, timing: str = "paper",
                    sample_interval_s: float = 0.001) -> ModelReference:
    """Convert ``table`` (default Winter 1991) into ``model``'s reference over its window.

    The window is single support (10-50 %) for Models 1-5 and the half stride
    (0-50 %, both feet) for Model 6 (:func:`reference_window_pct`). ``paper``
    timing runs the stride at the paper's rate (40 % of the stride in 0.36 s),
    ``natural`` at the table's own stride time.
    """
    if timing not in TIMINGS:
        raise GaitTableError(f"unknown timing {timing!r}; choose paper or natural")
    if model.mass_kg is None:
        raise GaitTableError(f"model {model.name} has no body mass; build it with mass_kg and height_m")
    table = table or load_winter1991()
    single = SINGLE_SUPPORT_END_PCT - SINGLE_SUPPORT_START_PCT
    pct_per_s = single / PAPER_DURATION_S if timing == "paper" else 100.0 / table.stride_time_s
    start_pct, end_pct = reference_window_pct(model)
    window = end_pct - start_pct
    duration = (PAPER_DURATION_S if timing == "paper" else table.stride_time_s * window / 100.0) \
        if window == single else window / pct_per_s
    pct_per_s = window / duration
    n = int(math.floor(duration / sample_interval_s + 1e-9))
    t = np.arange(n + 1) * sample_interval_s
    if duration - t[-1] > 1e-12:  # the simulator's grid: every interval, and the end point
        t = np.append(t, duration)
    pct = start_pct + pct_per_s * t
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
    def foot_grf(shift):
        return np.column_stack([_column_at(table, "grf_anterior_N_per_kg", pct + shift),
                                _column_at(table, "grf_vertical_N_per_kg", pct + shift)]) / GRAVITY_MPS2 * 100.0

    grf = foot_grf(0.0)
    feet = None
    if model.swap_pairs:  # both feet: the other foot is the same curve half a stride later
        fc = model.foot_contact.segment
        from gaitladder.model.description import swapped_name
        feet = {fc: grf, swapped_name(model, fc): foot_grf(50.0)}
        grf = feet[fc] + feet[swapped_name(model, fc)]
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
        model=model, timing=timing, duration_s=duration, percent_start=start_pct,
        percent_end=end_pct, t_s=t, angles_rad=angles, velocities_rps=velocities,
        moments_nm=moments, grf_bw_pct=grf, joint_angles_deg=jangles, joint_angle_sd_deg=jsd,
        grf_y_sd_bw_pct=grf_sd, source=table.source, moments_source=moments_source, _splines=splines,
        foot_grf_bw_pct=feet)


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
        raise GaitTableError("a trajectory reference needs strictly increasing times from 0 s")
    grf = np.full((t.size, 2), np.nan) if grf_bw_pct is None else np.asarray(grf_bw_pct, dtype=float)
    nan = np.full(t.size, np.nan)
    splines = {"angles": CubicSpline(t, angles_rad, axis=0), "velocities": CubicSpline(t, velocities_rps, axis=0),
               "moments": CubicSpline(t, moments_nm, axis=0)}
    return ModelReference(
        model=model, timing=source, duration_s=float(t[-1]), percent_start=math.nan, percent_end=math.nan,
        t_s=t, angles_rad=np.asarray(angles_rad, dtype=float), velocities_rps=np.asarray(velocities_rps, dtype=float),
        moments_nm=np.asarray(moments_nm, dtype=float), grf_bw_pct=grf, joint_angles_deg={}, joint_angle_sd_deg={},
        grf_y_sd_bw_pct=nan, source=source, moments_source="trajectory", _splines=splines)
