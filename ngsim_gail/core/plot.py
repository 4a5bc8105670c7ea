"""The thesis' learning-curve figures (Greveling figs. 4.2-4.4) from run directories.

One panel per env; one line per algorithm (and variant, :func:`curve_label`): the mean over seeds of a
metrics column (default the scaled return: 0 = random policy, 1 = solved) against iterations, with a
±1 std band; the random policy as a dotted line.
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from ngsim_gail.base.errors import BadInputError
from ngsim_gail.base.outputs import (
    atomic_path,
    refuse_existing,
)

COLORS = {"gail": "tab:blue", "gail, gp on D": "tab:cyan", "wgail": "tab:purple", "wgail-gp": "tab:orange",
          "trpo": "tab:gray"}


def curve_label(config: dict) -> str:
    """One line per algorithm and per variant of it: GAIL with a gradient-penalised discriminator
    (``gail_gp_lambda``) and GRU policies get lines of their own."""
    label = config["algo"]
    if label == "gail" and config.get("gail_gp_lambda"):
        label += ", gp on D"
    return label + (", GRU" if config.get("policy") == "gru" else "")


class PlotError(BadInputError):
    """A run directory lacks what a plot needs."""


def read_run(run_dir: str | Path) -> tuple[dict, dict, pd.DataFrame]:
    run_dir = Path(run_dir)
    try:
        config = json.loads((run_dir / "config.json").read_text())
        reference = json.loads((run_dir / "reference.json").read_text())
        metrics = pd.read_csv(run_dir / "metrics.csv")
    except FileNotFoundError as exc:
        raise PlotError(f"{run_dir}: not a run directory (missing {Path(exc.filename).name})") from exc
    except (json.JSONDecodeError, pd.errors.ParserError) as exc:
        raise PlotError(f"{run_dir}: unreadable run files ({exc})") from exc
    return config, reference, metrics


def aggregate(frames: list[pd.DataFrame], metric: str) -> pd.DataFrame:
    """Mean and std of ``metric`` per iteration over runs (iterations present in every run)."""
    wide = pd.concat([f.set_index("iteration")[metric].rename(i) for i, f in enumerate(frames)], axis=1)
    wide = wide.dropna(how="any") if len(frames) > 1 else wide
    return pd.DataFrame({"mean": wide.mean(axis=1), "std": wide.std(axis=1, ddof=0).fillna(0.0),
                         "runs": wide.notna().sum(axis=1)})


IMAGE_FORMATS = ("png", "pdf", "svg")


def plot_runs(run_dirs: list[str | Path], out: str | Path, metric: str = "scaled_return",
              force: bool = False, title: str | None = None) -> Path:
    out = Path(out)
    if out.suffix.lower().lstrip(".") not in IMAGE_FORMATS:
        raise PlotError(f"{out}: expected an image file name ending in {', '.join('.' + f for f in IMAGE_FORMATS)}, "
                        f"got {out.suffix or 'no extension'!r}")
    refuse_existing([out], force)
    groups: dict[str, dict[str, list[pd.DataFrame]]] = {}
    randoms: dict[str, list[float]] = {}
    for run_dir in run_dirs:
        config, reference, metrics = read_run(run_dir)
        if metric not in metrics.columns:
            raise PlotError(f"{run_dir}: metrics.csv has no column {metric!r}")
        if metrics.empty:
            raise PlotError(f"{run_dir}: metrics.csv has no iterations yet")
        env = config["env_id"]
        groups.setdefault(env, {}).setdefault(curve_label(config), []).append(metrics)
        randoms.setdefault(env, []).append(0.0 if metric == "scaled_return" else reference["random_return"])

    fig, axes = plt.subplots(1, len(groups), figsize=(6 * len(groups), 4.2), squeeze=False)
    for ax, (env, algos) in zip(axes[0], sorted(groups.items())):
        for algo, frames in sorted(algos.items()):
            agg = aggregate(frames, metric)
            color = COLORS.get(algo)
            ax.plot(agg.index, agg["mean"], color=color, label=f"{algo} (n={len(frames)})")
            ax.fill_between(agg.index, agg["mean"] - agg["std"], agg["mean"] + agg["std"], color=color,
                            alpha=0.25, linewidth=0)
        ax.axhline(float(np.mean(randoms[env])), color="tab:green", linestyle=":", label="random policy")
        ax.set_title(env)
        ax.set_xlabel("iteration")
        ax.set_ylabel(metric.replace("_", " "))
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    try:
        with atomic_path(out) as tmp:
            fig.savefig(tmp, dpi=120, format=out.suffix.lower().lstrip("."))
    finally:
        plt.close(fig)
    return out
