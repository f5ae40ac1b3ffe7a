"""The lab's walking direction and up axis, detected from the record (or given), and the sagittal projection they define."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitladder.errors import InputError

_AXES = "xyz"


@dataclass(frozen=True)
class LabAxes:
    """Which lab axis points in the walking direction and which up.

    Attributes
    ----------
    forward, up : str
        Signed lab axes, e.g. ``-x`` and ``+z``.
    source : str
        How they were found (``given``, ``force plates``, ``markers``...).
    """

    forward: str
    up: str
    source: str

    def unit(self, which: str) -> np.ndarray:
        """The lab unit vector, shape (3,), of ``forward`` or ``up``."""
        spec = getattr(self, which)
        v = np.zeros(3)
        v[_AXES.index(spec[1])] = 1.0 if spec[0] == "+" else -1.0
        return v

    def sagittal(self, xyz: np.ndarray) -> np.ndarray:
        """Lab positions (..., 3) -> (..., 2): (along the walking direction, up), same unit."""
        return np.stack([xyz @ self.unit("forward"), xyz @ self.unit("up")], axis=-1)


def parse_axis(text: str, option: str) -> str:
    """``x``, ``+x``, ``-Y``... -> the signed form ``+x``; raises InputError naming ``option``."""
    t = str(text).strip().lower()
    if len(t) == 1:
        t = "+" + t
    if len(t) != 2 or t[0] not in "+-" or t[1] not in _AXES:
        raise InputError(f"{option} {text!r} is not a lab axis; give one of +x, -x, +y, -y, +z, -z")
    return t


def detect_axes(recording, pelvis_labels, foot_labels, *, forward: str | None = None,
                up: str | None = None) -> LabAxes:
    """The walking direction and up axis of ``recording``.

    Up: given, else the axis fixed by the format (OpenSim: +y), else the mean
    direction of the loaded plates' force on the body (vertical when walking),
    else the axis along which the pelvis markers sit highest above the foot
    markers. Forward: given, else, of the two remaining axes, the one along which
    the pelvis travels furthest between its first and last seen frames, signed
    by the travel.
    """
    sources = []
    if up is None:
        up, how = _detect_up(recording, pelvis_labels, foot_labels)
        sources.append(f"up {up} from {how}")
    else:
        up = parse_axis(up, "--up-axis")
        sources.append(f"up {up} given")
    if forward is not None:
        forward = parse_axis(forward, "--forward-axis")
        if forward[1] == up[1]:
            raise InputError(f"walking axis {forward} and up axis {up} are the same lab axis; "
                             "give different --forward-axis and --up-axis")
    if "given" in sources[-1]:
        _check_given_up(recording, pelvis_labels, foot_labels, up)
    if forward is None:
        forward = _detect_forward(recording, pelvis_labels, up)
        sources.append(f"forward {forward} from the pelvis's travel")
    else:
        _check_given_forward(recording, pelvis_labels, up, forward)
        sources.append(f"forward {forward} given")
    return LabAxes(forward=forward, up=up, source="; ".join(sources))


def _signed(axis: str) -> np.ndarray:
    return LabAxes(forward=axis, up=axis, source="").unit("up")


def _pelvis_over_feet(recording, pelvis_labels, foot_labels):
    """Mean pelvis-marker position minus mean foot-marker position (3,), m (NaN-free markers' means)."""
    pelvis = np.nanmean([np.nanmean(recording.markers_m[n], axis=0) for n in pelvis_labels], axis=0)
    feet = np.nanmean([np.nanmean(recording.markers_m[n], axis=0) for n in foot_labels], axis=0)
    return pelvis - feet


def _check_given_up(recording, pelvis_labels, foot_labels, up):
    """InputError when the pelvis does not sit above the feet along the given up axis (axes swapped or mistyped):
    the angles of a wrong plane are nonsense, not an error the later steps would catch."""
    d = _pelvis_over_feet(recording, pelvis_labels, foot_labels)
    along = float(d @ _signed(up))
    k = int(np.argmax(np.abs(d)))
    if not along >= 0.5 * float(np.abs(d[k])):
        best = ("+" if d[k] > 0 else "-") + _AXES[k]
        raise InputError(f"--up-axis {up}: the pelvis markers sit {along:+.2f} m above the feet along it, but "
                         f"{abs(d[k]):.2f} m along {best}; give --up-axis {best} (or leave it out: it is detected)")


def _check_given_forward(recording, pelvis_labels, up, forward):
    """InputError when an overground walk (pelvis travel >= 0.2 m) does not go along the given forward axis."""
    centre = np.nanmean([recording.markers_m[n] for n in pelvis_labels], axis=0)
    seen = np.where(np.all(np.isfinite(centre), axis=1))[0]
    if seen.size < 2:
        return
    travel = centre[seen[-1]] - centre[seen[0]]
    travel[_AXES.index(up[1])] = 0.0
    k = int(np.argmax(np.abs(travel)))
    along = float(travel @ _signed(forward))
    if abs(travel[k]) >= 0.2 and not along >= 0.5 * abs(travel[k]):
        best = ("+" if travel[k] > 0 else "-") + _AXES[k]
        raise InputError(f"--forward-axis {forward}: the pelvis travels {along:+.2f} m along it, but "
                         f"{abs(travel[k]):.2f} m along {best}; give --forward-axis {best} (or leave it out: it is "
                         "detected)")


def _detect_up(recording, pelvis_labels, foot_labels):
    if recording.up_hint:
        return recording.up_hint, "the file format"
    loaded = [p.force_n[np.linalg.norm(p.force_n, axis=1) > 100.0] for p in recording.plates]
    loaded = [f for f in loaded if len(f)]
    if loaded:
        mean = np.concatenate(loaded).mean(axis=0)
        k = int(np.argmax(np.abs(mean)))
        return ("+" if mean[k] > 0 else "-") + _AXES[k], "the force plates' mean force"
    d = _pelvis_over_feet(recording, pelvis_labels, foot_labels)
    k = int(np.argmax(np.abs(d)))
    return ("+" if d[k] > 0 else "-") + _AXES[k], "the pelvis markers' height above the feet"


def _detect_forward(recording, pelvis_labels, up):
    centre = np.nanmean([recording.markers_m[n] for n in pelvis_labels], axis=0)
    seen = np.where(np.all(np.isfinite(centre), axis=1))[0]
    if seen.size < 2:
        raise InputError("the pelvis markers are never seen; check the marker labels or give --forward-axis")
    travel = centre[seen[-1]] - centre[seen[0]]
    travel[_AXES.index(up[1])] = 0.0
    k = int(np.argmax(np.abs(travel)))
    if abs(travel[k]) < 0.2:
        raise InputError(f"the pelvis travels only {abs(travel[k]):.2f} m in the record (treadmill?); "
                        "give --forward-axis")
    return ("+" if travel[k] > 0 else "-") + _AXES[k]
