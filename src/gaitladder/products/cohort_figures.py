"""Cohort figures: per model, every subject's ground reaction force over single support with the cohort mean ± SD band, and the spread of each GRF feature over subjects, as PNG files.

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


def build_cohort_grf_figure(model_number: int, fits: dict, *, dpi: float = 110) -> Figure:
    """Figure of one model: vertical and horizontal GRF of each subject (thin) and mean ± SD (band).

    Parameters
    ----------
    model_number : int
    fits : dict of str to FitResult
        Subject id -> that subject's fit of the model (at least one).
    """
    if not fits:
        raise ValueError(f"no fits of model {model_number} to plot; give at least one subject's fit")
    fig = Figure(figsize=(9.0, 3.6), dpi=dpi)
    FigureCanvasAgg(fig)
    curves = np.stack([grf_on_window(f) for f in fits.values()])  # (subjects, 101, 2)
    colour = model_colour(model_number)
    for k, (comp, title) in enumerate(((1, "vertical GRF"), (0, "horizontal GRF"))):
        ax = fig.add_subplot(1, 2, k + 1)
        for c in curves:
            ax.plot(WINDOW_PCT, c[:, comp], color=colour, lw=0.6, alpha=0.45)
        mean = curves[:, :, comp].mean(axis=0)
        if len(curves) > 1:
            sd = curves[:, :, comp].std(axis=0, ddof=1)
            ax.fill_between(WINDOW_PCT, mean - sd, mean + sd, color=colour, alpha=0.2, lw=0, label="mean ± SD")
        ax.plot(WINDOW_PCT, mean, color=colour, lw=2.0, label="cohort mean")
        ax.set_title(f"{model_label(model_number)}: {title}", fontsize=9)
        ax.set_xlabel("% of single support")
        ax.set_ylabel("% body weight")
        ax.grid(alpha=0.3)
        if k == 0:
            ax.legend(fontsize=7, loc="best", title=f"{len(curves)} subject(s)", title_fontsize=7)
    fig.tight_layout()
    return fig


def write_cohort_figures(by_model: dict, out_dir, *, dpi: float = 110) -> list[Path]:
    """Write ``grf_model<N>.png`` for each model of ``by_model`` ({model: {subject_id: FitResult}}) with fits."""
    out = []
    for n in sorted(by_model):
        if by_model[n]:
            out.append(save_figure(build_cohort_grf_figure(n, by_model[n], dpi=dpi), Path(out_dir) / f"grf_model{n}.png"))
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


__all__ = ["build_cohort_grf_figure", "write_cohort_figures", "grf_on_window", "WINDOW_PCT",
           "build_grf_feature_figure", "write_grf_feature_figure"]
