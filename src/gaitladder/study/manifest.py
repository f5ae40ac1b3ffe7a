"""Cohort manifests: reading ``MANIFEST.csv`` (one subject a row) into subject specs, and writing one from a folder of trials.

Columns: ``subject_id`` (unique) and ``trial`` (a gait-table CSV or a C3D;
relative paths are relative to the manifest) are required; ``mass_kg``,
``height_m``, ``side``, ``group``, ``stride``, ``stride_time_s`` are optional.
Mass and height are required for each subject, either in the manifest or in
the trial file: a gait-table CSV's ``# mass_kg = 70`` / ``# height_m = 1.75``
header lines, or a C3D's SUBJECT (or PROCESSING) parameters. The manifest's
value wins over the file's.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path

from gaitladder.errors import UserError
from gaitladder.fitting import FitOptions
from gaitladder.study.subject import SIDES, TRIAL_SUFFIXES, SubjectSpec

REQUIRED = ("subject_id", "trial")
OPTIONAL = ("mass_kg", "height_m", "side", "group", "stride", "stride_time_s")
HEADER_KEYS = ("mass_kg", "height_m")


def read_manifest(path, *, options: FitOptions, models: tuple, timing: str | None) -> tuple[SubjectSpec, ...]:
    """The manifest's subjects as :class:`SubjectSpec` (trial paths made absolute), in row order.

    Only the manifest and the trials' header lines are read here; the trials
    themselves are parsed by the task that fits them, so one broken trial fails
    only its subject.

    Raises
    ------
    UserError
        Naming the row (line number and subject) for a missing column, a
        duplicate id, a missing trial file, or missing mass/height.
    """
    path = Path(path)
    rows = _rows(path)
    specs, seen = [], {}
    for line, row in rows:
        sid = row["subject_id"]
        where = f"manifest {path} line {line}"
        if not sid:
            raise UserError(f"{where} has an empty subject_id; give every row a unique subject_id")
        where += f" (subject {sid!r})"
        if sid in seen:
            raise UserError(f"{where}: subject_id repeats line {seen[sid]}; give each subject one row")
        if any(c in sid for c in "/\\") or sid in (".", ".."):
            raise UserError(f"{where}: subject_id may not contain a path separator; rename it")
        seen[sid] = line
        specs.append(_spec(row, where, path.parent, options=options, models=models, timing=timing))
    if not specs:
        raise UserError(f"manifest {path} lists no subjects; add one row per subject below the header")
    return tuple(specs)


def _rows(path: Path) -> list[tuple[int, dict]]:
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            lines = [(i, l) for i, l in enumerate(fh.read().splitlines(), start=1)
                     if l.strip() and not l.lstrip().startswith("#")]
    except OSError as exc:
        raise UserError(f"cannot read manifest {path}: {exc.strerror or exc}; check the path") from None
    if not lines:
        raise UserError(f"manifest {path} is empty; give a CSV with columns {', '.join(REQUIRED)}")
    table = list(csv.reader(l for _, l in lines))
    header = [h.strip() for h in table[0]]
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise UserError(f"manifest {path} lacks column(s) {', '.join(missing)}; required: {', '.join(REQUIRED)}")
    unknown = [c for c in header if c not in REQUIRED + OPTIONAL]
    if unknown:
        raise UserError(f"manifest {path} has unknown column(s) {', '.join(unknown)}; "
                        f"allowed: {', '.join(REQUIRED + OPTIONAL)}")
    out = []
    for (line, _), fields in zip(lines[1:], table[1:]):
        if len(fields) != len(header):
            raise UserError(f"manifest {path} line {line} has {len(fields)} fields, the header {len(header)}; "
                            "give one value (or an empty field) per column")
        out.append((line, {h: v.strip() for h, v in zip(header, fields)}))
    return out


def _spec(row: dict, where: str, base: Path, *, options, models, timing) -> SubjectSpec:
    trial = Path(row["trial"])
    if not row["trial"]:
        raise UserError(f"{where} has an empty trial; give the trial file's path")
    trial = trial if trial.is_absolute() else base / trial
    if not trial.is_file():
        raise UserError(f"{where}: trial file {trial} does not exist; fix the path (relative to the manifest)")
    if trial.suffix.lower() not in TRIAL_SUFFIXES:
        raise UserError(f"{where}: trial {trial} is not a .csv gait table or a .c3d; convert it first")
    header = trial_subject(trial)
    values = {}
    for key, unit in (("mass_kg", "kg"), ("height_m", "m"), ("stride_time_s", "s")):
        values[key] = _number(row.get(key, ""), f"{where}: {key}", unit)
        if values[key] is None and key in header:
            values[key] = header[key]
    stride = row.get("stride", "")
    if stride and not stride.isdigit():
        raise UserError(f"{where}: stride {stride!r} is not a stride number; give 1, 2, ... or leave it empty")
    side = row.get("side", "").lower() or None
    if side is not None and side not in SIDES:
        raise UserError(f"{where}: side {side!r} is neither right nor left; give right or left")
    missing = [k for k in ("mass_kg", "height_m") if values[k] is None]
    if missing:
        raise UserError(f"{where} has no {' and no '.join(missing)} and the trial's header has none; add the "
                        f"column(s) {', '.join(missing)} to the manifest")
    return SubjectSpec(subject_id=row["subject_id"], trial=str(trial.resolve()), mass_kg=values["mass_kg"],
                       height_m=values["height_m"], options=options, models=tuple(models), timing=timing,
                       side=side, group=row.get("group") or None, stride=int(stride) if stride else None,
                       stride_time_s=values["stride_time_s"])


def _number(text: str, label: str, unit: str) -> float | None:
    if not text:
        return None
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not (math.isfinite(v) and v > 0):
        raise UserError(f"{label} = {text!r} is not a positive number; give it in {unit}")
    return v


def trial_subject(path) -> dict:
    """Mass (kg), height (m) and stride time (s) that a trial file states about its subject (keys may be absent).

    A gait-table CSV: ``# mass_kg = 70`` style header lines. A C3D: the SUBJECT
    group (``LABELS``/``VALUES`` pairs as in Schreiber & Moissenet's data, or
    ``MASS``/``WEIGHT``/``HEIGHT`` parameters) or Vicon's PROCESSING
    ``Bodymass``/``Height`` (mm).
    """
    path = Path(path)
    if path.suffix.lower() == ".c3d":
        return _c3d_subject(path)
    out = {}
    try:
        with open(path, encoding="utf-8-sig") as fh:
            for line in fh:
                text = line.strip()
                if text and not text.startswith("#"):
                    break
                key, _, value = text.lstrip("#").partition("=")
                key = key.strip()
                if key in HEADER_KEYS + ("stride_time_s",):
                    try:
                        out[key] = float(value.split()[0])
                    except (ValueError, IndexError):
                        raise UserError(f"trial {path}: cannot read {text!r}; write it as '# {key} = 1.5'") from None
    except OSError as exc:
        raise UserError(f"cannot read trial {path}: {exc.strerror or exc}; check the path") from None
    return out


def _c3d_subject(path: Path) -> dict:
    import ezc3d
    try:
        params = ezc3d.c3d(str(path))["parameters"]
    except Exception as exc:  # ezc3d raises bare RuntimeErrors on unreadable files
        raise UserError(f"cannot read C3D {path}: {' '.join(str(exc).split())}; check the file") from None

    def value(group, name):
        v = params.get(group, {}).get(name, {}).get("value")
        return None if v is None or len(v) == 0 else v

    out = {}
    labels, values = value("SUBJECT", "LABELS"), value("SUBJECT", "VALUES")
    units = value("SUBJECT", "UNITS") or []
    if labels is not None and values is not None:
        for i, label in enumerate(labels):
            name = str(label).strip().lower()
            unit = str(units[i]).strip().lower() if i < len(units) else ""
            if name in ("weight", "mass", "bodymass", "body_mass") and i < len(values):
                out["mass_kg"] = float(values[i])
            elif name == "height" and i < len(values):
                out["height_m"] = float(values[i]) / (1000.0 if unit == "mm" else 1.0)
    for group, mass, height, scale in (("SUBJECT", ("MASS", "WEIGHT"), "HEIGHT", 1.0),
                                       ("PROCESSING", ("Bodymass",), "Height", 1000.0)):
        for m in mass:
            if "mass_kg" not in out and value(group, m) is not None:
                out["mass_kg"] = float(value(group, m)[0])
        if "height_m" not in out and value(group, height) is not None:
            h = float(value(group, height)[0])
            out["height_m"] = h / scale if h > 3.0 else h  # mm in Vicon's PROCESSING group
    return out


def manifest_from_folder(folder) -> str:
    """The text of a manifest listing every ``.csv``/``.c3d`` trial in ``folder`` (sorted; ids from file names).

    Mass and height are filled from each file's header (:func:`trial_subject`)
    and left empty where the file has none, for the user to fill in.

    Raises
    ------
    UserError
        No such folder, no trials in it, or two trials with the same id.
    """
    d = Path(folder)
    if not d.is_dir():
        raise UserError(f"folder {d} does not exist; give the folder holding the trials")
    trials = sorted(p for p in d.iterdir() if p.is_file() and p.suffix.lower() in TRIAL_SUFFIXES)
    if not trials:
        raise UserError(f"folder {d} holds no .csv or .c3d trials; put the trials there or choose another folder")
    lines = ["subject_id,trial,mass_kg,height_m,side,group"]
    ids = {}
    for p in trials:
        sid = p.stem
        if sid in ids:
            raise UserError(f"trials {ids[sid].name} and {p.name} would both be subject {sid!r}; rename one")
        ids[sid] = p
        head = trial_subject(p)
        cells = [sid, p.name] + [f"{head[k]:g}" if k in head else "" for k in HEADER_KEYS] + ["", ""]
        lines.append(",".join(_csv_cell(c) for c in cells))
    return "\n".join(lines) + "\n"


def _csv_cell(text: str) -> str:
    return f'"{text}"' if any(c in text for c in ',"\n') else text


__all__ = ["read_manifest", "manifest_from_folder", "trial_subject", "REQUIRED", "OPTIONAL"]
