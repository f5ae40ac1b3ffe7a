"""OpenSim files: IK coordinates (.mot), inverse-dynamics moments (.sto), ground reactions (.mot) and the ExternalLoads XML that says which force acts on which foot."""
from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET

import numpy as np

from gaitladder.errors import InputError
from gaitladder.reference.trial.recording import ForcePlate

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
    with open(path, encoding="utf-8-sig") as fh:
        lines = fh.read().splitlines()
    try:
        end = next(i for i, line in enumerate(lines) if line.strip().lower() == "endheader")
    except StopIteration:
        raise InputError(f"{path}: no 'endheader' line; give an OpenSim .mot or .sto file") from None
    header = {}
    for line in lines[:end]:
        if "=" in line:
            k, v = line.split("=", 1)
            header[k.strip()] = v.strip()
    labels = lines[end + 1].split("\t") if "\t" in lines[end + 1] else lines[end + 1].split()
    labels = [s.strip() for s in labels]
    try:
        data = np.array([[float(v) for v in line.split()] for line in lines[end + 2:] if line.strip()])
    except ValueError as exc:
        raise InputError(f"{path}: a value is not a number ({exc}); check the file") from None
    if data.ndim != 2 or data.shape[0] < 2 or data.shape[1] != len(labels):
        raise InputError(f"{path}: expected rows of {len(labels)} numbers under the column labels; check the file")
    if labels[0].lower() != "time":
        raise InputError(f"{path}: the first column is {labels[0]!r}, not time; give an OpenSim .mot or .sto file")
    return header, labels, data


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
    out = {lab: v * scale for lab, v in cols.items() if lab != "time" and not lab.endswith(("_tx", "_ty", "_tz"))}
    out.update({lab: v for lab, v in cols.items() if lab.endswith(("_tx", "_ty", "_tz"))})
    return cols["time"], out


def read_id(path):
    """Inverse-dynamics generalised forces: (time s (T,), dict ``<coordinate>_moment`` -> (T,) N*m)."""
    _, labels, data = read_storage(path)
    missing = [m for m, _ in MOMENTS.values() if m not in labels]
    if missing:
        raise InputError(f"{path}: no column(s) {', '.join(missing)}; give OpenSim's inverse-dynamics output")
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
            force = np.column_stack([col[n] for n in need[:3]])
            point = np.column_stack([col[n] for n in need[3:]])
            point = np.where(np.abs(force[:, [1]]) > 1.0, point, np.nan)
            plates.append(ForcePlate(name=stem + "v", time_s=col["time"], force_n=force, cop_m=point))
    if not plates:
        raise InputError(f"{path}: no '*force_vx' columns; give OpenSim's ground-reaction .mot "
                        "(ground_force_vx, ground_force_vy, ...)")
    return tuple(plates)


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
