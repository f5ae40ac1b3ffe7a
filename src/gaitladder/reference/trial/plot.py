"""A figure of one GaitTrial: each leg's joint angles and each foot's GRF against percent of stride (kept apart from the reading)."""
from __future__ import annotations

from gaitladder.storage.atomic import atomic_path


def plot_trial(trial, path) -> None:
    """Write a PNG of ``trial``'s angles (deg) and GRF (N/kg) to ``path`` atomically."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
    pct = trial.percent_stride
    for ax, prefix, title in ((axes[0, 0], "", f"{trial.side} leg"), (axes[0, 1], "contralateral_", "other leg")):
        for name in ("hip_flexion", "knee_flexion", "ankle_dorsiflexion"):
            ax.plot(pct, trial.columns[f"{prefix}{name}_deg"], label=name.replace("_", " "))
        ax.set_title(title)
        ax.set_ylabel("angle, deg")
        ax.legend(fontsize=8)
    for ax, prefix in ((axes[1, 0], ""), (axes[1, 1], "contralateral_")):
        for comp in ("anterior", "vertical"):
            col = f"{prefix}grf_{comp}_N_per_kg"
            if col in trial.columns:
                ax.plot(pct, trial.columns[col], label=f"GRF {comp}")
        ax.set_ylabel("GRF on the body, N/kg")
        ax.set_xlabel("% of stride")
        ax.legend(fontsize=8)
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=100)
    plt.close(fig)
