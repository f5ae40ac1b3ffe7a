"""Tables of a reproduction: Table 1 beside the paper's, the GRF mechanism features of each model, and the paper's findings checked against them.

All inputs are :class:`gaitladder.fitting.FitResult` objects keyed by model
number; nothing here fits or plots.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from gaitladder.reference.paper import FIRST_VERTICAL_PEAK_BW_PCT, TABLE1, WINTER_FIRST_VERTICAL_PEAK_BW_PCT

TABLE1_COLUMNS = ("quantity", "item", "unit", "model", "this_project", "paper", "at_or_below_paper")
SEGMENT_LABELS = {"stance_foot": "Foot", "stance_shank": "Tibia", "stance_thigh": "Femur/total leg",
                  "stance_leg": "Femur/total leg", "hat": "HAT", "swing_foot": "Swing foot",
                  "swing_shank": "Swing tibia", "swing_thigh": "Swing femur"}
JOINT_LABELS = {"stance_ankle": "Ankle", "stance_knee": "Knee", "stance_hip": "Hip", "swing_ankle": "Swing ankle",
                "swing_knee": "Swing knee", "swing_hip": "Swing hip"}
GRF_PEAK_PROMINENCE_BW_PCT = 5.0
"""The second vertical-GRF hump counts as a peak when it rises this far (% BW) above the midstance trough."""


def _paper_precision_le(ours: float, paper: float) -> bool:
    """``ours <= paper`` at the paper's precision (two decimals)."""
    return round(ours, 2) <= paper + 1e-12


def table1_rows(fits: dict, *, with_paper: bool | None = None) -> list[dict]:
    """Every entry of the paper's Table 1 with this project's value beside it.

    A segment held fixed throughout (the Model 3 foot) is N/A, as in the paper.
    ``with_paper`` (default: whether the fits' reference is Winter's) sets the paper's
    value beside each entry; the paper's numbers are RMS errors from Winter's mean, so
    beside a subject's RMS errors they are left out (``paper`` None).
    """
    if with_paper is None:
        with_paper = all(getattr(r.reference, "is_winter", True) for r in fits.values())
    empty = {"angles_deg": {}, "moments_nm": {}, "grf_bw_pct": {}}
    rows = []
    for n in sorted(fits):
        res = fits[n]
        paper = TABLE1.get(n, empty) if with_paper else empty
        moving = {s for s in res.model.segment_names if _moves(res, s)}
        for seg, value in res.angle_rms_deg.items():
            if seg not in moving:
                continue
            rows.append(_row("segment angle", SEGMENT_LABELS.get(seg, seg), "deg", n, value,
                             paper["angles_deg"].get(seg)))
        for joint, value in res.moment_rms_nm.items():
            rows.append(_row("joint moment", JOINT_LABELS.get(joint, joint), "N*m", n, value,
                             paper["moments_nm"].get(joint)))
        for comp in ("y", "x"):
            rows.append(_row("GRF", comp, "% BW", n, res.grf_rms_bw_pct[comp], paper["grf_bw_pct"].get(comp)))
    return rows


def _moves(res, segment) -> bool:
    """Whether a segment is free in some phase the fit used."""
    phases = {res.phase_held} if res.phase_held else {p.name for p in res.model.phases}
    return any(segment not in res.model.phase(p).locked_rad for p in phases)


def _row(quantity, item, unit, n, ours, paper):
    ok = None if paper is None or not math.isfinite(ours) else _paper_precision_le(ours, paper)
    return {"quantity": quantity, "item": item, "unit": unit, "model": n, "this_project": ours, "paper": paper,
            "at_or_below_paper": ok}


def table1_csv(rows: list[dict], *, with_paper: bool = True) -> str:
    """``table1.csv``; without the paper's columns (``with_paper=False``) for a subject's reference."""
    names = TABLE1_COLUMNS if with_paper else TABLE1_COLUMNS[:5]
    lines = [",".join(names)]
    for r in rows:
        cells = [r["quantity"], r["item"], r["unit"], str(r["model"]), f"{r['this_project']:.4f}",
                 "" if r["paper"] is None else f"{r['paper']:g}",
                 "" if r["at_or_below_paper"] is None else str(r["at_or_below_paper"]).lower()]
        lines.append(",".join(cells[:len(names)]))
    return "\n".join(lines) + "\n"


def table1_markdown(rows: list[dict], *, note: str = "", subject: str | None = None, failed: tuple = ()) -> str:
    """Table 1 laid out like the paper's: one row per entry, a column per model, ours / paper.

    With ``subject`` (a subject's reference, not Winter's) the title names the subject and each
    cell holds this run's value alone: the paper's numbers are errors from Winter's mean.
    ``failed``: the models whose fit failed its checks; their column says so and holds no number.
    """
    if subject is not None:
        return _subject_table1_markdown(rows, note=note, subject=subject, failed=failed)
    models = sorted({r["model"] for r in rows} | set(failed))
    keys = []
    for r in rows:
        k = (r["quantity"], r["item"], r["unit"])
        if k not in keys:
            keys.append(k)
    cell = {(r["quantity"], r["item"], r["unit"], r["model"]): r for r in rows}
    out = ["# Table 1: RMS errors from Winter's mean (this project / paper)", ""]
    if note:
        out += [note, ""]
    out.append("| quantity | " + " | ".join(f"Model {m}" for m in models) + " |")
    out.append("|---|" + "---:|" * len(models))
    for k in keys:
        cells = []
        for m in models:
            r = cell.get(k + (m,))
            if m in failed:
                cells.append("failed")
                continue
            if r is None:
                cells.append("N/A")
                continue
            paper = "N/A" if r["paper"] is None else f"{r['paper']:.2f}"
            mark = "" if r["at_or_below_paper"] in (None, True) else " (above)"
            cells.append(f"{r['this_project']:.2f} / {paper}{mark}")
        out.append(f"| {k[1]} {k[0]} ({k[2]}) | " + " | ".join(cells) + " |")
    n_cmp = sum(r["at_or_below_paper"] is not None for r in rows)
    n_ok = sum(bool(r["at_or_below_paper"]) for r in rows)
    out += ["", f"{n_ok} of {n_cmp} entries are at or below the paper's value (compared at its two decimals)."]
    return "\n".join(out) + "\n"


def _subject_table1_markdown(rows: list[dict], *, note: str, subject: str, failed: tuple = ()) -> str:
    models = sorted({r["model"] for r in rows} | set(failed))
    keys = list(dict.fromkeys((r["quantity"], r["item"], r["unit"]) for r in rows))
    cell = {(r["quantity"], r["item"], r["unit"], r["model"]): r for r in rows}
    out = [f"# Table 1: RMS errors from the subject's reference ({subject})", ""]
    if note:
        out += [note, ""]
    out.append("| quantity | " + " | ".join(f"Model {m}" for m in models) + " |")
    out.append("|---|" + "---:|" * len(models))
    for k in keys:
        cells = [("failed" if m in failed else "N/A" if cell.get(k + (m,)) is None else
                  f"{cell[k + (m,)]['this_project']:.2f}") for m in models]
        out.append(f"| {k[1]} {k[0]} ({k[2]}) | " + " | ".join(cells) + " |")
    out += ["", "The paper's Table 1 is of errors from Winter's mean, so it is not set beside this subject's."]
    return "\n".join(out) + "\n"


# --------------------------------------------------------------------------- mechanisms

@dataclass(frozen=True)
class GrfFeatures:
    """Features of one model's vertical and horizontal GRF over single support.

    Attributes
    ----------
    first_peak_bw_pct, first_peak_time_s : float
        Largest vertical GRF in the first half of the window.
    trough_bw_pct, trough_time_s : float
        Smallest vertical GRF after the first peak (the midstance trough).
    second_peak_bw_pct, second_peak_time_s : float
        Largest vertical GRF after the trough -- the second hump of the
        "double bump" -- NaN when it does not rise ``GRF_PEAK_PROMINENCE_BW_PCT``
        above the trough (the force only falls after the first peak).
    grf_x_min_bw_pct, grf_x_max_bw_pct : float
        Horizontal GRF extremes.
    late_grf_x_rms_bw_pct : float
        RMS error of the horizontal GRF in the second half of the window.
    heel_rise_time_s : float
        NaN when the heel does not rise.
    """

    first_peak_bw_pct: float
    first_peak_time_s: float
    second_peak_bw_pct: float
    second_peak_time_s: float
    trough_bw_pct: float
    trough_time_s: float
    grf_x_min_bw_pct: float
    grf_x_max_bw_pct: float
    late_grf_x_rms_bw_pct: float
    heel_rise_time_s: float


def grf_features(t_s, grf_bw_pct, *, reference_grf_x_bw_pct=None, heel_rise_time_s=None) -> GrfFeatures:
    """GRF features of a trajectory: ``t_s`` (N,), ``grf_bw_pct`` (N, 2) (x, y) in % body weight."""
    t = np.asarray(t_s)
    x, y = grf_bw_pct[:, 0], grf_bw_pct[:, 1]
    half = t <= t[-1] / 2
    i1 = int(np.argmax(np.where(half, y, -np.inf)))
    it = i1 + int(np.argmin(y[i1:]))
    i2 = it + int(np.argmax(y[it:]))
    is_peak = y[i2] >= y[it] + GRF_PEAK_PROMINENCE_BW_PCT
    late = ~half
    if reference_grf_x_bw_pct is not None:
        late_rms = float(np.sqrt(np.nanmean((x[late] - reference_grf_x_bw_pct[late]) ** 2)))
    else:
        late_rms = math.nan
    return GrfFeatures(
        first_peak_bw_pct=float(y[i1]), first_peak_time_s=float(t[i1]),
        second_peak_bw_pct=float(y[i2]) if is_peak else math.nan,
        second_peak_time_s=float(t[i2]) if is_peak else math.nan,
        trough_bw_pct=float(y[it]), trough_time_s=float(t[it]),
        grf_x_min_bw_pct=float(np.min(x)), grf_x_max_bw_pct=float(np.max(x)), late_grf_x_rms_bw_pct=late_rms,
        heel_rise_time_s=math.nan if heel_rise_time_s is None else float(heel_rise_time_s))


def fit_grf_features(res) -> GrfFeatures:
    """:func:`grf_features` of a fit's re-simulation, on the reference's time samples."""
    sim, ref = res.simulation, res.reference
    grf = np.column_stack([np.interp(ref.t_s, sim.t_s, sim.grf_n[:, i]) for i in range(2)]) / sim.body_weight_n * 100
    return grf_features(ref.t_s, grf, reference_grf_x_bw_pct=ref.grf_bw_pct[:, 0],
                        heel_rise_time_s=res.heel_rise_time_s)


def mechanisms_csv(fits: dict, *, winter: GrfFeatures | None = None, reference_label: str = "winter") -> str:
    """``mechanisms.csv``: the features per model and the change each added mechanism makes (model n minus n-1).

    ``winter`` is the reference's own features, in the row named ``reference_label``
    (``winter``; ``reference`` for a subject's).
    """
    fields = list(GrfFeatures.__dataclass_fields__)
    lines = ["row," + ",".join(fields)]
    feats = {n: fit_grf_features(fits[n]) for n in sorted(fits)}
    if winter is not None:
        lines.append(f"{reference_label}," + ",".join(_f(getattr(winter, f)) for f in fields))
    for n, fe in feats.items():
        lines.append(f"model{n}," + ",".join(_f(getattr(fe, f)) for f in fields))
    for n in feats:
        if n - 1 in feats:
            a, b = feats[n - 1], feats[n]
            lines.append(f"change_model{n - 1}_to_model{n}," +
                         ",".join(_f(getattr(b, f) - getattr(a, f)) for f in fields))
    return "\n".join(lines) + "\n"


def _f(v) -> str:
    return "" if v is None or not math.isfinite(v) else f"{v:.4f}"


# --------------------------------------------------------------------------- findings

@dataclass(frozen=True)
class Finding:
    """One finding of the paper, what this run measured, and whether it is reproduced."""

    claim: str
    paper: str
    measured: str
    reproduced: bool


def findings(fits: dict, *, m1_free_hip=None, subject: GrfFeatures | None = None, m1_held=None) -> list[Finding]:
    """The paper's findings checked against this run's fits.

    ``m1_free_hip`` is an optional Model 1 fit without the pull towards
    the reference's moments, so finding 1 is not decided by the regulariser.
    ``subject`` is the GRF features of a subject's own reference (:func:`grf_features` of its
    stance-foot GRF in the window): the findings are then judged against the subject's first
    peak, midstance trough and second peak, not Winter's 111 % BW. None: the fits' reference's
    own when it is a subject's (:func:`reference_grf_features`), else Winter's numbers.
    ``m1_held`` is the Model 1 fit held at the reference's hip moment when ``fits[1]`` is not
    (on a subject, whose Model 1 fit tracks freely); default ``fits[1]`` (Winter's reference).
    """
    fe = {n: fit_grf_features(fits[n]) for n in fits}
    if subject is None:
        subject = reference_grf_features(fits)[0]
    # Claims are the same text for every subject (a cohort counts them by claim); numbers go in `measured`.
    whose = "Winter's" if subject is None else "the subject's"
    out = []
    if 1 in fits:
        from gaitladder.fitting import tracking_cost
        r1 = fits[1] if m1_held is None else m1_held
        pinned = r1.moment_rms_nm["stance_hip"]
        if m1_free_hip is not None:
            c_pin = tracking_cost(r1.simulation, r1.reference, options=r1.options, with_moments=False)
            c_free = tracking_cost(m1_free_hip.simulation, m1_free_hip.reference, options=m1_free_hip.options,
                                   with_moments=False)
            ok = c_pin <= 1.25 * c_free
            measured = (f"with the hip moment {pinned:.3f} N*m RMS from {whose} the tracking cost is {c_pin:.4f}; "
                        f"left free (no pull) it is {c_free:.4f}, with the hip moment "
                        f"{m1_free_hip.moment_rms_nm['stance_hip']:.2f} N*m RMS from {whose} -- {whose} moment "
                        f"{'loses less than 25 %' if ok else 'loses more than 25 %'} of the tracking")
        else:
            ok = pinned < 1.0
            measured = f"hip moment RMS from {whose} {pinned:.3f} N*m"
        claim = ("M1: Winter's mean hip moment is what the kinematics need (it keeps the HAT vertical)"
                 if subject is None else "M1: the subject's reference hip moment is what the kinematics need")
        out.append(Finding(claim, "RMS ~1e-5 N*m (Winter's mean)" if subject is not None else "RMS ~1e-5 N*m",
                           measured, bool(ok)))
    first = WINTER_FIRST_VERTICAL_PEAK_BW_PCT if subject is None else subject.first_peak_bw_pct
    for n, quoted in ((2, "88 % BW"), (3, "94 % BW")):
        if n in fe:
            p = fe[n].first_peak_bw_pct
            ok = p < first - 5.0
            extra = ""
            if n == 3:
                ok = ok and fe[n].trough_bw_pct < p - GRF_PEAK_PROMINENCE_BW_PCT
                extra = f", midstance trough {fe[n].trough_bw_pct:.1f} % BW at {fe[n].trough_time_s:.3f} s"
                if subject is not None:
                    extra += f" (the subject's {subject.trough_bw_pct:.1f} % BW at {subject.trough_time_s:.3f} s)"
            if subject is None:
                claim, own = f"M{n}: first vertical GRF peak below Winter's 111 % BW", ""
            else:
                claim = f"M{n}: first vertical GRF peak more than 5 % BW below the subject's own first peak"
                own = f" vs the subject's {first:.1f} % BW at {subject.first_peak_time_s:.3f} s"
            out.append(Finding(claim + (" with a midstance trough" if n == 3 else ""),
                               quoted if subject is None else f"{quoted} vs Winter's 111 % BW",
                               f"{p:.1f} % BW at {fe[n].first_peak_time_s:.3f} s{own}{extra}", bool(ok)))
    if fe:
        has = {n: math.isfinite(f.second_peak_bw_pct) for n, f in fe.items()}
        ok = all(has[n] == (n >= 4) for n in has)
        measured = "; ".join(f"M{n}: " + (f"{fe[n].second_peak_bw_pct:.1f} % BW at {fe[n].second_peak_time_s:.3f} s"
                                           if has[n] else "none") for n in sorted(has))
        if subject is not None:
            own = (f"{subject.second_peak_bw_pct:.1f} % BW at {subject.second_peak_time_s:.3f} s"
                   if math.isfinite(subject.second_peak_bw_pct) else "none in the window")
            measured += f" (the subject's own: {own})"
        out.append(Finding("Only the models with heel rise (M4, M5) show the second vertical GRF peak (a rise of "
                           f">= {GRF_PEAK_PROMINENCE_BW_PCT:g} % BW after the midstance trough)",
                           "M4, M5 only", measured, bool(ok)))
    if 3 in fe and 4 in fe:
        a, b = fe[3].late_grf_x_rms_bw_pct, fe[4].late_grf_x_rms_bw_pct
        out.append(Finding("Heel rise lowers the horizontal GRF error in late single support (M4 vs M3)",
                           "Table 1 x: 6.38 -> 1.28 % BW (whole window)",
                           f"second-half horizontal GRF RMS {a:.2f} -> {b:.2f} % BW", bool(b < a)))
    if 4 in fits and 5 in fits:
        stance = ("stance_ankle", "stance_knee", "stance_hip")
        a = np.mean([fits[4].moment_rms_nm[j] for j in stance])
        b = np.mean([fits[5].moment_rms_nm[j] for j in stance])
        out.append(Finding(f"M5 (swing leg) brings the stance moments back near {whose} (vs M4)",
                           "mean stance moment RMS 23.3 -> 15.6 N*m", f"{a:.2f} -> {b:.2f} N*m", bool(b < a)))
    return out


def reference_grf_features(fits: dict) -> tuple[GrfFeatures | None, str]:
    """(features, name) of the fits' reference GRF when it is a subject's (not Winter's) and known in the whole
    window; (None, "Winter's mean") otherwise, where the findings keep Winter's published numbers."""
    if not fits:
        return None, "Winter's mean"
    ref = next(iter(fits.values())).reference
    if getattr(ref, "is_winter", True) or not np.all(np.isfinite(ref.grf_bw_pct)):
        return None, "Winter's mean"
    return grf_features(ref.t_s, ref.grf_bw_pct), getattr(ref, "subject", "the subject")


def findings_markdown(items: list[Finding], *, preface: str = "", subject: str | None = None) -> str:
    """``findings.md``; with ``subject`` the title says the findings are judged against that subject."""
    title = "# Findings of McGrath, Howard & Baker (2015), checked by this run"
    if subject is not None:
        title += f" against the subject's reference ({subject})"
    out = [title, ""]
    if preface:
        out += [preface, ""]
    out += ["| finding | paper | this run | reproduced |", "|---|---|---|---|"]
    for f in items:
        out.append(f"| {f.claim} | {f.paper} | {f.measured} | {'yes' if f.reproduced else 'no'} |")
    n = sum(f.reproduced for f in items)
    out += ["", f"{n} of {len(items)} findings reproduced."]
    return "\n".join(out) + "\n"


__all__ = ["table1_rows", "table1_csv", "table1_markdown", "GrfFeatures", "grf_features", "fit_grf_features",
           "mechanisms_csv", "Finding", "findings", "findings_markdown", "reference_grf_features", "FIRST_VERTICAL_PEAK_BW_PCT"]
