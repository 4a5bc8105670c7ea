"""Closed-loop rollouts of one driver model over held-out vehicles, recorded step by step.

A :class:`Model` names how the ego is driven: the recording itself (``human``, the reference
that the metrics compare against), a callable ``obs -> action`` through the env's kinematic
model (constant velocity, behavioural cloning, GAIL / WGAIL-GP policies) or SUMO's own models.
:func:`run_model` drives every ego ``n_rollouts`` times from its first recorded frame for
``horizon`` steps and returns (vehicle, rollout, step) arrays, with the collision and off-road
flags of every step. By default a rollout runs its whole horizon through such events (as in Kuefler
et al., whose off-road *duration* needs it); with ``terminate_on_events`` it ends at the first
collision, off-road or reversing step, and later steps are NaN. A rollout also ends when the ego
leaves the network. SUMO writes each rollout's FCD file.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from tqdm.auto import tqdm

from ngsim_gail.base.outputs import write_text
from ngsim_gail.envs.env import NgsimI80Env
from ngsim_gail.envs.features import feature_index

from .metrics import inverse_ttc

SERIES = ("x_m", "y_m", "speed_mps", "heading_rad", "lane_offset_m", "lane_id", "inv_ttc_per_s", "collision",
          "offroad")
"""Per-step series; ``collision`` and ``offroad`` are the env's flags (1.0 / 0.0)."""


@dataclass
class Model:
    """A driver model: ``driver`` is the env's (``expert``, ``policy`` or ``sumo``); ``act`` maps an
    observation to an action for the ``policy`` driver; ``deterministic`` models are rolled out
    once per vehicle when the background is replayed (every rollout would be identical)."""

    name: str
    driver: str
    act: Callable[[np.ndarray], np.ndarray] | None = None
    deterministic: bool = False
    source: str = ""


@dataclass
class RolloutSet:
    """Arrays of shape (vehicles, rollouts, horizon + 1) per series, plus per-rollout outcomes."""

    model: str
    ego_ids: list[int]
    series: dict[str, np.ndarray]
    steps: np.ndarray
    """(vehicles, rollouts) steps driven before the episode ended."""
    end: np.ndarray
    """(vehicles, rollouts) str: what ended the rollout: ``horizon``, ``left-network``, or (with
    ``terminate_on_events``) ``collision``, ``offroad`` or ``reversing``."""
    fcd_files: list[str] = field(default_factory=list)


def _inverse_ttc_from_beam(obs: np.ndarray, n_beams: int, max_range_m: float) -> float:
    """Inverse TTC (1/s) to whatever the straight-ahead beam hits: gap = range - length / 2 (the
    beam starts at the ego's centre), closing speed = -range rate."""
    fi = feature_index(n_beams)
    rng, rate = float(obs[fi["beam0_range_m"]][0]), float(obs[fi["beam0_range_rate_mps"]][0])
    length = float(obs[fi["length_m"]][0])
    if rng >= max_range_m:
        return 0.0
    return float(inverse_ttc(rng - 0.5 * length, -rate, 0.0))


def run_model(traj, model: Model, ego_ids: list[int], n_rollouts: int, horizon: int = 100,
              background: str = "replay", seed: int = 0, fcd_dir: str | Path | None = None,
              n_beams: int = 20, progress: bool = True, terminate_on_events: bool = False) -> RolloutSet:
    """Drive each of ``ego_ids`` ``n_rollouts`` times with ``model`` (see module doc)."""
    reps = 1 if (model.deterministic and background == "replay") else int(n_rollouts)
    m, T = len(ego_ids), horizon + 1
    series = {k: np.full((m, reps, T), np.nan) for k in SERIES}
    steps = np.zeros((m, reps), np.int64)
    end = np.empty((m, reps), dtype=object)
    fcd = None
    if fcd_dir is not None:
        Path(fcd_dir).mkdir(parents=True, exist_ok=True)
        fcd = str(Path(fcd_dir) / "rollout-{episode}.xml.gz")
    env = NgsimI80Env(traj, horizon=horizon, driver=model.driver, background=background, fcd_output=fcd,
                      n_beams=n_beams, terminate_on_flags=terminate_on_events)
    torch.manual_seed(seed)
    low, high = env.action_space.low, env.action_space.high
    index = []
    try:
        bar = tqdm(total=m * reps, desc=f"rollouts {model.name}", unit="rollout", disable=not progress)
        for i, ego in enumerate(ego_ids):
            for j in range(reps):
                obs, info = env.reset(seed=int(np.random.SeedSequence([seed, i, j]).generate_state(1)[0]),
                                      options={"ego_id": int(ego)})
                k, done, term = 0, False, False
                while True:
                    for name, key in (("x_m", "ego_x_m"), ("y_m", "ego_y_m"), ("speed_mps", "ego_speed_mps"),
                                      ("heading_rad", "ego_heading_rad"), ("lane_offset_m", "lane_offset_m"),
                                      ("lane_id", "lane_id"), ("collision", "collision"),
                                      ("offroad", "offroad")):
                        series[name][i, j, k] = info[key]
                    series["inv_ttc_per_s"][i, j, k] = _inverse_ttc_from_beam(obs, n_beams, env.max_range_m)
                    if done:
                        break
                    action = np.zeros(2, np.float32) if model.act is None else \
                        np.clip(np.asarray(model.act(obs), np.float32), low, high)
                    obs, _, term, trunc, info = env.step(action)
                    k, done = k + 1, term or trunc
                steps[i, j] = k
                end[i, j] = "horizon" if not term else next(
                    (f for f in ("collision", "offroad", "reversing") if terminate_on_events and info[f]),
                    "left-network")
                index.append({"episode": len(index), "ego_id": int(ego), "rollout": j, "steps": k,
                              "end": end[i, j]})
                bar.update()
        bar.close()
    finally:
        env.close()
    files = []
    if fcd_dir is not None:
        files = [str(Path(fcd_dir) / f"rollout-{r['episode']}.xml.gz") for r in index]
        for r, f in zip(index, files):
            r["fcd_file"] = Path(f).name
        write_text(Path(fcd_dir) / "rollouts.csv", pd.DataFrame(index).to_csv(index=False))
    return RolloutSet(model.name, [int(e) for e in ego_ids], series, steps, end, files)
