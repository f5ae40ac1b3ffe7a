"""Marker roles and the presets that name them (Plug-in Gait, the ISB-style set, OpenSim's example gait set), chosen by label or given by a --marker-map JSON."""
from __future__ import annotations

from dataclasses import dataclass
import json

from gaitladder.errors import InputError
from gaitladder.frozen import FrozenMap

#: Roles of each side ("right_" / "left_" prefix) and of the trunk; the optional ones may be missing.
SIDE_ROLES = ("asis", "psis", "knee_lateral", "knee_medial", "ankle_lateral", "ankle_medial", "heel", "toe")
OPTIONAL_SIDE_ROLES = ("psis", "knee_medial", "ankle_medial")
TRUNK_ROLES = ("sacrum", "c7", "sternum")
OPTIONAL_TRUNK_ROLES = TRUNK_ROLES


def _sided(right: dict, trunk: dict) -> dict:
    """Right-side labels -> both sides (``R`` -> ``L`` in the label's side prefix)."""
    out = {}
    for role, label in right.items():
        out[f"right_{role}"] = label
        out[f"left_{role}"] = (label.replace("R_", "L_", 1) if label.startswith("R_")
                               else label.replace("R.", "L.", 1) if label.startswith("R.") else "L" + label[1:])
    out.update(trunk)
    return out


#: Preset name -> role -> label.
PRESETS = FrozenMap({
    "plug-in gait": FrozenMap(_sided(
        {"asis": "RASI", "psis": "RPSI", "knee_lateral": "RKNE", "ankle_lateral": "RANK", "heel": "RHEE",
         "toe": "RTOE"}, {"sacrum": "SACR", "c7": "C7", "sternum": "CLAV"})),
    "isb": FrozenMap(_sided(
        {"asis": "R_IAS", "psis": "R_IPS", "knee_lateral": "R_FLE", "knee_medial": "R_FME", "ankle_lateral": "R_FAL",
         "ankle_medial": "R_TAM", "heel": "R_FCC", "toe": "R_FM2"}, {"c7": "CV7", "sternum": "SJN"})),
    "opensim gait": FrozenMap(_sided(
        {"asis": "R.ASIS", "knee_lateral": "R.Knee.Lat", "knee_medial": "R.Knee.Med", "ankle_lateral": "R.Ankle.Lat",
         "ankle_medial": "R.Ankle.Med", "heel": "R.Heel", "toe": "R.Toe.Tip"},
        {"sacrum": "V.Sacral", "sternum": "Sternum"})),
})


@dataclass(frozen=True)
class MarkerSet:
    """Role -> label for one recording, and where the names came from."""

    labels: FrozenMap
    preset: str

    def get(self, role: str) -> str | None:
        return self.labels.get(role)

    def __getitem__(self, role: str) -> str:
        return self.labels[role]


def read_marker_map(path) -> dict:
    """A ``--marker-map`` JSON file: an object of role -> label (e.g. ``{"right_heel": "RHL"}``)."""
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except OSError as exc:
        raise InputError(f"cannot read marker map {path}: {exc.strerror}; check the path") from None
    except UnicodeDecodeError:
        raise InputError(f"marker map {path} is not a text file (binary or not UTF-8); "
                        'write a JSON object such as {"right_heel": "RHEE"}') from None
    except json.JSONDecodeError as exc:
        raise InputError(f"marker map {path} is not JSON ({exc.msg} at line {exc.lineno}); "
                        'write an object such as {"right_heel": "RHEE"}') from None
    known = {f"{s}_{r}" for s in ("right", "left") for r in SIDE_ROLES} | set(TRUNK_ROLES)
    if not isinstance(data, dict) or not all(isinstance(v, str) for v in data.values()):
        raise InputError(f"marker map {path} must be an object of role -> label; e.g. {{\"right_heel\": \"RHEE\"}}")
    bad = sorted(set(data) - known)
    if bad:
        raise InputError(f"marker map {path} has unknown role(s) {', '.join(bad)}; roles: {', '.join(sorted(known))}")
    return data


def choose_marker_set(labels, *, marker_map: dict | None = None) -> MarkerSet:
    """The preset that names most of ``labels``, with ``marker_map`` (role -> label) entries overriding it.

    Required roles (both sides) must all resolve to a label present in the file:
    otherwise :class:`InputError` names the role, lists the file's labels and shows
    the JSON line to add.
    """
    present = set(labels)
    scores = {name: sum(v in present for v in p.values()) for name, p in PRESETS.items()}
    best = max(scores, key=scores.get)
    chosen = {k: v for k, v in PRESETS[best].items() if v in present}
    preset = best if scores[best] else "none"
    for role, label in (marker_map or {}).items():
        if label not in present:
            raise InputError(f"--marker-map gives {role} = {label!r}, which is not in the file; "
                            f"labels: {', '.join(sorted(present))}")
        chosen[role] = label
    if marker_map:
        preset += " + --marker-map"
    for side in ("right", "left"):
        for role in SIDE_ROLES:
            if role not in OPTIONAL_SIDE_ROLES and f"{side}_{role}" not in chosen:
                missing_role(f"{side}_{role}", present)
    if not any(f"{s}_psis" in chosen for s in ("right", "left")) and "sacrum" not in chosen:
        missing_role("right_psis", present, also="(or a sacrum marker as 'sacrum')")
    by_label = {}
    for role, label in chosen.items():
        if label in by_label:
            # Two roles on one marker make a segment of zero length (heel = toe: no foot angle at all).
            raise InputError(f"{'--marker-map' if marker_map else 'the marker preset'} puts {by_label[label]} and "
                            f"{role} on one marker {label!r}; give each role its own marker in the --marker-map")
        by_label[label] = role
    return MarkerSet(labels=FrozenMap(chosen), preset=preset)


def missing_role(role: str, labels, *, also: str = "") -> None:
    """Raise the error for a role without a marker: names it, lists the labels, shows the line to add."""
    listed = ", ".join(sorted(labels)) or "(none)"
    raise InputError(f"no marker for role {role}{' ' + also if also else ''} (labels in the file: {listed}); "
                    f"add it to a --marker-map JSON file, e.g. {{\"{role}\": \"<label>\"}}")
