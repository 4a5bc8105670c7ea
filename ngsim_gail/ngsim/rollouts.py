"""Closed-loop rollouts of one driver model over held-out vehicles, recorded step by step.

A :class:`Model` names how the ego is driven: the recording itself (``human``, the reference
that the metrics compare against), a callable ``obs -> action`` through the env's kinematic
model (constant velocity, behavioural cloning, GAIL / WGAIL-GP policies) or SUMO's own models.
:func:`run_model` drives every ego ``n_rollouts`` times from its first recorded frame for
``horizon`` steps (after ``warm_up_steps`` on its recording, when given: the env's warm-up, which a
model with memory reads before it drives) and returns (vehicle, rollout, step) arrays, with the collision and off-road
flags of every step. By default a rollout runs its whole horizon through such events (as in Kuefler
et al., whose off-road *duration* needs it); with ``terminate_on_events`` it ends at the first
collision, off-road or reversing step, and later steps are NaN. A rollout also ends when the ego
leaves the network. SUMO writes each rollout's FCD file.

SUMO runs in one worker process per call (:mod:`.worker`), which holds the env and the model and
drives one rollout per request; only the rollout's inputs and its per-step arrays cross. A rollout
whose worker dies (SUMO crashed) runs again in a fresh worker; when that one dies too, the rollout
is given up: it is listed in :attr:`RolloutSet.failed`, its entries stay NaN and its ``end`` is
``"failed"``. So the model (its ``act`` and ``driver``) must pickle: a module-level function or a
picklable callable such as :class:`~ngsim_gail.ngsim.baselines.PolicyActor`.
"""

from __future__ import annotations

import pickle
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from tqdm.auto import tqdm

from ngsim_gail.base.outputs import write_text
from ngsim_gail.envs.drivers import Driver
from ngsim_gail.envs.env import NgsimI80Env
from ngsim_gail.envs.episode import start_episode, warm_up
from ngsim_gail.envs.features import feature_index
from ngsim_gail.envs.replay import SimulationError
from ngsim_gail.envs.scene import Trajectories
from ngsim_gail.envs.sumo import remove_partial_fcd

from .data import window_start_s
from .metrics import inverse_ttc
from .worker import Worker, log_to_stderr, run_retried

SERIES = ("x_m", "y_m", "speed_mps", "heading_rad", "lane_offset_m", "lane_id", "inv_ttc_per_s", "collision",
          "offroad", "leader_gap_m", "leader_id", "collision_id")
"""Per-step series; ``collision`` and ``offroad`` are the env's flags (1.0 / 0.0); ``leader_gap_m`` is
the env's front-bumper gap to the leader in the ego's lane (``inf`` for none, negative when they
overlap); ``leader_id`` that leader's vehicle id (0 for none); ``collision_id`` the vehicle id of the one
the ego overlaps (0 for none)."""


FAILED = "failed"
"""``RolloutSet.end`` of a rollout whose worker died twice (SUMO crashed)."""


@dataclass
class Model:
    """A driver model: ``driver`` is the env's (``expert``, ``policy``, ``sumo`` or a
    :class:`~ngsim_gail.envs.drivers.Driver`); ``act`` maps an observation to an action for the
    ``policy`` driver (both must pickle: they are sent to the worker process); ``deterministic``
    models are rolled out once per vehicle when the background is replayed (every rollout would
    be identical); ``safety`` is the env's safety bound on the model's actions (``None`` or a name
    of :data:`~ngsim_gail.envs.safety.SAFETY_BOUNDS`)."""

    name: str
    driver: str | Driver
    act: Callable[[np.ndarray], np.ndarray] | None = None
    deterministic: bool = False
    source: str = ""
    safety: str | None = None

    @property
    def driver_name(self) -> str:
        """The env's driver string, or the class name of a :class:`Driver` object."""
        return self.driver if isinstance(self.driver, str) else type(self.driver).__name__


@dataclass(frozen=True)
class FailedRollout:
    """A rollout given up after its worker died twice: its scene (ego and window start, data time
    s), its index among the ego's rollouts and the dead workers' exit codes (-11: SIGSEGV)."""

    model: str
    ego_id: int
    t_start_s: float
    rollout: int
    exit_codes: tuple[int | None, ...]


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
    ``terminate_on_events``) ``collision``, ``offroad`` or ``reversing``; ``failed`` when SUMO
    crashed it twice."""
    fcd_files: list[str] = field(default_factory=list)
    failed: list[FailedRollout] = field(default_factory=list)

    @property
    def ran(self) -> np.ndarray:
        """(vehicles, rollouts) bool: the rollouts that ran (all but the failed ones)."""
        return self.end != FAILED


def _inverse_ttc_from_beam(obs: np.ndarray, n_beams: int, max_range_m: float) -> float:
    """Inverse TTC (1/s) to whatever the straight-ahead beam hits: gap = range - length / 2 (the
    beam starts at the ego's centre), closing speed = -range rate."""
    fi = feature_index(n_beams)
    rng, rate = float(obs[fi["beam0_range_m"]][0]), float(obs[fi["beam0_range_rate_mps"]][0])
    length = float(obs[fi["length_m"]][0])
    if rng >= max_range_m:
        return 0.0
    return float(inverse_ttc(rng - 0.5 * length, -rate, 0.0))


class _RolloutRunner:
    """The worker's side of :class:`Rollouts`: the env and the model, one rollout per call."""

    def __init__(self, traj: Trajectories):
        self.traj, self.env, self.act = traj, None, None

    def configure(self, model: Model, env_kwargs: dict, seed: int, torch_threads: int) -> None:
        """Drive ``model`` from now on (its policy is loaded as it arrives, before torch is seeded)."""
        self.close()
        torch.set_num_threads(torch_threads)  # as in the caller: the same arithmetic
        torch.manual_seed(seed)  # one stream over the model's rollouts in order (restarted in a fresh worker)
        self.env = NgsimI80Env(self.traj, **env_kwargs)
        self.act = model.act
        self.terminate_on_events = bool(env_kwargs["terminate_on_flags"])

    def __call__(self, ego: int, reset_seed: int, fcd_path: str | None):
        env = self.env
        env.fcd_output = fcd_path
        obs, info = env.reset(seed=reset_seed, options={"ego_id": ego})
        start_episode(self.act)
        warm_up(self.act, info.get("warm_up_obs"))
        low, high = env.action_space.low, env.action_space.high
        series = {k: np.full(env.horizon + 1, np.nan) for k in SERIES}
        k, done, term = 0, False, False
        while True:
            for name, key in (("x_m", "ego_x_m"), ("y_m", "ego_y_m"), ("speed_mps", "ego_speed_mps"),
                              ("heading_rad", "ego_heading_rad"), ("lane_offset_m", "lane_offset_m"),
                              ("lane_id", "lane_id"), ("collision", "collision"), ("offroad", "offroad"),
                              ("leader_gap_m", "leader_gap_m"), ("leader_id", "leader_id"),
                              ("collision_id", "collision_id")):
                series[name][k] = info[key]
            series["inv_ttc_per_s"][k] = _inverse_ttc_from_beam(obs, env.n_beams, env.max_range_m)
            if done:
                break
            action = np.zeros(2, np.float32) if self.act is None else \
                np.clip(np.asarray(self.act(obs), np.float32), low, high)
            obs, _, term, trunc, info = env.step(action)
            k, done = k + 1, term or trunc
        end = "horizon" if not term else next(
            (f for f in ("collision", "offroad", "reversing") if self.terminate_on_events and info[f]),
            "left-network")
        return series, k, end

    def close(self) -> None:
        """Close the env (SUMO moves the last FCD file into place)."""
        if self.env is not None:
            self.env.close()
            self.env = None


class Rollouts:
    """SUMO's worker process for the rollouts of one or more models on ``traj`` (one process for
    them all, started at the first rollout; a fresh one after a crash); :meth:`run` is
    :func:`run_model`. Use it as a context manager, or :meth:`close` it."""

    def __init__(self, traj):
        self.traj = traj if isinstance(traj, Trajectories) else Trajectories(traj)
        self.worker = Worker(_RolloutRunner, self.traj)

    def run(self, model: Model, ego_ids: list[int], n_rollouts: int, horizon: int = 100,
            background: str = "replay", seed: int = 0, fcd_dir: str | Path | None = None,
            n_beams: int = 20, progress: bool = True, terminate_on_events: bool = False,
            log: Callable[[str], None] = log_to_stderr, warm_up_steps: int = 0) -> RolloutSet:
        """:func:`run_model` in this worker."""
        traj = self.traj
        reps = 1 if (model.deterministic and background == "replay") else int(n_rollouts)
        m, T = len(ego_ids), horizon + 1
        series = {k: np.full((m, reps, T), np.nan) for k in SERIES}
        steps = np.zeros((m, reps), np.int64)
        end = np.empty((m, reps), dtype=object)
        if fcd_dir is not None:
            Path(fcd_dir).mkdir(parents=True, exist_ok=True)
        env_kwargs = {"horizon": horizon, "driver": model.driver, "background": background, "n_beams": n_beams,
                      "terminate_on_flags": terminate_on_events, "safety": model.safety,
                      "warm_up_steps": int(warm_up_steps)}
        index, failed = [], []

        def clean_up(died) -> None:  # the dead worker's unfinished FCD files
            if fcd_dir is not None:
                remove_partial_fcd(fcd_dir, died.pid)

        try:
            pickle.dumps(model)
        except Exception as exc:
            raise TypeError(f"model {model.name}: its act and driver must pickle to run in SUMO's worker process "
                            f"(a module-level function or a picklable callable such as PolicyActor): {exc}") from exc
        self.worker.configure(model, env_kwargs, seed, torch.get_num_threads())
        bar = tqdm(total=m * reps, desc=f"rollouts {model.name}", unit="rollout", disable=not progress)
        for i, ego in enumerate(ego_ids):
            for j in range(reps):
                episode = i * reps + j
                fcd = None if fcd_dir is None else str(Path(fcd_dir) / f"rollout-{episode}.xml.gz")
                t0 = window_start_s(traj, ego)
                result, deaths = run_retried(
                    self.worker, int(ego), int(np.random.SeedSequence([seed, i, j]).generate_state(1)[0]), fcd,
                    what=f"rollout {j} of model {model.name} on ego {int(ego)} (window from t={t0:.1f} s)",
                    after_death=clean_up, log=log)
                if result is None:
                    end[i, j] = FAILED
                    failed.append(FailedRollout(model.name, int(ego), t0, j, tuple(d.exitcode for d in deaths)))
                else:
                    one, steps[i, j], end[i, j] = result
                    for name in SERIES:
                        series[name][i, j] = one[name]
                    index.append({"episode": episode, "ego_id": int(ego), "rollout": j,
                                  "steps": int(steps[i, j]), "end": end[i, j]})
                bar.update()
        bar.close()
        if self.worker.running:  # SUMO closes the last FCD file
            run_retried(self.worker, what=f"closing the env of model {model.name}", attempts=1,
                        after_death=clean_up, log=log, method="close")
        if not index:
            raise SimulationError(f"model {model.name}: SUMO crashed in every rollout ({m * reps}, each run twice)")
        files = []
        if fcd_dir is not None:
            for r in index:  # a file is lost when its worker died before SUMO closed it (in the next reset)
                f = Path(fcd_dir) / f"rollout-{r['episode']}.xml.gz"
                r["fcd_file"] = f.name if f.is_file() else ""
                files += [str(f)] if f.is_file() else []
            write_text(Path(fcd_dir) / "rollouts.csv", pd.DataFrame(index).to_csv(index=False))
        return RolloutSet(model.name, [int(e) for e in ego_ids], series, steps, end, files, failed)

    def close(self) -> None:
        self.worker.close()

    def __enter__(self) -> Rollouts:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def run_model(traj, model: Model, ego_ids: list[int], n_rollouts: int, horizon: int = 100,
              background: str = "replay", seed: int = 0, fcd_dir: str | Path | None = None,
              n_beams: int = 20, progress: bool = True, terminate_on_events: bool = False,
              log: Callable[[str], None] = log_to_stderr, warm_up_steps: int = 0) -> RolloutSet:
    """Drive each of ``ego_ids`` ``n_rollouts`` times with ``model`` (see module doc) in a worker
    process of its own (:class:`Rollouts` shares one between models); ``log`` gets a line for each
    crash of SUMO. :class:`SimulationError` when every rollout crashed."""
    with Rollouts(traj) as rollouts:
        return rollouts.run(model, ego_ids, n_rollouts, horizon, background, seed, fcd_dir, n_beams, progress,
                            terminate_on_events, log, warm_up_steps)
