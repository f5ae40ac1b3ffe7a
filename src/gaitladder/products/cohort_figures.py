"""Cohort figures: per model (and group), every subject's ground reaction force over single support with the cohort mean ± SD band beside the subjects' measured GRF (mean ± SD), and the spread of each GRF feature over subjects, as PNG files.

Time is normalised to % of the single-support window so subjects with
different stride times share one axis. Agg canvas only (no ``pyplot``), as in
:mod:`gaitladder.products.figures`.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from gaitladder.products.figures import model_colour, model_label, save_figure

WINDOW_PCT = np.linspace(0.0, 100.0, 101)
"""Common abscissa of the cohort figures, % of the single-support window."""


def grf_on_window(fit) -> np.ndarray:
    """A fit's re-simulated GRF (x, y) in % body weight on :data:`WINDOW_PCT`, shape (101, 2)."""
    sim = fit.simulation
    pct = sim.t_s / sim.t_s[-1] * 100.0
    grf = sim.grf_n / sim.body_weight_n * 100.0
    return np.column_stack([np.interp(WINDOW_PCT, pct, grf[:, i]) for i in range(2)])


def measured_grf_on_window(fit) -> np.ndarray:
    """The subject's own GRF (x, y) that ``fit`` tracked (its reference: a trial's stance-foot plate), % body
    weight on :data:`WINDOW_PCT`, shape (101, 2); NaN where the reference has none."""
    ref = fit.reference
    t = np.asarray(ref.t_s, dtype=float)
    pct = (t - t[0]) / (t[-1] - t[0]) * 100.0
    out = np.full((len(WINDOW_PCT), 2), np.nan)
    for i in range(2):
        y = np.asarray(ref.grf_bw_pct[:, i], dtype=float)
        ok = np.isfinite(y)
        if ok.sum() >= 2:
            out[:, i] = np.interp(WINDOW_PCT, pct[ok], y[ok], left=np.nan, right=np.nan)
    return out


MEASURED_COLOUR = "#222222"
"""The subjects' measured GRF in the cohort figures (mean dashed, ± SD band grey)."""


def _mean_sd(curves: np.ndarray) -> tuple[np.ndarray, np.ndarray | None, int]:
    """(mean, SD or None, n) over the first axis, ignoring NaN; SD only where at least two curves have a value."""
    finite = np.isfinite(curves)
    n = int(finite.all(axis=1).sum()) if curves.ndim == 2 else 0
    count = finite.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(count > 0, np.nansum(curves, axis=0) / np.maximum(count, 1), np.nan)
        sd = np.sqrt(np.nansum((curves - mean) ** 2, axis=0) / np.maximum(count - 1, 1))
    sd = np.where(count > 1, sd, np.nan)
    return mean, (sd if np.any(np.isfinite(sd)) else None), n


def _group_rows(ids, groups: dict | None) -> list[tuple[str, list]]:
    """(label, subject ids): one row per named group (first-seen order) when any subject has one, else all."""
    names = []
    for sid in ids:
        g = (groups or {}).get(sid)
        if g and g not in names:
            names.append(g)
    if not names:
        return [("all subjects", list(ids))]
    rows = [(g, [s for s in ids if (groups or {}).get(s) == g]) for g in names]
    rest = [s for s in ids if not (groups or {}).get(s)]
    return rows + ([("no group", rest)] if rest else [])


def build_cohort_grf_figure(model_number: int, fits: dict, *, groups: dict | None = None,
                            dpi: float = 110) -> Figure:
    """Figure of one model beside the subjects' own GRF: vertical and horizontal GRF, one row per group.

    Each panel: every subject's re-simulated GRF (thin, the model's colour), their mean ± SD (band), and the
    same subjects' measured GRF (what each fit tracked: a trial's stance-foot plate) as mean (dashed, dark) ±
    SD (grey band). The rows share their y axes.

    Parameters
    ----------
    model_number : int
    fits : dict of str to FitResult
        Subject id -> that subject's fit of the model (at least one).
    groups : dict of str to (str or None), optional
        Each subject's group; with any named group, one row of panels per group (subjects without one in a
        last ``no group`` row), else one row over all subjects.
    """
    if not fits:
        raise ValueError(f"no fits of model {model_number} to plot; give at least one subject's fit")
    rows = _group_rows(list(fits), groups)
    model_curves = {sid: grf_on_window(f) for sid, f in fits.items()}  # (101, 2) each
    measured = {sid: measured_grf_on_window(f) for sid, f in fits.items()}
    fig = Figure(figsize=(9.0, 1.0 + 2.9 * len(rows)), dpi=dpi)
    FigureCanvasAgg(fig)
    colour = model_colour(model_number)
    axes = fig.subplots(len(rows), 2, squeeze=False, sharex=True, sharey="col")
    for r, (label, ids) in enumerate(rows):
        sim = np.stack([model_curves[s] for s in ids])
        meas = np.stack([measured[s] for s in ids])
        for k, (comp, title) in enumerate(((1, "vertical GRF (+ up)"), (0, "horizontal GRF (+ forward)"))):
            ax = axes[r, k]
            m_mean, m_sd, m_n = _mean_sd(meas[:, :, comp])
            if m_n or np.any(np.isfinite(m_mean)):
                if m_sd is not None:
                    ax.fill_between(WINDOW_PCT, m_mean - m_sd, m_mean + m_sd, color=MEASURED_COLOUR, alpha=0.13,
                                    lw=0, label="measured ± SD")
                ax.plot(WINDOW_PCT, m_mean, color=MEASURED_COLOUR, lw=1.8, ls="--", label="measured mean")
            for c in sim:
                ax.plot(WINDOW_PCT, c[:, comp], color=colour, lw=0.6, alpha=0.4)
            mean = sim[:, :, comp].mean(axis=0)
            if len(sim) > 1:
                sd = sim[:, :, comp].std(axis=0, ddof=1)
                ax.fill_between(WINDOW_PCT, mean - sd, mean + sd, color=colour, alpha=0.22, lw=0,
                                label=f"M{model_number} ± SD")
            ax.plot(WINDOW_PCT, mean, color=colour, lw=2.0, label=f"M{model_number} mean (thin: each subject)")
            where = "" if len(rows) == 1 and label == "all subjects" else f"{label}: "
            ax.set_title(f"{where}{title}, n = {len(ids)}", fontsize=9)
            if r == len(rows) - 1:
                ax.set_xlabel("% of single support")
            ax.set_ylabel("% body weight", fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=7, frameon=False)
    fig.suptitle(f"{model_label(model_number)} beside the subjects' measured GRF (each fit's own reference): "
                 "mean ± SD across subjects", fontsize=9)
    fig.tight_layout(rect=(0, 0.05, 1, 0.97))
    return fig


def write_cohort_figures(by_model: dict, out_dir, *, groups: dict | None = None, dpi: float = 110) -> list[Path]:
    """Write ``grf_model<N>.png`` for each model of ``by_model`` ({model: {subject_id: FitResult}}) with fits,
    one row of panels per group of ``groups`` ({subject_id: group or None}) when it names any."""
    out = []
    for n in sorted(by_model):
        if by_model[n]:
            out.append(save_figure(build_cohort_grf_figure(n, by_model[n], groups=groups, dpi=dpi),
                                   Path(out_dir) / f"grf_model{n}.png"))
    return out


def build_grf_feature_figure(rows, *, dpi: float = 100) -> Figure:
    """Figure of each GRF feature's distribution over subjects, per model: a box (median, quartiles) and every subject.

    Parameters
    ----------
    rows : sequence of dict
        Per-subject rows with keys ``subject_id``, ``model`` (int), ``feature``
        (a :class:`gaitladder.products.tables.GrfFeatures` field), ``unit``
        (``% BW`` or ``s``) and ``value`` (float in ``unit``; NaN when the
        feature is absent, e.g. no second vertical peak: left out, and the
        count under the box says how many subjects have it).
    """
    rows = list(rows)
    if not rows:
        raise ValueError("no per-subject GRF features to plot; give at least one subject's row")
    features = list(dict.fromkeys(r["feature"] for r in rows))
    models = sorted({int(r["model"]) for r in rows})
    units = {r["feature"]: r["unit"] for r in rows}
    ncol = min(5, len(features))
    nrow = -(-len(features) // ncol)
    fig = Figure(figsize=(2.3 * ncol + 0.6, 2.5 * nrow + 0.4), dpi=dpi)
    FigureCanvasAgg(fig)
    for k, name in enumerate(features):
        ax = fig.add_subplot(nrow, ncol, k + 1)
        present = 0
        for pos, n in enumerate(models):
            vals = np.array([float(r["value"]) for r in rows if r["feature"] == name and int(r["model"]) == n])
            vals = vals[np.isfinite(vals)]
            colour = model_colour(n)
            present += len(vals)
            if len(vals):
                ax.boxplot(vals, positions=[pos], widths=0.55, showfliers=False, medianprops={"color": colour},
                           boxprops={"color": colour}, whiskerprops={"color": colour}, capprops={"color": colour})
                # Evenly spread offsets (not random jitter): the same input always gives the same picture.
                offsets = np.linspace(-0.18, 0.18, len(vals)) if len(vals) > 1 else np.zeros(1)
                ax.scatter(pos + offsets, vals, s=9, color=colour, alpha=0.75, zorder=3, lw=0)
            ax.annotate(f"n={len(vals)}", (pos, 0.0), xycoords=("data", "axes fraction"), xytext=(0, 2),
                        textcoords="offset points", ha="center", va="bottom", fontsize=6, color="#555")
        if not present:  # e.g. no fit shows a second vertical peak or a heel rise
            ax.text(0.5, 0.5, "absent in every fit", transform=ax.transAxes, ha="center", va="center",
                    fontsize=7, color="#555")
            ax.set_yticks([])
        ax.set_xticks(range(len(models)), [f"M{n}" for n in models], fontsize=7)
        ax.set_xlim(-0.6, len(models) - 0.4)
        ax.set_title(f"{name} ({units[name]})", fontsize=7)
        ax.tick_params(axis="y", labelsize=6)
        ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    return fig


def write_grf_feature_figure(rows, out_path, *, dpi: float = 100) -> Path:
    """Write :func:`build_grf_feature_figure` of ``rows`` as a PNG file at ``out_path`` (atomically)."""
    return save_figure(build_grf_feature_figure(rows, dpi=dpi), out_path)


__all__ = ["build_cohort_grf_figure", "write_cohort_figures", "grf_on_window", "measured_grf_on_window", "WINDOW_PCT",
           "build_grf_feature_figure", "write_grf_feature_figure"]
