"""GAIL / WGAIL / WGAIL-GP (or TRPO) on I-80 with the core's trainer, on the training vehicles.

The trainer runs ``NgsimI80Egos-v0`` (``NgsimI80-v0`` drawing its ego among the training
vehicles; the held-out ones stay in the traffic as background) in ``num_envs`` processes
(``AsyncVectorEnv``, one SUMO each). Its per-iteration line is extended with the env steps per
second across the parallel envs and three shares of the wall time: inside the env in the
workers (SUMO stepping and feature code, mean over workers), sampling in all (the main process
waiting for the envs, policy inference, inter-process transfer) and learning (discriminator,
TRPO and value updates, checkpoints); the same figures go to ``timing.csv``.

``init_policy`` starts the policy from a behavioural-cloning checkpoint of the same shape
(common practice that spares GAIL its first, random-driving iterations; the core's
``Config.init_policy``, recorded in ``config.json``); a resumed run takes its policy from its own
checkpoint instead. Started from BC, the run uses :data:`BC_START_DEFAULTS`: BC's observation
statistics stay fixed (updating them from the policy's own states would change the function BC
fitted before the first policy step), critic and value function learn first, and the turn-rate
σ is widened enough to explore steering.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from ngsim_gail.core.config import build_config
from ngsim_gail.core.config import Config
from ngsim_gail.core.trainer import Trainer

from .data import NgsimInputError, check_egos, load_trajectories
from .egoenv import TRAIN_ENV_ID
from .extract import load_experts_for_env

NGSIM_DEFAULTS = {"gamma": 0.95, "steps_per_iteration": 4000}
"""Kuefler et al.'s NGSIM settings (γ 0.95, TRPO batches of 4000 steps); presets supply the rest."""

BC_START_DEFAULTS = {"update_obs_stats": False, "policy_warmup_iterations": 5, "init_std_floor": [0.0, 0.03]}
"""A run started from BC (``init_policy``) keeps BC's input scaling, fits its critic and V_φ for 5
iterations before the first policy step, and starts with a turn-rate σ of at least 0.03 rad/s. BC
fits σ to its residual (≈ 0.008 rad/s), which leaves TRPO no room to try the steering corrections of
lane keeping; measured on the quick study's 67 held-out vehicles (docs/ngsim.md), the widened start
took the off-road rate from BC's 0.069 to 0.021 after 55 policy iterations, where BC with the same
σ and no training went off-road in 0.107 of its rollouts."""


class TimingLog:
    """The trainer's log callback: adds throughput and time shares to each iteration line."""

    def __init__(self, log: Callable[[str], None] = print, on_iteration: Callable[[Trainer, dict], None] | None = None):
        self.log, self.on_iteration = log, on_iteration
        self.trainer: Trainer | None = None
        self.rows: list[dict] = []
        self._wall = self._env = 0.0
        self._steps = 0

    def start(self, trainer: Trainer) -> None:
        """Begin measuring (wall clock between iteration lines and env time per worker)."""
        self.trainer, self._wall = trainer, time.perf_counter()
        self._steps, self._env = trainer.env_steps, float(np.mean(trainer.envs.call("env_seconds")))

    def __call__(self, line: str) -> None:
        tr = self.trainer
        if tr is None or not line.startswith("iter"):
            self.log(line)
            return
        env_s = float(np.mean(tr.envs.call("env_seconds")))  # each worker's busy time inside the env
        now = time.perf_counter()
        wall, steps, env = now - self._wall, tr.env_steps - self._steps, env_s - self._env
        sampling = tr.last_row["sampling_s"]  # the trainer's own split of the iteration
        self._wall, self._steps, self._env = now, tr.env_steps, env_s
        share = (lambda x: min(x / wall, 1.0)) if wall > 0 else (lambda x: float("nan"))
        row = {"iteration": tr.iteration, "env_steps": tr.env_steps, "wall_s": wall,
               "env_steps_per_s": steps / wall if wall > 0 else float("nan"),
               "env_share": share(env), "sampling_share": share(sampling),
               "learning_share": share(wall - sampling)}
        self.rows.append(row)
        if self.on_iteration is not None:
            self.on_iteration(tr, row)
        self.log(f"{line}  | {row['env_steps_per_s']:6.0f} env steps/s over {tr.cfg.num_envs} envs; wall time: "
                 f"SUMO+features {100 * row['env_share']:4.1f}% (in the workers), sampling in all "
                 f"{100 * row['sampling_share']:4.1f}%, learning {100 * row['learning_share']:4.1f}%")


def ngsim_config(algo: str, trajectories: str | Path, ego_ids: list[int], seed: int = 0,
                 steps: int = 200_000, num_envs: int = 2, horizon: int = 100, background: str = "replay",
                 expert_trajectories: int = 10**6, preset: str | None = None,
                 overrides: list[str] | None = None, init_policy: str | Path | None = None) -> Config:
    """The core config of a training run on I-80 (``overrides``: ``KEY=VALUE`` as ``--set``).

    ``init_policy``: a policy checkpoint (BC) to start from, with :data:`BC_START_DEFAULTS`
    (``overrides`` win over them).
    """
    env_kwargs = {"trajectories": str(Path(trajectories).resolve()), "ego_ids": [int(i) for i in ego_ids],
                  "horizon": int(horizon), "background": background}
    defaults = [f"{k}={v}" for k, v in NGSIM_DEFAULTS.items()]
    if init_policy is not None:
        defaults += [f"init_policy={Path(init_policy).resolve()}"]
        defaults += [f"{k}={json.dumps(v)}" for k, v in BC_START_DEFAULTS.items()]
    cfg = build_config(algo, TRAIN_ENV_ID, seed, preset, steps, num_envs, "async",
                       defaults + [f"expert_trajectories={expert_trajectories}"] + list(overrides or []))
    return cfg.replace(env_kwargs=env_kwargs)


def train(cfg: Config, run_dir: str | Path, expert: str | Path | None, resume: bool = False,
          force: bool = False, log: Callable[[str], None] = print,
          on_iteration: Callable[[Trainer, dict], None] | None = None) -> Trainer:
    """Run ``cfg`` to its step budget in ``run_dir`` (resumable); returns the finished trainer."""
    kw = cfg.env_kwargs
    traj = load_trajectories(kw["trajectories"])
    check_egos(traj, kw["ego_ids"], kw.get("horizon", 100))
    if expert is not None:
        load_experts_for_env(expert, kw.get("n_beams", 20))
    timing = TimingLog(log, on_iteration)
    trainer = Trainer(cfg, run_dir, expert=expert, resume=resume, force=force, log=timing)
    if cfg.init_policy and not resume:
        log(f"train: started from {cfg.init_policy}: observation statistics "
            f"{'updated' if cfg.update_obs_stats else 'kept fixed'}, {cfg.policy_warmup_iterations} iterations "
            f"before the first policy step, σ at least {list(cfg.init_std_floor or [])}")
    log(f"train {run_dir}: {cfg.algo} on {len(kw['ego_ids'])} training vehicles, {cfg.num_envs} SUMO "
        f"processes, {cfg.total_env_steps} env steps, background {kw.get('background', 'replay')}")
    timing.start(trainer)
    trainer.train()
    if timing.rows:
        frame = pd.DataFrame(timing.rows)
        from ngsim_gail.base.outputs import write_text  # noqa: PLC0415

        path = Path(run_dir) / "timing.csv"
        old = pd.read_csv(path) if resume and path.is_file() else None
        if old is not None:
            frame = pd.concat([old[old["iteration"] < frame["iteration"].min()], frame])
        write_text(path, frame.to_csv(index=False))
        log(f"train: mean {frame['env_steps_per_s'].mean():.0f} env steps/s; of the wall time "
            f"{100 * frame['env_share'].mean():.1f}% in SUMO+features, {100 * frame['sampling_share'].mean():.1f}% "
            f"sampling in all (envs, policy inference, inter-process waits), "
            f"{100 * frame['learning_share'].mean():.1f}% learning, over {len(frame)} iterations")
    return trainer
