"""The thesis' single-trajectory experiment (Greveling §4.2.2, Figure 4.6).

One 100-step trajectory holding an overtaking manoeuvre, found by
:func:`~ngsim_gail.ngsim.manoeuvres.find_overtakes` (its documented criterion; the best-ranked
window that the env can replay), is the only expert episode and the only training episode.
GAIL (Adam, lr 0.0095) and WGAIL-GP (RMSProp, lr 0.0095) train a 256-128-32 tanh policy for
several seeds; after every iteration the mean distance between the expert's and the generated
ego position (over the episodes finished in that iteration, each averaged over its steps) is
recorded (:class:`~ngsim_gail.ngsim.train.PositionErrors`), with the episodes' mean length (an
episode cut short by a collision or by leaving the road has less time to drift, so the error alone
flatters it). Outputs: ``curves.csv``, ``figure_4_6.png``, ``config.json``, ``summary.md``, the
expert file and one run directory per (algorithm, seed).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from ngsim_gail.base.outputs import refuse_existing, write_json, write_text

from .data import NgsimInputError, load_trajectories
from .extract import extract_experts
from .manoeuvres import Overtake, find_overtakes
from .plots import plot_thesis_errors
from .train import PositionErrors, ngsim_config, train

THESIS_ALGOS = {
    "gail": {"disc_optimizer": "adam", "disc_lr": 0.0095},
    "wgail-gp": {"disc_optimizer": "rmsprop", "disc_lr": 0.0095},
}
"""Discriminator / critic optimiser of each algorithm in the thesis' experiment."""


@dataclass(frozen=True)
class ThesisConfig:
    seeds: tuple[int, ...] = (0, 1, 2)
    iterations: int = 50
    steps_per_iteration: int = 1000
    num_envs: int = 2
    horizon: int = 100
    policy_hidden: tuple[int, ...] = (256, 128, 32)
    background: str = "replay"
    overrides: dict[str, Any] = field(default_factory=dict)
    """Extra core-config fields (typed values) applied to both algorithms."""


def choose_overtake(trajectories_path: str | Path, horizon: int = 100) -> Overtake:
    """The best-ranked overtaking window of ``horizon + 1`` frames that the env can replay."""
    frame = pd.read_parquet(trajectories_path, columns=["vehicle_id", "frame", "x_m", "lane", "leader_id"])
    found = find_overtakes(frame, steps=horizon + 1)
    if not found:
        raise NgsimInputError(f"{trajectories_path}: no overtaking manoeuvre of {horizon + 1} frames "
                              "(see ngsim_gail/ngsim/manoeuvres.py for the criterion)")
    traj = load_trajectories(trajectories_path)
    for ot in found:
        complete = traj.n_frames[ot.vehicle_id] == traj.last_frame[ot.vehicle_id] - traj.first_frame[ot.vehicle_id] + 1
        if complete:
            return ot
    raise NgsimInputError(f"{trajectories_path}: every overtaking vehicle has gaps in its recording")


def run_thesis(trajectories: str | Path, out_dir: str | Path, cfg: ThesisConfig = ThesisConfig(),
               force: bool = False, log: Callable[[str], None] = print) -> pd.DataFrame:
    """Run the experiment (see module doc); returns the per-iteration curves."""
    out = Path(out_dir)
    refuse_existing([out / n for n in ("curves.csv", "figure_4_6.png", "summary.md")], force)
    traj = load_trajectories(trajectories)
    ot = choose_overtake(trajectories, cfg.horizon)
    t0 = traj.time_of(ot.start_frame)
    log(f"thesis: vehicle {ot.vehicle_id} overtakes vehicle {ot.passed_vehicle_id} (lane change at frame "
        f"{ot.lane_change_frame}, {ot.lead_at_end_m:.1f} m ahead at the end), window t={t0:.1f} s + "
        f"{cfg.horizon} steps")
    expert = out / "expert.npz"
    extract_experts(traj, [ot.vehicle_id], expert, cfg.horizon, cfg.background, force=force, progress=False,
                    t_start_s=t0)
    rows = []
    for algo, opt in THESIS_ALGOS.items():
        for seed in cfg.seeds:
            overrides = {"policy_hidden": cfg.policy_hidden, "steps_per_iteration": cfg.steps_per_iteration,
                         "expert_trajectories": 1, **opt, **cfg.overrides}
            core = ngsim_config(algo, trajectories, [ot.vehicle_id], seed, cfg.iterations * cfg.steps_per_iteration,
                                cfg.num_envs, cfg.horizon, cfg.background, overrides=overrides)
            core = core.replace(env_kwargs={**core.env_kwargs, "t_start_s": t0})
            errors = PositionErrors()
            train(core, out / f"{algo}-s{seed}", expert, force=force, log=log, callbacks=[errors])
            rows += [{"algo": algo, "seed": seed, **r} for r in errors.rows]
    curves = pd.DataFrame(rows)
    write_text(out / "curves.csv", curves.to_csv(index=False))
    plot_thesis_errors(curves, out / "figure_4_6.png")
    write_json(out / "config.json", {"thesis": asdict(cfg), "overtake": asdict(ot), "t_start_s": t0,
                                     "trajectories": str(trajectories), "algos": THESIS_ALGOS})
    last = curves.groupby(["algo", "seed"]).apply(lambda g: g["position_error_m"].tail(5).mean(),
                                                  include_groups=False)
    first = curves.groupby(["algo", "seed"])["position_error_m"].first()
    steps = curves.groupby(["algo", "seed"]).apply(lambda g: g["mean_episode_steps"].tail(5).mean(),
                                                   include_groups=False)
    lines = ["# Single-trajectory experiment (thesis Fig. 4.6)\n",
             f"Vehicle {ot.vehicle_id} overtaking {ot.passed_vehicle_id}, t={t0:.1f} s, {cfg.horizon} steps; "
             f"{cfg.iterations} iterations of {cfg.steps_per_iteration} steps, seeds {list(cfg.seeds)}.\n",
             "| algo | seed | first-iteration error (m) | mean error of the last 5 iterations (m) | "
             "mean episode steps, last 5 iterations |",
             "|---|---|---|---|---|"]
    lines += [f"| {a} | {s} | {first[(a, s)]:.2f} | {last[(a, s)]:.2f} | {steps[(a, s)]:.0f} |" for a, s in last.index]
    write_text(out / "summary.md", "\n".join(lines) + "\n\n![Figure 4.6](figure_4_6.png)\n")
    return curves
