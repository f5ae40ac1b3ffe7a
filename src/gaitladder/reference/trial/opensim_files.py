"""OpenSim files: IK coordinates (.mot), inverse-dynamics moments (.sto), ground reactions (.mot) and the ExternalLoads XML that says which force acts on which foot."""
from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET

import numpy as np

from gaitladder.errors import InputError
from gaitladder.reference.trial.recording import ForcePlate
from gaitladder.reference.trial.text_files import read_text

#: Gait-table angle column -> (OpenSim coordinate of the right leg, sign from the coordinate to the clinical angle).
COORDINATES = {"hip_flexion_deg": ("hip_flexion_r", 1.0), "knee_flexion_deg": ("knee_angle_r", -1.0),
               "ankle_dorsiflexion_deg": ("ankle_angle_r", 1.0)}
#: Gait-table moment column -> (OpenSim ID column of the right leg, sign to Winter's + extensor / plantarflexor).
MOMENTS = {"hip_extensor_moment_Nm_per_kg": ("hip_flexion_r_moment", -1.0),
           "knee_extensor_moment_Nm_per_kg": ("knee_angle_r_moment", 1.0),
           "ankle_plantarflexor_moment_Nm_per_kg": ("ankle_angle_r_moment", -1.0)}


def side_name(name: str, side: str) -> str:
    """An OpenSim right-leg name for ``side`` (``_r`` -> ``_l``)."""
    return name.replace("_r", "_l", 1) if side == "left" else name


def read_storage(path):
    """An OpenSim .mot/.sto table: (header dict, column labels, data (T, C)). Raises InputError."""
    if not os.path.isfile(path):
        raise InputError(f"cannot read OpenSim file {path}: no such file; check the path")
    lines = read_text(path, what="an OpenSim .mot or .sto file", fix="give OpenSim's text output").splitlines()
    try:
        end = next(i for i, line in enumerate(lines) if line.strip().lower() == "endheader")
    except StopIteration:
        raise InputError(f"{path}: no 'endheader' line; give an OpenSim .mot or .sto file") from None
    header = {}
    for line in lines[:end]:
        if "=" in line:
            k, v = line.split("=", 1)
            header[k.strip()] = v.strip()
    if len(lines) < end + 2 or not lines[end + 1].strip():
        raise InputError(f"{path}: no column labels after 'endheader' (a header only); give an OpenSim .mot or .sto "
                        "file with its data")
    labels = lines[end + 1].split("\t") if "\t" in lines[end + 1] else lines[end + 1].split()
    labels = [s.strip() for s in labels]
    rows = []
    for lineno, line in enumerate(lines[end + 2:], start=end + 3):
        if not line.strip():
            continue
        try:
            row = [float(v) for v in line.split()]
        except ValueError as exc:
            raise InputError(f"{path} line {lineno}: a value is not a number ({exc}); check the file") from None
        if len(row) != len(labels):
            raise InputError(f"{path} line {lineno}: {len(row)} numbers under {len(labels)} column labels; "
                            "check the file")
        rows.append(row)
    if len(rows) < 2:
        raise InputError(f"{path}: {len(rows)} row(s) of data; give an OpenSim .mot or .sto file of a walking trial")
    data = np.array(rows)
    if labels[0].lower() != "time":
        raise InputError(f"{path}: the first column is {labels[0]!r}, not time; give an OpenSim .mot or .sto file")
    check_time(data[:, 0], path)
    return header, labels, data


def check_time(time_s, path) -> None:
    """InputError unless the sample times ``time_s`` (s) are finite and strictly increasing."""
    if not np.all(np.isfinite(time_s)):
        raise InputError(f"{path}: a time is not a finite number; check the file")
    back = np.flatnonzero(np.diff(time_s) <= 0)
    if back.size:
        i = int(back[0])
        raise InputError(f"{path}: the time goes from {time_s[i]:.6g} s to {time_s[i + 1]:.6g} s (row {i + 2}); "
                        "the times must increase strictly, check the file")


def _finite(cols, names, path):
    """InputError naming the first of ``names`` (columns of ``cols``) with a NaN or infinite value."""
    for name in names:
        v = cols[name]
        bad = ~np.isfinite(v)
        if bad.any():
            raise InputError(f"{path}: column {name} has {np.count_nonzero(bad)} value(s) that are not finite "
                            "numbers (NaN or inf); fill or remove them")


def storage_text(name: str, columns, *, in_degrees: bool) -> str:
    """An OpenSim storage (.mot/.sto) text of ``columns`` (label -> (T,) array; ``time`` first)."""
    labels = list(columns)
    n = len(columns[labels[0]])
    head = [name, "version=1", f"nRows={n}", f"nColumns={len(labels)}", f"inDegrees={'yes' if in_degrees else 'no'}",
            "endheader", "\t".join(labels)]
    rows = ["\t".join(repr(float(columns[k][i])) for k in labels) for i in range(n)]
    return "\n".join(head + rows) + "\n"


def read_ik(path):
    """IK coordinates: (time s (T,), dict coordinate -> (T,) deg). Radians (``inDegrees=no``) are converted."""
    header, labels, data = read_storage(path)
    scale = 1.0 if header.get("inDegrees", "yes").lower() == "yes" else 180.0 / math.pi
    cols = {lab: data[:, k] for k, lab in enumerate(labels)}
    for side in ("right", "left"):
        for coord, _ in COORDINATES.values():
            if side_name(coord, side) not in cols:
                raise InputError(f"{path}: no coordinate {side_name(coord, side)}; give the IK output of a model "
                                f"with {', '.join(side_name(c, side) for c, _ in COORDINATES.values())}")
    used = [side_name(c, s) for s in ("right", "left") for c, _ in COORDINATES.values()]
    _finite(cols, used + [n for n in ("pelvis_tilt", "lumbar_extension", "pelvis_tx") if n in cols], path)
    out = {lab: v * scale for lab, v in cols.items() if lab != "time" and not lab.endswith(("_tx", "_ty", "_tz"))}
    out.update({lab: v for lab, v in cols.items() if lab.endswith(("_tx", "_ty", "_tz"))})
    return cols["time"], out


def read_id(path):
    """Inverse-dynamics generalised forces: (time s (T,), dict ``<coordinate>_moment`` -> (T,) N*m)."""
    _, labels, data = read_storage(path)
    missing = [m for m, _ in MOMENTS.values() if m not in labels]
    if missing:
        raise InputError(f"{path}: no column(s) {', '.join(missing)}; give OpenSim's inverse-dynamics output")
    _finite({lab: data[:, k] for k, lab in enumerate(labels)},
            [side_name(m, s) for s in ("right", "left") for m, _ in MOMENTS.values()], path)
    return data[:, 0], {lab: data[:, k] for k, lab in enumerate(labels) if k}


def read_grf(path) -> tuple:
    """Ground reactions: one ForcePlate (force on the body N, point m, OpenSim axes) per ``*force_v{x,y,z}`` group.

    The groups keep the file's order and are named by their prefix (``ground_``, ``1_ground_``,
    ``l_ground_``...) so an ExternalLoads file can name them.
    """
    _, labels, data = read_storage(path)
    col = {lab: data[:, k] for k, lab in enumerate(labels)}
    plates = []
    for lab in labels:
        if lab.endswith("force_vx"):
            stem = lab[:-len("vx")]  # e.g. "1_ground_force_"
            need = [stem + s for s in ("vx", "vy", "vz", "px", "py", "pz")]
            if not all(n in col for n in need):
                raise InputError(f"{path}: force {stem}v has no {', '.join(n for n in need if n not in col)}; "
                                "give each force's v{x,y,z} and p{x,y,z} columns")
            _finite(col, need[:3], path)
            force = np.column_stack([col[n] for n in need[:3]])
            point = np.column_stack([col[n] for n in need[3:]])
            point = np.where(np.abs(force[:, [1]]) > 1.0, point, np.nan)
            plates.append(ForcePlate(name=stem + "v", time_s=col["time"], force_n=force, cop_m=point))
    if not plates:
        raise InputError(f"{path}: no '*force_vx' columns; give OpenSim's ground-reaction .mot "
                        "(ground_force_vx, ground_force_vy, ...)")
    return tuple(plates)


def with_opensim_forces(recording, grf_path, external_loads_path=None):
    """``recording`` (markers, e.g. a TRC) with the force plates of an OpenSim ground-reaction file.

    OpenSim's standard pair is a TRC of markers and a .mot of the forces, both on the lab's
    clock and in its axes: the forces' times are taken on the TRC's clock (its first frame's
    ``Time``, ``recording.start_s``, is the recording's 0 s). With ``external_loads_path`` the
    ExternalLoads XML says which force acts on which foot; without it each contact goes to the
    foot over its centre of pressure, as for a C3D's plates.

    Returns
    -------
    LabRecording
        A copy with ``plates`` (the GRF file's forces), ``also_read`` and, with the XML, ``plate_feet``.
    """
    from dataclasses import replace

    from gaitladder.frozen import FrozenMap
    plates = tuple(replace(p, time_s=p.time_s - recording.start_s) for p in read_grf(grf_path))
    also = recording.also_read + (str(grf_path),)
    feet, feet_from = FrozenMap(), ""
    if external_loads_path is not None:
        feet, feet_from = FrozenMap(read_external_loads(external_loads_path)), str(external_loads_path)
        also += (feet_from,)
    return replace(recording, plates=plates, also_read=also, plate_feet=feet, plate_feet_from=feet_from)


def read_external_loads(path) -> dict:
    """ExternalLoads XML: force identifier (e.g. ``1_ground_force_v``) -> side (``calcn_r``/``_l``, ``*_r``/``*_l``)."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise InputError(f"cannot read ExternalLoads file {path} ({exc}); give OpenSim's ExternalLoads XML") from None
    out = {}
    for ef in root.iter("ExternalForce"):
        body = (ef.findtext("applied_to_body") or "").strip()
        ident = (ef.findtext("force_identifier") or "").strip()
        if body.endswith("_r") or body.endswith("_l"):
            out[ident] = "right" if body.endswith("_r") else "left"
    if not out:
        raise InputError(f"{path}: no ExternalForce applied to a right or left body (e.g. calcn_r); check the file")
    return out
