"""Cohort figures: per model, every subject's ground reaction force over single support and the cohort mean ± SD band, as PNG files.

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


__all__ = ["build_cohort_grf_figure", "write_cohort_figures", "grf_on_window", "WINDOW_PCT"]
