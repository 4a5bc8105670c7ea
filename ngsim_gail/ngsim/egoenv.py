"""``NgsimI80Egos-v0``: ``NgsimI80-v0`` whose ego is drawn from a given set of vehicles.

Training needs episodes of the *training* vehicles only (the test vehicles stay in the traffic
as background); ``NgsimI80-v0`` draws its ego among all vehicles. :class:`EgoSubset` draws the
ego itself (seeded by ``reset(seed=...)``) and passes it to the env, whose features, actions and
termination are untouched. It also measures, per process, the wall time spent inside the env
(SUMO and feature code) and each finished episode's mean distance between the driven and the
recorded ego position; ``VectorEnv.call`` reads both from the worker processes.

Use it through the core's ``module:Id`` syntax so that every worker process registers it::

    Config(env_id="ngsim_gail.ngsim.egoenv:NgsimI80Egos-v0",
           env_kwargs={"trajectories": "clean.parquet", "ego_ids": [3, 7, 9]})
"""

from __future__ import annotations

import math
import time

import gymnasium as gym
import numpy as np
from gymnasium.envs.registration import register, registry

from ngsim_gail.envs.env import NgsimI80Env

from .data import check_egos, load_trajectories

EGOS_ENV_ID = "NgsimI80Egos-v0"
TRAIN_ENV_ID = f"{__name__}:{EGOS_ENV_ID}"
"""The id the core's trainer is given (imports this module in each worker)."""
ENV_FAMILY = ("NgsimI80-v0", EGOS_ENV_ID)
"""Env ids whose observations and actions are the same (checkpoints move freely between them)."""


class EgoSubset(gym.Wrapper):
    """Draw the ego among ``ego_ids`` at every reset (unless ``options["ego_id"]`` is given)."""

    def __init__(self, env: NgsimI80Env, ego_ids=None):
        super().__init__(env)
        self.ego_ids = None if ego_ids is None else np.asarray(
            check_egos(env.unwrapped.traj, ego_ids, env.unwrapped.horizon), dtype=np.int64)
        self._rng = np.random.default_rng()
        self.env_seconds = 0.0
        self._errors: list[float] = []
        self._lengths: list[int] = []
        self._episode_error: list[float] = []

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        opts = dict(options or {})
        if self.ego_ids is not None and opts.get("ego_id") is None:
            opts["ego_id"] = int(self._rng.choice(self.ego_ids))
        t0 = time.perf_counter()
        out = self.env.reset(seed=seed, options=opts)
        self.env_seconds += time.perf_counter() - t0
        self._episode_error = []
        return out

    def step(self, action):
        t0 = time.perf_counter()
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.env_seconds += time.perf_counter() - t0
        self._episode_error.append(math.hypot(info["ego_x_m"] - info["recorded_x_m"],
                                              info["ego_y_m"] - info["recorded_y_m"]))
        if terminated or truncated:
            self._errors.append(float(np.mean(self._episode_error)))
            self._lengths.append(len(self._episode_error))
        return obs, reward, terminated, truncated, info

    def pop_position_errors(self) -> list[tuple[float, int]]:
        """``(mean ego position error in m, steps)`` of each episode finished since the last call."""
        out = list(zip(self._errors, self._lengths))
        self._errors, self._lengths = [], []
        return out


def make_env(trajectories, ego_ids=None, **kwargs) -> EgoSubset:
    """Entry point of ``NgsimI80Egos-v0``: ``NgsimI80Env(trajectories, **kwargs)`` drawing its ego
    among ``ego_ids`` (all eligible vehicles when None)."""
    return EgoSubset(NgsimI80Env(load_trajectories(trajectories), **kwargs), ego_ids)


if EGOS_ENV_ID not in registry:
    register(id=EGOS_ENV_ID, entry_point=f"{__name__}:make_env", max_episode_steps=None,
             disable_env_checker=True)
