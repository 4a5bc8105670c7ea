"""Expert data from recorded driving: each chosen vehicle's first ``horizon`` steps replayed with
the ego in ``expert`` mode, (observation, action) pairs recorded with the env's own feature code.

The action of step ``k`` is the recording's own ``(accel_mps2, turn_rate_radps)``, the finite
differences of the cleaned speed and heading that the env's kinematic model integrates back to
the recording (``info["expert_action"]``). Actions outside the env's action bounds are clipped
(and counted): a policy could not take them either. The file is the core's expert format
(:func:`ngsim_gail.core.expert_data.write_expert_data`) for ``NgsimI80-v0``
(:data:`~ngsim_gail.ngsim.data.ENV_ID`); a JSON sidecar ``<file>.json`` records the configuration
and the ego ids in episode order.

SUMO runs in a worker process (:mod:`.worker`) that replays one vehicle per request. A vehicle
whose replay crashes SUMO is replayed again in a fresh worker; when that crashes too, the vehicle
is left out, named in the log and in the sidecar's ``failed_vehicles``, and the others go on.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from ngsim_gail.base.outputs import refuse_existing, write_json
from ngsim_gail.core.expert_data import ExpertData, load_expert_data, write_expert_data
from ngsim_gail.envs.env import NgsimI80Env, feature_names
from ngsim_gail.envs.features import missing_features_hint
from ngsim_gail.envs.replay import SimulationError

from .data import ENV_ID, NgsimInputError, check_egos, is_ngsim_env, load_trajectories, window_start_s
from .worker import Worker, log_to_stderr, run_retried


@dataclass(frozen=True)
class ExtractConfig:
    trajectories: str
    ego_ids: tuple[int, ...]
    horizon: int = 100
    background: str = "replay"
    seed: int = 0
    t_start_s: float | None = None


def sidecar(path: str | Path) -> Path:
    """The JSON record written next to an expert file."""
    path = Path(path)
    return path.with_name(path.name + ".json")


class _ExpertRunner:
    """The worker's side of :func:`extract_experts`: the env, one vehicle's replay per call."""

    def __init__(self, traj, env_kwargs: dict):
        self.env = NgsimI80Env(traj, **env_kwargs)

    def __call__(self, ego: int, seed: int, t_start_s: float | None):
        """``(observations, actions, terminated, clipped actions)`` of one replay."""
        env = self.env
        low, high = env.action_space.low.astype(float), env.action_space.high.astype(float)
        obs_all, act_all, clipped = [], [], 0
        obs, info = env.reset(seed=seed, options={"ego_id": ego, "t_start_s": t_start_s})
        done, term = False, False
        while not done:
            action = np.asarray(info["expert_action"], dtype=float)
            safe = np.clip(action, low, high)
            clipped += int(np.any(safe != action))
            obs_all.append(obs)
            act_all.append(safe)
            obs, _, term, trunc, info = env.step(safe.astype(np.float32))
            done = term or trunc
        return np.stack(obs_all), np.stack(act_all), bool(term), clipped

    def close(self) -> None:
        self.env.close()


def extract_experts(trajectories, ego_ids, out: str | Path, horizon: int = 100, background: str = "replay",
                    seed: int = 0, force: bool = False, progress: bool = True,
                    t_start_s: float | None = None, log: Callable[[str], None] = log_to_stderr) -> ExpertData:
    """Replay ``ego_ids`` and write their (observation, action) pairs to ``out`` (see module doc).

    Episodes start at each ego's first frame, or at data time ``t_start_s`` (s) when given. ``log``
    gets a line for each crash of SUMO; :class:`SimulationError` when every replay crashed."""
    out = Path(out)
    refuse_existing([out, sidecar(out)], force)
    traj = load_trajectories(trajectories)
    ids = check_egos(traj, ego_ids, horizon) if t_start_s is None else [int(i) for i in ego_ids]
    env_kwargs = {"horizon": horizon, "driver": "expert", "background": background}
    obs_all, act_all, lengths, terminated, clipped, done_ids, failed = [], [], [], [], 0, [], []
    with Worker(_ExpertRunner, traj, env_kwargs) as worker:
        for ego in tqdm(ids, desc="extract experts", unit="vehicle", disable=not progress):
            t0 = window_start_s(traj, ego, t_start_s)
            result, deaths = run_retried(worker, ego, seed, t_start_s, log=log,
                                         what=f"the expert replay of vehicle {ego} (window from t={t0:.1f} s)")
            if result is None:
                failed.append({"ego_id": ego, "t_start_s": t0, "exit_codes": [d.exitcode for d in deaths]})
                continue
            obs, act, term, n_clipped = result
            obs_all.append(obs)
            act_all.append(act)
            lengths.append(len(obs))
            terminated.append(term)
            clipped += n_clipped
            done_ids.append(ego)
    if not done_ids:
        raise SimulationError(f"SUMO crashed in the expert replay of every vehicle ({len(ids)}, each run twice)")
    if failed:
        log(f"extract: {len(failed)} vehicle(s) left out, SUMO crashed twice in each: "
            f"{[f['ego_id'] for f in failed]}")
    write_expert_data(out, np.concatenate(obs_all), np.concatenate(act_all), np.asarray(lengths), ENV_ID,
                      episode_terminated=np.asarray(terminated), force=force)
    cfg = ExtractConfig(str(traj.name), tuple(done_ids), horizon, background, seed, t_start_s)
    record = {"config": asdict(cfg), "episodes": len(done_ids), "steps": int(sum(lengths)),
              "terminated_early": int(sum(terminated)), "clipped_actions": clipped, "failed_vehicles": failed}
    write_json(sidecar(out), record)
    return load_expert_data(out)


def expert_ego_ids(path: str | Path) -> list[int]:
    """Ego ids of an expert file, in episode order (from its sidecar)."""
    side = sidecar(path)
    if not side.is_file():
        raise NgsimInputError(f"{side}: missing; it lists the expert file's ego ids")
    return [int(i) for i in json.loads(side.read_text())["config"]["ego_ids"]]


def load_experts_for_env(path: str | Path, n_beams: int = 20) -> ExpertData:
    """An expert file checked against the env's features (``n_beams`` lidar beams) and actions:
    :class:`NgsimInputError` names the file and what differs."""
    data = load_expert_data(path)
    if not is_ngsim_env(data.env_id):
        raise NgsimInputError(f"{path}: expert data is for env {data.env_id!r}, not {ENV_ID!r}")
    n_obs = len(feature_names(n_beams))
    if tuple(data.obs_shape) != (n_obs,) or tuple(data.action_shape) != (2,):
        raise NgsimInputError(f"{path}: expert data does not match the env's features: observations "
                              f"{tuple(data.obs_shape)} and actions {tuple(data.action_shape)}, the env "
                              f"with {n_beams} beams observes ({n_obs},) and acts with (2,)"
                              + missing_features_hint(int(np.prod(data.obs_shape)), n_beams))
    return data
