"""GAIL / WGAIL / WGAIL-GP (or TRPO) on I-80 with the core's trainer, on the training vehicles.

The trainer runs ``NgsimI80-v0`` with ``env_kwargs["ego_ids"]`` (the env draws its ego among the
training vehicles; the held-out ones stay in the traffic as background) in ``num_envs`` processes
(``AsyncVectorEnv``, one SUMO each). Two callbacks of the core's trainer read the per-step infos:
:class:`Timing` extends each iteration's line with the env steps per second across the parallel envs
and three shares of the wall time: inside the env in the workers (SUMO stepping and feature code,
mean over workers, from the core's ``info["env_time_s"]``), sampling in all (the main process
waiting for the envs, policy inference, inter-process transfer) and learning (discriminator, TRPO
and value updates, checkpoints); the same figures go to ``timing.csv``. :class:`PositionErrors`
records each finished episode's mean distance between the driven and the recorded ego position
(``info["position_error_m"]``).

``init_policy`` starts the policy from a behavioural-cloning checkpoint of the same shape (the
core's ``Config.init_policy``, recorded in ``config.json``); a resumed run takes its policy from its
own checkpoint instead. Started from BC, the run uses :data:`BC_START_DEFAULTS`.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ngsim_gail.base.outputs import write_text
from ngsim_gail.core.callbacks import Callback
from ngsim_gail.core.config import Config
from ngsim_gail.core.rollout import Rollout, is_parallel_env
from ngsim_gail.core.sweep import check_ray_address
from ngsim_gail.core.trainer import Trainer
from ngsim_gail.envs.safety import SAFETY_BOUNDS

from .data import ENV_ID, PARALLEL_ENV_ID, NgsimInputError, check_egos, load_trajectories, log_range_inputs
from .extract import load_experts_for_env

RAIL_PENALTIES = {
    "binary": {"collision": 2.0, "offroad": 1.0, "hard_brake": 0.5},
    "smooth": {"collision": 2.0, "offroad_smooth": 1.0, "hard_brake_smooth": 0.5},
    "strong": {"collision": 20.0, "offroad": 10.0, "hard_brake": 1.0},
    "safe": {"collision": 20.0, "offroad": 10.0, "hard_brake": 1.0, "ttc_risk": 2.0},
}
"""RAIL's reward augmentation (Bhattacharyya et al. 2019) for ``ngsim train --rail FORM``: the env's info
keys (docs/env.md) and their weights, subtracted from each step's learned reward. ``binary``: the
collision, off-road and hard-brake (a < -3 m/s^2) flags; ``smooth``: the same collision flag with
off-road ramped near the road's edge and braking ramped from -2 to -3 m/s^2. The weights put a
collision at about three steps of a typical GAIL reward (-log(1 - D) near 0.7); they are a first
choice, not tuned. ``strong``: the binary flags at ten times those weights (twice for hard braking),
the winner of the 15 Dec ablation in docs/ngsim.md. ``safe``: ``strong`` plus 2 per step at full
time-to-collision risk (``ttc_risk``: the leader's TTC ramped from 3 s to 1 s), which the demo trains
with (``demo.DEMO_TRAINING``)."""

NGSIM_DEFAULTS = {"gamma": 0.95, "steps_per_iteration": 4000}
"""Kuefler et al.'s NGSIM settings (γ 0.95, TRPO batches of 4000 steps); presets supply the rest."""

BC_START_DEFAULTS = {"update_obs_stats": False, "policy_warmup_iterations": 5, "init_std_floor": (0.0, 0.03)}
"""A run started from BC (``init_policy``) keeps BC's input scaling (updating it from the policy's
own states would change the function BC fitted before the first policy step), fits its critic and
V_φ for 5 iterations before the first policy step, and starts with a turn-rate σ of at least
0.03 rad/s, enough to explore steering (docs/ngsim.md has the measurements behind it)."""


class Timing(Callback):
    """Throughput and time shares of each iteration, appended to its log line and kept in :attr:`rows`."""

    def __init__(self):
        self.rows: list[dict] = []
        self.env_time_s = 0.0
        """The workers' mean wall time inside the env (steps and resets) so far, in s."""
        self._wall = 0.0
        self._steps = 0

    def on_training_start(self, trainer: Trainer) -> None:
        self._wall, self._steps, self.env_time_s = time.perf_counter(), trainer.env_steps, 0.0

    def on_iteration(self, trainer: Trainer, rollout: Rollout, row: dict[str, float]) -> str:
        env_s = float(np.mean(rollout.env_time_s))  # each worker's running total
        now = time.perf_counter()
        wall, steps, env = now - self._wall, trainer.env_steps - self._steps, env_s - self.env_time_s
        sampling = row["sampling_s"]  # the trainer's own split of the iteration
        self._wall, self._steps, self.env_time_s = now, trainer.env_steps, env_s
        share = (lambda x: min(x / wall, 1.0)) if wall > 0 else (lambda x: float("nan"))
        out = {"iteration": trainer.iteration, "env_steps": trainer.env_steps, "wall_s": wall,
               "env_steps_per_s": steps / wall if wall > 0 else float("nan"),
               "env_share": share(env), "sampling_share": share(sampling),
               "learning_share": share(wall - sampling)}
        self.rows.append(out)
        unit = "agent steps" if is_parallel_env(trainer.cfg.env_id) else "env steps"
        return (f"{out['env_steps_per_s']:6.0f} {unit}/s over {trainer.cfg.num_envs} envs; wall time: "
                f"SUMO+features {100 * out['env_share']:4.1f}% (in the workers), sampling in all "
                f"{100 * out['sampling_share']:4.1f}%, learning {100 * out['learning_share']:4.1f}%")


class PositionErrors(Callback):
    """Per iteration, the episodes finished in it: ``(mean ego position error in m, steps)`` each
    (:attr:`episodes`), and a summary row in :attr:`rows`. An episode's error is the mean over its
    steps of ``info["position_error_m"]``; episodes run on across iterations."""

    def __init__(self):
        self.rows: list[dict] = []
        self.episodes: list[tuple[float, int]] = []
        self._running: dict[int, list[float]] = {}

    def on_iteration(self, trainer: Trainer, rollout: Rollout, row: dict[str, float]) -> None:
        errors, done = rollout.step_info("position_error_m"), rollout.done
        streams = getattr(rollout, "stream_ids", None)  # a multi-agent batch: one stream per agent episode
        if streams is None:  # one column per env
            streams = np.broadcast_to(np.arange(errors.shape[1]), errors.shape)
        else:
            streams = streams[:, None]
        if rollout.fresh_start:
            self._running = {}
        self.episodes = []
        for t in range(errors.shape[0]):
            for i in range(errors.shape[1]):
                running = self._running.setdefault(int(streams[t, i]), [])
                running.append(float(errors[t, i]))
                if done[t, i]:
                    self.episodes.append((float(np.mean(running)), len(running)))
                    del self._running[int(streams[t, i])]
        errs, lengths = [e for e, _ in self.episodes], [n for _, n in self.episodes]
        self.rows.append({"iteration": trainer.iteration, "env_steps": trainer.env_steps,
                          "episodes": len(self.episodes),
                          "position_error_m": float(np.mean(errs)) if errs else float("nan"),
                          "mean_episode_steps": float(np.mean(lengths)) if lengths else float("nan")})


class AgentCurriculum(Callback):
    """PS-GAIL's curriculum of agent counts: stage ``i`` of ``stages`` (counts or ``"all"``) runs from
    ``i / len(stages)`` of the step budget on; each stage's count goes to every env's next resets
    (an episode running keeps its agents). Set at the start (a resumed run included) and after each
    iteration, so a resumed run samples what an uninterrupted one does."""

    def __init__(self, stages: list):
        self.stages = list(stages)
        self.current = None

    def stage_at(self, env_steps: int, total: int):
        return self.stages[min(len(self.stages) - 1, int(len(self.stages) * env_steps // max(total, 1)))]

    def _apply(self, trainer: Trainer) -> str | None:
        agents = self.stage_at(trainer.env_steps, trainer.cfg.total_env_steps)
        if agents == self.current:
            return None
        self.current = agents
        trainer.sampler.set_reset_options({"agents": agents})
        return f"curriculum: agents {agents} per window from {trainer.env_steps} agent steps on"

    def on_training_start(self, trainer: Trainer) -> None:
        note = self._apply(trainer)
        if note:
            trainer.log(note)

    def on_iteration(self, trainer: Trainer, rollout: Rollout, row: dict[str, float]) -> str | None:
        return self._apply(trainer)


def ngsim_config(algo: str, trajectories: str | Path, ego_ids: list[int], seed: int = 0,
                 steps: int = 200_000, num_envs: int = 2, horizon: int = 100, background: str = "replay",
                 expert_trajectories: int = 10**6, preset: str | None = None,
                 overrides: dict[str, Any] | None = None, init_policy: str | Path | None = None,
                 agents: int | str | None = None, rail: str | None = None,
                 drive_through: bool = False, log_ranges: bool = False, safety: str | None = None) -> Config:
    """The core config of a training run on I-80: ``preset`` (default per algo) with
    :data:`NGSIM_DEFAULTS`, then ``overrides`` (config fields, typed values).

    ``init_policy``: a policy checkpoint (BC) to start from, with :data:`BC_START_DEFAULTS`
    (``overrides`` win over them). ``agents`` (``K`` or ``"all"``): train on the multi-agent env
    (``NgsimI80Parallel-v0``), ``K`` of the training vehicles of each window (or all of them)
    driven by the shared policy at once; ``steps`` and ``steps_per_iteration`` then count agent
    steps; a list of them is a curriculum (:class:`AgentCurriculum`, given to :func:`train`) whose
    first stage starts the envs. ``None``: the single-ego env. ``rail`` (``"binary"`` or ``"smooth"``): RAIL's penalties
    (:data:`RAIL_PENALTIES`) as the config's ``reward_penalties`` (``overrides`` may set others).
    ``drive_through``: a collision, off-road or reversing flag does not end a training episode
    (the env's ``terminate_on_flags=False``, recorded in ``env_kwargs``): the vehicle drives on, as
    in the evaluations and in ngsim_env's PS-GAIL and RAIL training, and every step it spends in
    collision or off the road earns the ``reward_penalties`` again. ``log_ranges``: the policy and
    the discriminator see the log of the beam ranges (the core's ``log_inputs``,
    :func:`~ngsim_gail.ngsim.data.log_range_inputs`); a BC start needs them too. ``safety``: the env's
    safety bound on the acceleration (:mod:`~ngsim_gail.envs.safety`, recorded in ``env_kwargs``; the
    evaluations apply it to the trained model as well).
    """
    ids = [int(i) for i in ego_ids]
    if agents is None:
        env_id = ENV_ID
        env_kwargs = {"trajectories": str(Path(trajectories).resolve()), "ego_ids": ids,
                      "horizon": int(horizon), "background": background}
    else:
        check_agents(agents, ids)
        env_id = PARALLEL_ENV_ID
        first = agents[0] if isinstance(agents, list) else agents  # a curriculum starts the envs at its first stage
        env_kwargs = {"trajectories": str(Path(trajectories).resolve()), "agents": first, "agent_pool": ids,
                      "horizon": int(horizon), "background": background}
    if drive_through:  # only when set: the configs of runs made before the option stay as they were
        env_kwargs["terminate_on_flags"] = False
    if safety is not None:
        if safety not in SAFETY_BOUNDS:
            raise NgsimInputError(f"--safety must be one of {sorted(SAFETY_BOUNDS)}, got {safety!r}")
        env_kwargs["safety"] = safety
    values = {"env_id": env_id, "seed": seed, "total_env_steps": steps, "num_envs": num_envs,
              "vector_env": "async", **NGSIM_DEFAULTS, "expert_trajectories": expert_trajectories}
    if init_policy is not None:
        values.update(init_policy=str(Path(init_policy).resolve()), **BC_START_DEFAULTS)
    if log_ranges:
        values["log_inputs"] = log_range_inputs(int(env_kwargs.get("n_beams", 20)))
    if rail is not None:
        if rail not in RAIL_PENALTIES:
            raise NgsimInputError(f"--rail must be one of {sorted(RAIL_PENALTIES)}, got {rail!r}")
        values["reward_penalties"] = dict(RAIL_PENALTIES[rail])
    return Config.for_algo(algo, preset, **values).replace(**{**(overrides or {}), "env_kwargs": env_kwargs})


def check_agents(agents, pool: list[int]) -> None:
    """:class:`NgsimInputError` unless ``agents`` (or each stage of a curriculum, a list) is ``"all"`` or
    a count of at most ``len(pool)``."""
    for stage in (agents if isinstance(agents, list) else [agents]):
        if stage == "all":
            continue
        if isinstance(stage, bool) or not isinstance(stage, int) or stage < 1:
            raise NgsimInputError(f"--agents must be positive numbers or 'all', got {stage!r}")
        if stage > len(pool):
            raise NgsimInputError(f"--agents {stage} is larger than the {len(pool)} training vehicles that can be "
                                  "agents")


def train(cfg: Config, run_dir: str | Path, expert: str | Path | None, resume: bool = False,
          force: bool = False, log: Callable[[str], None] = print, callbacks: Iterable[Callback] = (),
          ray_address: str | None = None, curriculum: list | None = None) -> Trainer:
    """Run ``cfg`` to its step budget in ``run_dir`` (resumable) with :class:`Timing` and ``callbacks``;
    returns the finished trainer. ``ray_address``: sample on Ray actors there (``local``: a Ray
    started here), one per env, each with its own SUMO. ``curriculum``: agent counts by stage
    (:class:`AgentCurriculum`), recorded in ``curriculum.json``; a resume must give the same."""
    kw = cfg.env_kwargs
    if curriculum is not None:
        check_agents(list(curriculum), kw.get("agent_pool", []))
        saved = Path(run_dir) / "curriculum.json"
        if resume and saved.is_file() and json.loads(saved.read_text())["agents"] != list(curriculum):
            raise NgsimInputError(f"{saved}: the run's curriculum is {json.loads(saved.read_text())['agents']}, "
                                  f"not {list(curriculum)}")
        callbacks = [AgentCurriculum(list(curriculum)), *callbacks]
    traj = load_trajectories(kw["trajectories"])
    multi = is_parallel_env(cfg.env_id)
    if multi:  # any recorded vehicle may be an agent of the windows in which it can be one
        absent = sorted(set(kw["agent_pool"]) - set(traj.first_frame.index.tolist()))
        if absent:
            raise NgsimInputError(f"{traj.name}: training vehicle id(s) {absent[:5]} absent from the data")
    else:
        check_egos(traj, kw["ego_ids"], kw.get("horizon", 100))
    if ray_address:
        check_ray_address(ray_address)
    if expert is not None:
        load_experts_for_env(expert, kw.get("n_beams", 20))
    timing = Timing()
    trainer = (Trainer.resume(run_dir, cfg, expert, log=log, ray_address=ray_address) if resume else
               Trainer.new(cfg, run_dir, expert, force=force, log=log, ray_address=ray_address))
    if cfg.init_policy and not resume:
        log(f"train: started from {cfg.init_policy}: observation statistics "
            f"{'updated' if cfg.update_obs_stats else 'kept fixed'}, {cfg.policy_warmup_iterations} iterations "
            f"before the first policy step, σ at least {list(cfg.init_std_floor or [])}")
    where = f"Ray actors at {ray_address}" if ray_address else "processes"
    if multi:
        log(f"train {run_dir}: {cfg.algo} on {len(kw['agent_pool'])} training vehicles, agents {kw['agents']} per "
            f"window, {cfg.num_envs} SUMO {where}, {cfg.total_env_steps} agent steps, background "
            f"{kw.get('background', 'replay')}")
    else:
        log(f"train {run_dir}: {cfg.algo} on {len(kw['ego_ids'])} training vehicles, {cfg.num_envs} SUMO "
            f"{where}, {cfg.total_env_steps} env steps, background {kw.get('background', 'replay')}")
    if curriculum is not None:
        write_text(Path(run_dir) / "curriculum.json", json.dumps({"agents": list(curriculum)}) + "\n")
    trainer.train([timing, *callbacks])
    if timing.rows:
        frame = pd.DataFrame(timing.rows)
        path = Path(run_dir) / "timing.csv"
        old = pd.read_csv(path) if resume and path.is_file() else None
        if old is not None:
            frame = pd.concat([old[old["iteration"] < frame["iteration"].min()], frame])
        write_text(path, frame.to_csv(index=False))
        unit = "agent" if multi else "env"
        log(f"train: mean {frame['env_steps_per_s'].mean():.0f} {unit} steps/s; of the wall time "
            f"{100 * frame['env_share'].mean():.1f}% in SUMO+features, {100 * frame['sampling_share'].mean():.1f}% "
            f"sampling in all (envs, policy inference, inter-process waits), "
            f"{100 * frame['learning_share'].mean():.1f}% learning, over {len(frame)} iterations")
    return trainer
