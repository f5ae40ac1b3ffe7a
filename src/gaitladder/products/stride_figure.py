"""Figure 6 (``figure6_stride.png``): Model 6's whole stride against Winter's -- both feet's and the total GRF, both legs' joint angles, the events."""
from __future__ import annotations

from matplotlib.figure import Figure

from gaitladder.products.figures import REFERENCE_COLOUR, save_figure

FIGURE6_FILE = "figure6_stride.png"
FOOT_COLOURS = {"reference": "#d62728", "other": "#1f77b4"}
TOTAL_COLOUR = "#2ca02c"
_EVENT_LABELS = {"foot_flat": "FF", "other_toe_off": "OTO", "heel_rise": "HR", "other_heel_strike": "OHS",
                 "toe_off": "TO"}


def build_figure6(fit_curves, winter_curves, *, dpi: float = 110) -> Figure:
    """Vertical and horizontal GRF (each foot and the total) and the joint angles of both legs over the stride.

    ``fit_curves``, ``winter_curves``: :class:`gaitladder.products.stride.StrideCurves`. Model lines solid,
    Winter's dashed; the fit's events (reference leg) as vertical lines.
    """
    fig = Figure(figsize=(12, 9), dpi=dpi)
    axes = fig.subplots(3, 2)
    for col, (axis, name) in enumerate(((1, "vertical"), (0, "horizontal"))):
        ax = axes[0, col]
        for leg in ("reference", "other"):
            ax.plot(fit_curves.pct, fit_curves.foot_grf_bw_pct[leg][:, axis], color=FOOT_COLOURS[leg],
                    label=f"{leg} foot, Model 6")
            ax.plot(winter_curves.pct, winter_curves.foot_grf_bw_pct[leg][:, axis], color=FOOT_COLOURS[leg],
                    ls="--", label=f"{leg} foot, Winter")
        ax.plot(fit_curves.pct, fit_curves.total_grf_bw_pct[:, axis], color=TOTAL_COLOUR, lw=2, label="total, Model 6")
        ax.plot(winter_curves.pct, winter_curves.total_grf_bw_pct[:, axis], color=REFERENCE_COLOUR, ls="--",
                label="total, Winter")
        ax.set_title(f"{name} GRF")
        ax.set_ylabel("% body weight")
    for k, joint in enumerate(("hip", "knee", "ankle")):
        ax = axes[1 + k // 2, k % 2]
        for leg in ("reference", "other"):
            ax.plot(fit_curves.pct, fit_curves.joint_angles_deg[f"{leg}_{joint}"], color=FOOT_COLOURS[leg],
                    label=f"{leg} leg, Model 6")
            ax.plot(winter_curves.pct, winter_curves.joint_angles_deg[f"{leg}_{joint}"], color=FOOT_COLOURS[leg],
                    ls="--", label=f"{leg} leg, Winter")
        ax.set_title({"hip": "hip flexion", "knee": "knee flexion", "ankle": "ankle dorsiflexion"}[joint])
        ax.set_ylabel("deg")
    axes[2, 1].axis("off")
    for ax in axes.ravel()[:5]:
        ax.set_xlim(0, 100)
        for name, pct in fit_curves.events_pct.items():
            ax.axvline(pct, color="0.6", lw=0.8)
            ax.text(pct, 1.0, _EVENT_LABELS.get(name, name), transform=ax.get_xaxis_transform(), fontsize=7,
                    ha="center", va="bottom", color="0.4")
        ax.set_xlabel("% of the stride (reference heel strike = 0)")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    axes[2, 1].legend(handles, labels, loc="center", fontsize=9)
    axes[2, 1].text(0.0, 0.02, "Events (reference leg, from the fit): FF foot flat, OTO other toe-off, HR heel rise,\n"
                               "OHS other heel strike, TO toe-off. The second half is the first through the\n"
                               "left-right swap (half stride + swap map).", transform=axes[2, 1].transAxes,
                    fontsize=8, va="bottom")
    fig.suptitle("Model 6: the whole stride with double support, tracked against Winter (1991)")
    fig.tight_layout()
    return fig


def figure6_stride(fit_curves, winter_curves, out_path, *, dpi: float = 110):
    """Write :func:`build_figure6` as a PNG (atomically); returns the path list of :func:`save_figure`."""
    return save_figure(build_figure6(fit_curves, winter_curves, dpi=dpi), out_path)


__all__ = ["FIGURE6_FILE", "build_figure6", "figure6_stride"]
