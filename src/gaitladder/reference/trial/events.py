"""Gait events: the file's EVENT group, else force-plate contacts at 20 N assigned to the foot over the plate, else foot kinematics (Zeni et al. 2008).

Reference: Zeni JA, Richards JG, Higginson JS (2008). Two simple methods for determining gait
events during treadmill and overground walking using kinematic data. Gait Posture 27(4):710-714
(heel strike at the heel's furthest excursion ahead of the sacrum, toe-off at the toe's furthest
behind it).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from gaitladder.reference.trial.recording import LabEvent

CONTACT_THRESHOLD_N = 20.0
"""Vertical force (N) above which a plate counts as loaded."""
MATCH_WINDOW_S = 0.15
"""A plate event replaces the kinematic one of the same foot and kind within this time (s)."""


@dataclass(frozen=True)
class PlateContact:
    """One foot's time on one plate: load above the threshold from ``on_s`` to ``off_s`` (s).

    ``on_inside``/``off_inside`` say whether the crossing happened inside the record (a contact
    already under way at the first sample has no heel strike). ``side`` is the foot it went to
    and ``how`` why; ``floor_n`` is the smallest non-zero load the plate reports (some labs zero
    their data below a level above the threshold).
    """

    plate: str
    on_s: float
    off_s: float
    on_inside: bool
    off_inside: bool
    side: str | None
    how: str
    floor_n: float


def runs(mask):
    """(first, last) indices of each run of True in ``mask``."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    d = np.flatnonzero(np.diff(m.astype(int)))
    return list(zip(d[::2], d[1::2] - 1))


def _crossing(t, f, i, level):
    """Time (s) at which ``f`` crosses ``level`` between samples i and i+1 (linear)."""
    f0, f1 = f[i], f[i + 1]
    return float(t[i] + (level - f0) / (f1 - f0) * (t[i + 1] - t[i])) if f1 != f0 else float(t[i])


def plate_contacts(plate, up_index: int, *, threshold_n: float = CONTACT_THRESHOLD_N):
    """Loaded intervals of ``plate`` (``side`` still None): list of PlateContact."""
    t = plate.time_s
    fz = np.nan_to_num(plate.force_n[:, up_index] * np.sign(np.nanmean(plate.force_n[:, up_index]) or 1.0))
    loaded = fz > threshold_n
    nonzero = fz[fz > 1e-6]
    floor = float(nonzero.min()) if nonzero.size else 0.0
    out = []
    for s, e in runs(loaded):
        if e - s < 2:
            continue
        on = _crossing(t, fz, s - 1, threshold_n) if s > 0 else float(t[0])
        off = _crossing(t, fz, e, threshold_n) if e < len(t) - 1 else float(t[-1])
        out.append(PlateContact(plate=plate.name, on_s=on, off_s=off, on_inside=s > 0, off_inside=e < len(t) - 1,
                                side=None, how="", floor_n=floor))
    return out


def assign_contacts(contacts, plates, feet_m, time_s, *, horizontal):
    """Give each contact the foot whose markers lie over the plate's centre of pressure.

    Parameters
    ----------
    contacts : list of PlateContact
    plates : dict of plate name to ForcePlate
    feet_m : dict of side to ndarray, shape (N, 3)
        Each foot's mid-point (heel and toe markers), m, lab axes, on the marker clock ``time_s``.
    horizontal : ndarray, shape (3, 2)
        The lab's two horizontal unit vectors (columns).

    Returns
    -------
    list of PlateContact with ``side`` set (None when no foot comes within 0.25 m).
    """
    out = []
    for c in contacts:
        p = plates[c.plate]
        keep = (p.time_s >= c.on_s) & (p.time_s <= c.off_s) & np.all(np.isfinite(p.cop_m), axis=1)
        cop = p.cop_m[keep] @ horizontal
        tt = p.time_s[keep]
        dist = {}
        for side, foot in feet_m.items():
            at = np.column_stack([np.interp(tt, time_s, foot[:, k]) for k in range(3)]) @ horizontal
            dist[side] = float(np.nanmedian(np.linalg.norm(at - cop, axis=1))) if tt.size else np.inf
        side = min(dist, key=dist.get)
        if dist[side] > 0.25:
            out.append(with_side(c, None, f"no foot within 0.25 m of its COP (nearest {side}, {dist[side]:.2f} m)"))
        else:
            others = ", ".join(f"{s} {d:.2f} m" for s, d in dist.items())
            out.append(with_side(c, side, f"the {side} foot's markers over its COP (median distance {others})"))
    return out


def assign_contacts_by_kinematics(contacts, reach, time_s):
    """Give each contact the leg whose foot moves backward relative to the pelvis while it is loaded.

    A stance foot travels backward relative to the pelvis from heel strike to toe-off (that is
    why Zeni et al.'s extrema mark the events); a swing foot travels forward. ``reach``: dict of
    side to ndarray (N,), the ankle's forward distance ahead of the hip (any unit), on ``time_s``.
    Used when no markers locate the feet (OpenSim IK coordinates).
    In double support both feet move backward, so the longest contacts are decided first and a
    contact that overlaps one already decided (on another plate) goes to the other foot.
    """
    done = {}
    for i in sorted(range(len(contacts)), key=lambda k: contacts[k].on_s - contacts[k].off_s):
        c = contacts[i]
        rate = {}
        for side, r in reach.items():
            a, b = np.interp([c.on_s, c.off_s], time_s, r)
            rate[side] = (b - a) / max(c.off_s - c.on_s, 1e-9)
        rates = ", ".join(f"{s} {r:+.2f}/s" for s, r in rate.items())
        partner = next((done[j] for j in done if contacts[j].plate != c.plate
                        and contacts[j].on_s < c.off_s and c.on_s < contacts[j].off_s), None)
        if partner is not None:
            side = "left" if partner.side == "right" else "right"
            how = f"overlaps the {partner.side} foot's contact on {partner.plate} ({rates})"
        else:
            side = min(rate, key=rate.get)
            how = f"the leg whose foot moves backward relative to the pelvis while it is loaded ({rates})"
        done[i] = with_side(c, side, how)
    return [done[i] for i in range(len(contacts))]


def with_side(c, side, how):
    """A copy of contact ``c`` given to ``side`` for the reason ``how``."""
    return dataclasses.replace(c, side=side, how=how)


def contact_events(contacts):
    """Heel strikes and toe-offs (LabEvent) at the assigned contacts' threshold crossings inside the record."""
    out = []
    for c in contacts:
        if c.side is None:
            continue
        if c.on_inside:
            out.append(LabEvent(c.side, "heel_strike", c.on_s, f"{c.plate} at {CONTACT_THRESHOLD_N:g} N"))
        if c.off_inside:
            out.append(LabEvent(c.side, "toe_off", c.off_s, f"{c.plate} at {CONTACT_THRESHOLD_N:g} N"))
    return out


def kinematic_events(time_s, heel_fwd, toe_fwd, pelvis_fwd, side, *, how="markers (Zeni et al. 2008)"):
    """Zeni et al. (2008): heel strike at maxima of heel - pelvis, toe-off at minima of toe - pelvis (m, forward).

    Extrema within 3 frames of the record's ends are dropped (they are the record's edges, not events).
    Sub-frame times by a parabola through the extremum and its neighbours.
    """
    out = []
    for kind, signal in (("heel_strike", heel_fwd - pelvis_fwd), ("toe_off", pelvis_fwd - toe_fwd)):
        order = max(3, int(round(0.15 / np.median(np.diff(time_s)))))
        for i in _strict_maxima(signal, order):
            if 3 <= i < len(signal) - 3:
                out.append(LabEvent(side, kind, _parabola_time(time_s, signal, i), how))
    return out


def _strict_maxima(v, order):
    """Indices i where v[i] exceeds every other sample within ``order`` on each side (scipy's argrelextrema)."""
    out = []
    for i in range(len(v)):
        lo, hi = max(0, i - order), min(len(v), i + order + 1)
        window = np.delete(v[lo:hi], i - lo)
        if window.size and np.all(v[i] > window):
            out.append(i)
    return out


def _parabola_time(t, v, i):
    y0, y1, y2 = v[i - 1], v[i], v[i + 1]
    denom = y0 - 2 * y1 + y2
    shift = 0.5 * (y0 - y2) / denom if denom != 0 else 0.0
    return float(t[i] + np.clip(shift, -1, 1) * (t[i + 1] - t[i]))


def merge_events(primary, fallback):
    """``primary`` events plus each ``fallback`` one with no primary of the same foot and kind within MATCH_WINDOW_S."""
    out = list(primary)
    for e in fallback:
        if not any(p.side == e.side and p.kind == e.kind and abs(p.time_s - e.time_s) < MATCH_WINDOW_S for p in primary):
            out.append(e)
    return sorted(out, key=lambda e: e.time_s)
