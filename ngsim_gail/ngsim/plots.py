"""Figures of the NGSIM study, written headless (Agg) to PNG files."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from . import metrics as M

_UNITS = {"position": "m", "speed": "m/s", "lane_offset": "m", "lateral": "m"}


def _save(fig, path: Path) -> Path:
    from ngsim_gail.base.outputs import atomic_path

    with atomic_path(Path(path)) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return Path(path)


def plot_rwse(table: pd.DataFrame, path: str | Path) -> Path:
    """RWSE against horizon, one line per model, one panel per quantity."""
    fig, axes = plt.subplots(1, len(_UNITS), figsize=(4.7 * len(_UNITS), 4))
    hs = list(M.HORIZONS_S)
    for ax, name in zip(axes, _UNITS):
        for _, row in table.iterrows():
            ax.plot(hs, [row[f"rwse_{name}_{h:g}s"] for h in hs], marker="o", label=row["model"])
        ax.set_xlabel("horizon (s)")
        ax.set_ylabel(f"RWSE ({_UNITS[name]})")
        ax.set_title("lateral position across the road" if name == "lateral" else name.replace("_", " "))
        ax.grid(alpha=0.3)
    axes[0].legend()
    fig.tight_layout()
    return _save(fig, path)


def plot_distributions(samples: dict[str, dict[str, np.ndarray]], path: str | Path) -> Path:
    """Histogram overlays of the emergent quantities, human and every model."""
    names = list(M.HISTOGRAM_RANGES)
    fig, axes = plt.subplots(1, len(names), figsize=(4 * len(names), 3.6))
    for ax, q in zip(axes, names):
        lo, hi = M.HISTOGRAM_RANGES[q]
        edges = np.linspace(lo, hi, M.HISTOGRAM_BINS + 1)
        for model, em in samples.items():
            ax.stairs(M.histogram(em[q].reshape(-1), q), edges, label=model,
                      linewidth=2.0 if model == "human" else 1.2)
        ax.set_title(q)
        ax.set_yscale("log")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def plot_thesis_errors(curves: pd.DataFrame, path: str | Path) -> Path:
    """Figure 4.6: mean distance between expert and generated ego positions per iteration, per
    algorithm (mean over seeds as a line, each seed faint)."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for algo, part in curves.groupby("algo"):
        wide = part.pivot(index="iteration", columns="seed", values="position_error_m")
        lines = ax.plot(wide.index, wide.mean(axis=1), label=f"{algo} (mean of {wide.shape[1]} seeds)")
        ax.plot(wide.index, wide.to_numpy(), color=lines[0].get_color(), alpha=0.25, linewidth=0.8)
    ax.set_xlabel("iteration")
    ax.set_ylabel("mean distance expert - generated ego (m)")
    ax.set_title("single overtaking trajectory (thesis Fig. 4.6)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    return _save(fig, path)
