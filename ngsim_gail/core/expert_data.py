"""The expert-trajectory file format: one ``.npz`` (no pickles), written atomically.

Arrays (N = total steps, E = episodes):

==================== ============== ==========================================================
``observations``     (N, *obs)      float32, s_t
``actions``          (N, *act)      float32 (Box) or int64 (Discrete), a_t
``rewards``          (N,)           float32, the env's r_t (zeros where the env has none)
``episode_lengths``  (E,)           int64, steps per episode; episodes are stored back to back
``episode_terminated`` (E,)         bool, True when the episode ended by termination (not truncation)
``episode_returns``  (E,)           float64, Σ r_t per episode
``env_id``           ()             str, the Gymnasium id the data belongs to
``obs_shape``        (k,)           int64
``action_shape``     (m,)           int64 (empty for Discrete)
``mean_return``      ()             float64, the expert's mean episode return
``format_version``   ()             int64, currently 1
==================== ============== ==========================================================

:func:`write_expert_data` builds a file from plain arrays (the NGSIM part writes recorded driving with
it); :func:`load_expert_data` reads one with ``allow_pickle=False`` and checks it against an env.
"""

from __future__ import annotations

import io
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ngsim_gail.base.errors import BadInputError
from ngsim_gail.base.outputs import refuse_existing, write_bytes
from ngsim_gail.core.rollout import same_env

FORMAT_VERSION = 1
REQUIRED = ("observations", "actions", "rewards", "episode_lengths", "episode_terminated",
            "episode_returns", "env_id", "obs_shape", "action_shape", "mean_return", "format_version")


class ExpertDataError(BadInputError):
    """An expert file is unreadable, inconsistent, or does not match the env it is used with."""


@dataclass(frozen=True)
class ExpertData:
    observations: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    episode_lengths: np.ndarray
    episode_terminated: np.ndarray
    env_id: str
    obs_shape: tuple[int, ...]
    action_shape: tuple[int, ...]

    @property
    def episode_returns(self) -> np.ndarray:
        ends = np.cumsum(self.episode_lengths)
        return np.add.reduceat(self.rewards.astype(np.float64), ends - self.episode_lengths) \
            if len(ends) else np.zeros(0)

    @property
    def mean_return(self) -> float:
        return float(self.episode_returns.mean()) if len(self.episode_lengths) else float("nan")

    @property
    def num_episodes(self) -> int:
        return int(len(self.episode_lengths))

    def first(self, n_episodes: int) -> ExpertData:
        """The first ``n_episodes`` trajectories (all of them if the file holds fewer)."""
        n = min(int(n_episodes), self.num_episodes)
        steps = int(self.episode_lengths[:n].sum())
        return ExpertData(self.observations[:steps], self.actions[:steps], self.rewards[:steps],
                          self.episode_lengths[:n], self.episode_terminated[:n], self.env_id,
                          self.obs_shape, self.action_shape)

    def check_env(self, env_id: str, obs_shape: tuple[int, ...], action_shape: tuple[int, ...],
                  source: str | Path = "expert data") -> None:
        """Raise :class:`ExpertDataError` unless this data belongs to ``env_id`` with these shapes."""
        if not same_env(self.env_id, env_id):
            raise ExpertDataError(f"{source}: expert data is for env {self.env_id!r}, not {env_id!r}")
        if tuple(self.obs_shape) != tuple(obs_shape):
            raise ExpertDataError(f"{source}: observations have shape {tuple(self.obs_shape)}, "
                                  f"env {env_id!r} observes {tuple(obs_shape)}")
        if tuple(self.action_shape) != tuple(action_shape):
            raise ExpertDataError(f"{source}: actions have shape {tuple(self.action_shape)}, "
                                  f"env {env_id!r} acts with {tuple(action_shape)}")


def validate(data: ExpertData, source: str | Path = "expert data") -> None:
    n = len(data.observations)
    if data.observations.shape[1:] != tuple(data.obs_shape):
        raise ExpertDataError(f"{source}: 'observations' shape {data.observations.shape} does not match "
                              f"obs_shape {tuple(data.obs_shape)}")
    if data.actions.shape != (n, *data.action_shape):
        raise ExpertDataError(f"{source}: 'actions' shape {data.actions.shape}, expected "
                              f"{(n, *data.action_shape)}")
    if data.rewards.shape != (n,):
        raise ExpertDataError(f"{source}: 'rewards' shape {data.rewards.shape}, expected ({n},)")
    if data.episode_lengths.ndim != 1 or (data.episode_lengths < 1).any() or data.episode_lengths.sum() != n:
        raise ExpertDataError(f"{source}: 'episode_lengths' must be positive and sum to the {n} steps, "
                              f"got sum {int(data.episode_lengths.sum())}")
    if data.episode_terminated.shape != data.episode_lengths.shape:
        raise ExpertDataError(f"{source}: 'episode_terminated' needs one entry per episode")
    if not np.isfinite(data.observations).all() or not np.isfinite(data.actions).all():
        raise ExpertDataError(f"{source}: observations or actions contain NaN or inf")


def write_expert_data(path: str | Path, observations: np.ndarray, actions: np.ndarray,
                      episode_lengths: np.ndarray, env_id: str, rewards: np.ndarray | None = None,
                      episode_terminated: np.ndarray | None = None, force: bool = False) -> Path:
    """Write an expert file from arrays (episodes back to back); refuses to overwrite unless ``force``.

    ``rewards`` default to zeros (recorded human driving has no reward); ``episode_terminated`` to False.
    """
    path = Path(path)
    refuse_existing([path], force)
    observations = np.asarray(observations, dtype=np.float32)
    actions = np.asarray(actions)
    actions = actions.astype(np.int64 if np.issubdtype(actions.dtype, np.integer) else np.float32)
    lengths = np.asarray(episode_lengths, dtype=np.int64).reshape(-1)
    n = len(observations)
    rewards = np.zeros(n, np.float32) if rewards is None else np.asarray(rewards, np.float32).reshape(-1)
    terminated = (np.zeros(len(lengths), bool) if episode_terminated is None
                  else np.asarray(episode_terminated, bool).reshape(-1))
    data = ExpertData(observations, actions, rewards, lengths, terminated, str(env_id),
                      tuple(observations.shape[1:]), tuple(actions.shape[1:]))
    validate(data, path)
    buffer = io.BytesIO()
    np.savez(buffer, observations=observations, actions=actions, rewards=rewards,
             episode_lengths=lengths, episode_terminated=terminated,
             episode_returns=data.episode_returns, env_id=np.array(str(env_id)),
             obs_shape=np.array(data.obs_shape, np.int64), action_shape=np.array(data.action_shape, np.int64),
             mean_return=np.array(data.mean_return), format_version=np.array(FORMAT_VERSION))
    write_bytes(path, buffer.getvalue())
    return path


def load_expert_data(path: str | Path) -> ExpertData:
    """Read and validate an expert file; every problem is an :class:`ExpertDataError` naming the file."""
    path = Path(path)
    if not path.is_file():
        raise ExpertDataError(f"{path}: no such expert file")
    try:
        with np.load(path, allow_pickle=False) as npz:
            missing = [k for k in REQUIRED if k not in npz.files]
            if missing:
                raise ExpertDataError(f"{path}: not an expert file, missing field(s) {', '.join(missing)}")
            arrays = {k: npz[k] for k in REQUIRED}
    except ExpertDataError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise ExpertDataError(f"{path}: cannot read expert file ({exc})") from exc
    if int(arrays["format_version"]) != FORMAT_VERSION:
        raise ExpertDataError(f"{path}: format_version {int(arrays['format_version'])}, "
                              f"this code reads {FORMAT_VERSION}")
    data = ExpertData(arrays["observations"], arrays["actions"], arrays["rewards"],
                      arrays["episode_lengths"].astype(np.int64), arrays["episode_terminated"].astype(bool),
                      str(arrays["env_id"]), tuple(int(v) for v in arrays["obs_shape"]),
                      tuple(int(v) for v in arrays["action_shape"]))
    validate(data, path)
    return data
