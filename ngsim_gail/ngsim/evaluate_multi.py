"""Multi-agent evaluation: every vehicle of a window driven by one model at once, for 20 s.

The single-ego evaluation asks how one learned driver does among recorded humans; this one asks
whether a learned driver survives among copies of itself (PS-GAIL's question, Bhattacharyya et al.
2018: single-agent GAIL policies fail there). For each of ``windows`` windows of ``duration_s``
(starts drawn with the seed, the same for every model), ``NgsimI80Parallel-v0`` drives every vehicle
that can be an agent (``agents="all"``) with the model; the few that cannot (recorded with gaps, or
first seen off the road) are replayed. Agents run through collisions and off-road steps
(``terminate_on_flags=False``, as the single-ego evaluation does), so the rates below count them.

Models: ``human`` (the recordings, ``driver="expert"``: the reference, its row measured by the same
code), learned policies and BC (checkpoints, ``driver="policy"``), and ``sumo`` (SUMO's own
car-following and lane-change models driving every agent, ``driver="sumo"``).

Per model (one row of ``metrics.csv``):

* ``collision_per_agent_step``, ``offroad_per_agent_step`` (leaving the network's end does not
  count), ``hard_brake_per_agent_step`` (acceleration, the finite difference of the driven speed,
  below -3 m/s^2): shares of agent steps; ``*_per_agent``: shares of agents with at least one;
* ``rwse_position_{5,10,20}s``: RWSE of the position at that age of an agent (time since its
  entry), over the agents recorded that long;
* ``kl_*``: KL(human || model) of speed, acceleration, jerk and turn rate (as the single-ego
  evaluation's, 100 bins).

``time_space.png`` draws position along the road against time for every vehicle of the first
window, coloured by speed, the human traffic next to each model's. SUMO runs in a worker process
(:class:`~ngsim_gail.ngsim.worker.Worker`): a crash of SUMO is run again once in a fresh worker.
Outputs appear together (:func:`~ngsim_gail.base.outputs.staged_dir`): ``metrics.csv``,
``report.md``, ``time_space.png``, ``config.json``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ngsim_gail.base.outputs import refuse_existing, staged_dir, write_json, write_text
from ngsim_gail.base.schema import FRAME_S

from . import metrics as M
from .data import NgsimInputError
from .evaluate import driving_quantities, markdown_table
from .worker import Worker, run_retried

MULTI_HORIZONS_S = (5.0, 10.0, 20.0)
"""Agent ages (s) at which the position RWSE is reported."""
KL_QUANTITIES = ("speed_mps", "accel_mps2", "jerk_mps3", "turn_rate_radps")


@dataclass(frozen=True)
class MultiModel:
    """A model of the multi-agent evaluation: its name, env driver (``expert``, ``sumo`` or
    ``policy``) and, for a policy, its checkpoint (mean actions when ``deterministic``) and the env's
    safety bound on its actions (``None`` or a name of :data:`~ngsim_gail.envs.safety.SAFETY_BOUNDS`)."""

    name: str
    driver: str
    checkpoint: str | None = None
    deterministic: bool = False
    safety: str | None = None


@dataclass(frozen=True)
class MultiEvalConfig:
    trajectories: str
    windows: int = 3
    duration_s: float = 20.0
    seed: int = 0
    background: str = "replay"

    @property
    def horizon(self) -> int:
        return int(round(self.duration_s / FRAME_S))


class MultiRunner:
    """The multi-agent env in a SUMO worker: :meth:`__call__` drives one window with one model and
    returns each agent's series (dict of arrays (agents, steps + 1), NaN where it is not in the scene)."""

    def __init__(self, trajectories: str, horizon: int, background: str):
        from ngsim_gail.envs.scene import Trajectories

        self.traj = Trajectories(trajectories)
        self.horizon, self.background = horizon, background
        self.envs: dict = {}

    def _env(self, driver: str, safety: str | None):
        from ngsim_gail.envs.parallel import NgsimI80ParallelEnv

        if (driver, safety) not in self.envs:
            for env in self.envs.values():
                env.close()
            self.envs = {(driver, safety): NgsimI80ParallelEnv(
                self.traj, agents="all", horizon=self.horizon, driver=driver, background=self.background,
                terminate_on_flags=False, safety=safety)}
        return self.envs[(driver, safety)]

    def __call__(self, model: MultiModel, t_start_s: float, seed: int) -> dict[str, np.ndarray]:
        import torch

        from ngsim_gail.core.policies import Actor, load_policy
        from ngsim_gail.envs.episode import drive_parallel_episode

        env = self._env(model.driver, model.safety)
        policy = None if model.checkpoint is None else load_policy(model.checkpoint)
        torch.set_num_threads(1)  # small batches through a small net: more threads only contend
        torch.manual_seed(seed)
        keys = ("ego_x_m", "ego_y_m", "ego_speed_mps", "ego_heading_rad", "position_error_m", "collision",
                "offroad", "left_network")
        series: dict[str, np.ndarray] = {}
        row: dict[str, int] = {}

        def record(infos: dict) -> None:
            if not series:  # the reset's infos: the scene and its agents are known now
                row.update({n: j for j, n in enumerate(env.scene.agents.ids)})
                series.update({k: np.full((len(row), self.horizon + 1), np.nan) for k in keys})
            for n, info in infos.items():
                for k in keys:
                    series[k][row[n], int(info["step"])] = float(info[k])

        act = None if policy is None else Actor(policy, model.deterministic)
        drive_parallel_episode(env, act, seed, t_start_s, on_infos=record)
        series["entry"] = env.scene.agents.entry.astype(float)
        return series

    def close(self) -> None:
        for env in self.envs.values():
            env.close()


def window_starts(traj, cfg: MultiEvalConfig) -> list[float]:
    """The windows' start times (s), drawn with the seed among those that fit the data."""
    first, last = int(traj.frame[0]), int(traj.frame[-1])
    if last - first < cfg.horizon:
        raise NgsimInputError(f"{traj.name}: the data span {(last - first) * FRAME_S:.1f} s, shorter than one window "
                              f"of {cfg.duration_s:g} s")
    rng = np.random.default_rng(cfg.seed)
    frames = np.sort(rng.choice(np.arange(first, last - cfg.horizon + 1), size=cfg.windows,
                                replace=(last - cfg.horizon + 1 - first) < cfg.windows))
    return [traj.time_of(int(f)) for f in frames]


def _by_age(values: np.ndarray, entry: np.ndarray) -> np.ndarray:
    """(agents, steps) series re-indexed by age (steps since each agent's entry; NaN beyond the window)."""
    n, t = values.shape
    cols = np.arange(t)[None, :] + entry[:, None].astype(int)
    ok = cols < t
    out = np.full((n, t), np.nan)
    out[ok] = values[np.broadcast_to(np.arange(n)[:, None], (n, t))[ok], cols[ok]]
    return out


def _aged(runs: list[dict], key: str) -> np.ndarray:
    """``key`` of every agent of every window, by age (agents, steps)."""
    return np.concatenate([_by_age(r[key], r["entry"]) for r in runs])


def model_row(name: str, runs: list[dict], human_runs: list[dict]) -> dict[str, float]:
    """One row of ``metrics.csv`` (see the module doc) over the windows of one model."""
    present = np.isfinite(_aged(runs, "ego_x_m"))[:, 1:]          # each agent's steps after its entry
    flag = (lambda key: np.nan_to_num(_aged(runs, key)[:, 1:]) > 0)
    mq = driving_quantities(_aged(runs, "ego_speed_mps"), _aged(runs, "ego_heading_rad"))
    events = {"collision": flag("collision"), "offroad": flag("offroad") & ~flag("left_network"),
              "hard_brake": np.nan_to_num(mq["accel_mps2"], nan=0.0) < M.HARD_BRAKE_MPS2}
    steps, agents = max(int(present.sum()), 1), max(int(present.any(axis=1).sum()), 1)
    row: dict[str, float] = {"model": name, "windows": len(runs), "agents": int(present.any(axis=1).sum()),
                             "agent_steps": int(present.sum())}
    for key, flags in events.items():
        flags = flags & present
        row[f"{key}_per_agent_step"] = float(flags.sum() / steps)
        row[f"{key}_per_agent"] = float(flags.any(axis=1).sum() / agents)
    err = _aged(runs, "position_error_m")
    for h in MULTI_HORIZONS_S:
        k = int(round(h / FRAME_S))
        e = err[:, k] if k < err.shape[1] else np.full(err.shape[0], np.nan)
        row[f"rwse_position_{h:g}s"] = float(np.sqrt(np.nanmean(e * e))) if np.isfinite(e).any() else float("nan")
    hq = driving_quantities(_aged(human_runs, "ego_speed_mps"), _aged(human_runs, "ego_heading_rad"))
    for q in KL_QUANTITIES:
        row[f"kl_{q}"] = M.kl_divergence(hq[q].reshape(-1), mq[q].reshape(-1), q)
    return row


def evaluate_multi(trajectories: str | Path, models: list[MultiModel], cfg: MultiEvalConfig, out_dir: str | Path,
                   force: bool = False, progress: bool = True, log=print) -> pd.DataFrame:
    """Run every model (after the human reference) on the same windows; write the outputs of the module
    doc into ``out_dir``; return the table."""
    from ngsim_gail.envs.scene import Trajectories

    out = Path(out_dir)
    refuse_existing([out / n for n in ("metrics.csv", "report.md", "config.json")], force)
    names = [m.name for m in models]
    if "human" in names or len(set(names)) != len(names):
        raise NgsimInputError(f"model names must be distinct and not 'human' (the reference), got {names}")
    traj = Trajectories(trajectories)
    starts = window_starts(traj, cfg)
    everyone = [MultiModel("human", "expert")] + list(models)
    results: dict[str, list[dict]] = {m.name: [] for m in everyone}
    with staged_dir(out) as stage:
        with Worker(MultiRunner, str(trajectories), cfg.horizon, cfg.background) as worker:
            for m in everyone:
                for w, t0 in enumerate(starts):
                    series, _ = run_retried(worker, m, t0, cfg.seed + w, what=f"model {m.name}, window t0={t0:.1f} s")
                    if series is None:
                        raise NgsimInputError(f"SUMO crashed twice in model {m.name}'s window t0={t0:.1f} s")
                    results[m.name].append(series)
                if progress:
                    log(f"evaluate --multi-agent: {m.name}: {len(starts)} windows of {cfg.duration_s:g} s")
        table = pd.DataFrame([model_row(m.name, results[m.name], results["human"]) for m in everyone])
        write_text(stage / "metrics.csv", table.to_csv(index=False))
        write_json(stage / "config.json", {"evaluation": asdict(cfg), "window_starts_s": starts,
                                           "models": [asdict(m) for m in models]})
        plot_time_space({m: r[0] for m, r in results.items()}, stage / "time_space.png")
        write_text(stage / "report.md", multi_report(table, cfg, starts))
    return table


def plot_time_space(first_windows: dict[str, dict], path: Path) -> Path:
    """Position along the road against time, every vehicle of the first window, coloured by speed;
    one panel per model (the human traffic first)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ngsim_gail.base.outputs import atomic_path

    n = len(first_windows)
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 4.2), sharey=True, squeeze=False)
    for ax, (name, s) in zip(axes[0], first_windows.items()):
        x, v = s["ego_x_m"], s["ego_speed_mps"]
        t = np.broadcast_to(np.arange(x.shape[1]) * FRAME_S, x.shape)
        ok = np.isfinite(x)
        sc = ax.scatter(t[ok], x[ok], c=v[ok], s=0.3, cmap="viridis", vmin=0.0, vmax=30.0, rasterized=True)
        ax.set_title(name)
        ax.set_xlabel("time in window (s)")
    axes[0][0].set_ylabel("position along the road x (m)")
    fig.colorbar(sc, ax=axes[0].tolist(), label="speed (m/s)")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path


def multi_report(table: pd.DataFrame, cfg: MultiEvalConfig, starts: list[float]) -> str:
    hs = [f"{h:g}" for h in MULTI_HORIZONS_S]
    return "".join([
        f"# Multi-agent evaluation: every vehicle driven by the model\n\nData `{cfg.trajectories}`, {cfg.windows} "
        f"windows of {cfg.duration_s:g} s from t = {', '.join(f'{t:.1f}' for t in starts)} s, background "
        f"`{cfg.background}` for the vehicles that cannot be agents, seed {cfg.seed}. Agents run through "
        "collisions and off-road steps, which are counted.\n\n## Events per agent step\n\n",
        markdown_table(table, ["model", "agents", "agent_steps", "collision_per_agent_step", "offroad_per_agent_step",
                               "hard_brake_per_agent_step"],
                       ["model", "agents", "agent steps", "collision", "off-road", "hard brake"]),
        "\n\n## Events per agent (share with at least one)\n\n",
        markdown_table(table, ["model", "collision_per_agent", "offroad_per_agent", "hard_brake_per_agent"],
                       ["model", "collision", "off-road", "hard brake"]),
        "\n\n## Position RWSE by agent age (m)\n\n",
        markdown_table(table, ["model"] + [f"rwse_position_{h}s" for h in hs], ["model"] + [f"{h} s" for h in hs]),
        "\n\n## KL divergence from the humans' distributions (nats, 100 bins)\n\n",
        markdown_table(table, ["model"] + [f"kl_{q}" for q in KL_QUANTITIES], ["model"] + list(KL_QUANTITIES)),
        "\n\nPlot: `time_space.png` (the first window).\n"])
