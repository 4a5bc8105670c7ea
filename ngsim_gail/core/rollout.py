"""Vectorised environments and batched sampling of on-policy rollouts.

Environments are Gymnasium vector envs (``sync`` in-process, or ``async``: one process per env, needed
where an env holds a process-wide simulator such as libsumo) in ``SAME_STEP`` autoreset mode: when an
episode ends, ``step`` returns the reset observation and puts the episode's final observation in
``info["final_obs"]``, which is what GAE needs to bootstrap a truncated episode, and the step's own info
in ``info["final_info"]``.

Every env of a vector env is wrapped in :class:`EnvTime`, which adds ``info["env_time_s"]``: the wall
time spent inside that env (its steps and resets) since it was made.
"""

from __future__ import annotations

import importlib
import time
from collections import deque
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch
from gymnasium.vector import AutoresetMode

from ngsim_gail.base.errors import BadInputError
from ngsim_gail.core.divergence import TrainingDiverged
from ngsim_gail.core.policies import Policy
from ngsim_gail.core.sequences import Segments, segments_of


class EnvIdError(BadInputError):
    """The env id is not registered in Gymnasium."""


def base_env_id(env_id: str) -> str:
    """The registered id of ``env_id``: ``module:Id`` and ``Id`` name the same env."""
    return env_id.rpartition(":")[2]


def env_name(env_id: str) -> str:
    """``module:Name-v5`` -> ``Name``: the env without its module and version."""
    return base_env_id(env_id).split("-v")[0]


def same_env(a: str, b: str) -> bool:
    """Whether two env ids name the same env (``module:Id`` equals ``Id``), a multi-agent env
    counting as its single-agent twin (:func:`register_parallel_env`): they observe and act alike."""
    return _twin(base_env_id(a)) == _twin(base_env_id(b))


PARALLEL_ENVS: dict[str, tuple[str, str | None]] = {}
"""Registered PettingZoo ``ParallelEnv`` ids: entry point ``module:attr`` and single-agent twin id."""


def register_parallel_env(env_id: str, entry_point: str, single_agent_id: str | None = None) -> None:
    """Register a PettingZoo ``ParallelEnv`` under ``env_id`` (Gymnasium has no registry for them), so
    that a config's ``env_id`` can name it; ``single_agent_id``: the Gymnasium env whose observations and
    actions it shares (expert data of that env trains on it)."""
    PARALLEL_ENVS[env_id] = (entry_point, single_agent_id)


def _twin(env_id: str) -> str:
    entry = PARALLEL_ENVS.get(env_id)
    return entry[1] if entry is not None and entry[1] else env_id


def is_parallel_env(env_id: str) -> bool:
    """Whether ``env_id`` (``module:Id`` imports ``module``) names a registered multi-agent env."""
    try:
        return _import_env_modules(env_id) in PARALLEL_ENVS
    except ModuleNotFoundError:
        return False


def make_parallel_env(env_id: str, kwargs: dict | None = None):
    """A new instance of the registered multi-agent env ``env_id`` with ``kwargs``."""
    name = _import_env_modules(env_id)
    if name not in PARALLEL_ENVS:
        raise EnvIdError(f"unknown multi-agent env id {env_id!r}; registered: {sorted(PARALLEL_ENVS)}")
    module, _, attr = PARALLEL_ENVS[name][0].partition(":")
    return getattr(importlib.import_module(module), attr)(**dict(kwargs or {}))


def check_env_id(env_id: str) -> None:
    """A clear :class:`EnvIdError` unless ``env_id`` names a Gymnasium env or a registered multi-agent env."""
    if not is_parallel_env(env_id):
        resolve_env_id(env_id)


def _import_env_modules(env_id: str) -> str:
    """Import ``module`` of a ``module:Id`` env id (it registers the env); return the bare id."""
    module, _, name = env_id.rpartition(":")
    if module:
        importlib.import_module(module)
    return name


def resolve_env_id(env_id: str) -> gym.envs.registration.EnvSpec:
    """The EnvSpec of ``env_id`` (``module:Id`` imports ``module``), or a clear :class:`EnvIdError`."""
    try:
        return gym.spec(_import_env_modules(env_id))
    except (gym.error.Error, ModuleNotFoundError) as exc:
        raise EnvIdError(f"unknown env id {env_id!r}: {exc}. Use a registered Gymnasium id "
                         f"(e.g. Hopper-v5, Pendulum-v1) or module:Id to import the module that "
                         f"registers it") from exc


def make_env_fn(env_id: str, kwargs: dict | None = None):
    """A thunk making one env; AsyncVectorEnv runs it in a worker process, which registers the env itself."""
    kwargs = dict(kwargs or {})

    def thunk() -> gym.Env:
        return gym.make(_import_env_modules(env_id), **kwargs)
    return thunk


class EnvTime(gym.Wrapper):
    """Adds ``info["env_time_s"]`` to every step and reset: the wall time spent inside the wrapped
    env (steps and resets) since this wrapper was made. A vector env's infos then hold each env's
    running total, which is also right across autoresets (a reset's info carries its own time)."""

    def __init__(self, env: gym.Env):
        super().__init__(env)
        self.env_time_s = 0.0

    def reset(self, **kwargs):
        t0 = time.perf_counter()
        obs, info = self.env.reset(**kwargs)
        self.env_time_s += time.perf_counter() - t0
        return obs, {**info, "env_time_s": self.env_time_s}

    def step(self, action):
        t0 = time.perf_counter()
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.env_time_s += time.perf_counter() - t0
        return obs, reward, terminated, truncated, {**info, "env_time_s": self.env_time_s}


def _timed(fn):
    return lambda: EnvTime(fn())


def make_vector_env(env_id: str, num_envs: int, kind: str = "sync", env_kwargs: dict | None = None
                    ) -> gym.vector.VectorEnv:
    """``num_envs`` copies of ``env_id``, each wrapped in :class:`EnvTime`, in SAME_STEP autoreset mode."""
    resolve_env_id(env_id)
    fns = [_timed(make_env_fn(env_id, dict(env_kwargs or {}))) for _ in range(num_envs)]
    if kind == "sync":
        return gym.vector.SyncVectorEnv(fns, autoreset_mode=AutoresetMode.SAME_STEP)
    if kind == "async":
        return gym.vector.AsyncVectorEnv(fns, autoreset_mode=AutoresetMode.SAME_STEP)
    raise ValueError(f"vector env kind must be 'sync' or 'async', got {kind!r}")


@dataclass
class Rollout:
    """Arrays shaped (T, num_envs, ...). ``next_obs[t]`` is s_{t+1} of the *same* episode."""

    obs: np.ndarray
    actions: np.ndarray
    env_rewards: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    """True at time limits, and on the last row for every env still running (the batch cut)."""
    next_obs: np.ndarray
    episode_returns: list[float]
    episode_lengths: list[int]
    infos: list[dict]
    """The vector env's info of each step (``T`` dicts of arrays over the envs, with ``_key`` masks;
    on a step that ended an episode, the env's own info is under ``final_info``); see :meth:`step_info`."""
    fresh_start: bool = False
    """The envs were reset (seeded) right before this batch: no episode continues from the last one."""
    segment_starts: np.ndarray | None = None
    """Recurrent policies: (T, num_envs) rows that begin a segment (:mod:`ngsim_gail.core.sequences`);
    None for a feed-forward policy."""
    segment_h0: np.ndarray | None = None
    """Recurrent policies: (S, H) each segment's initial state, the policy's state carried over the
    batch cut for a column's first segment, zeros for a segment that begins an episode."""

    def segments(self) -> Segments | None:
        """The batch's :class:`~ngsim_gail.core.sequences.Segments`, or None (feed-forward policy)."""
        return None if self.segment_h0 is None else segments_of(self.segment_starts, self.segment_h0)

    @property
    def num_steps(self) -> int:
        return int(self.obs.shape[0] * self.obs.shape[1])

    @property
    def env_time_s(self) -> np.ndarray:
        """Each env's (worker's) running total of wall time spent inside it (:class:`EnvTime`), s;
        NaN where the envs do not report it."""
        last = self.infos[-1] if self.infos else {}
        return np.asarray(last["env_time_s"], float) if "env_time_s" in last else np.full(self.obs.shape[1], np.nan)

    @property
    def done(self) -> np.ndarray:
        """(T, num_envs): the step ended its episode (terminated or truncated by the env)."""
        return np.array([info.get("_final_obs", np.zeros(self.obs.shape[1], bool)) for info in self.infos])

    def step_info(self, key: str, fill: float = np.nan) -> np.ndarray:
        """(T, num_envs) float array of each step's own ``info[key]`` (``fill`` where absent): on a
        step that ended an episode the value comes from ``final_info``, not from the next episode's
        reset info that SAME_STEP autoreset puts in its place."""
        out = np.full(self.env_rewards.shape, fill, np.float64)
        for t, info in enumerate(self.infos):
            if key in info:
                mask = info[f"_{key}"]
                out[t, mask] = np.asarray(info[key], np.float64)[mask]
            final = info.get("final_info")
            if final is not None:
                ended = info["_final_info"]
                out[t, ended] = fill
                if key in final:
                    mask = ended & final[f"_{key}"]
                    out[t, mask] = np.asarray(final[key], np.float64)[mask]
        return out


class Sampler:
    """Steps a vector env with a policy; keeps episodes running across batches.

    ``reset(seed)`` starts every env afresh (the trainer does so right after each checkpoint, so that a
    resumed run samples exactly what an uninterrupted one does: env states need not be saved).
    """

    def __init__(self, envs: gym.vector.VectorEnv):
        self.envs = envs
        self.num_envs = envs.num_envs
        self.num_columns = envs.num_envs  # a batch's second axis
        self.obs: np.ndarray | None = None
        self.state: torch.Tensor | None = None
        """A recurrent policy's state of each env's running episode (None: at the envs' start)."""
        self._ret = np.zeros(self.num_envs)
        self._len = np.zeros(self.num_envs, dtype=np.int64)
        self._fresh = False

    def reset(self, seed: int) -> None:
        obs, _ = self.envs.reset(seed=int(seed))
        self.obs = _finite_obs(obs, self.num_envs)
        self.state = None
        self._ret[:] = 0.0
        self._len[:] = 0
        self._fresh = True

    @torch.no_grad()
    def collect(self, policy: Policy, steps_per_env: int) -> Rollout:
        if self.obs is None:
            raise RuntimeError("Sampler.reset(seed) must be called before collect()")
        T, N = steps_per_env, self.num_envs
        obs_dim = self.obs.shape[1]
        obs_buf = np.empty((T, N, obs_dim), np.float32)
        next_buf = np.empty((T, N, obs_dim), np.float32)
        rew = np.empty((T, N), np.float64)
        term = np.empty((T, N), bool)
        trunc = np.empty((T, N), bool)
        actions = None
        ep_returns, ep_lengths, infos = [], [], []
        obs = self.obs
        state = self.state if self.state is not None else policy.initial_state(N)  # None: no state
        state_in = None if state is None else state.clone()   # carried over the batch cut
        starts = np.zeros((T, N), bool)
        starts[0] = True
        for t in range(T):
            dist, state = policy.step(torch.from_numpy(obs), state)  # batched inference
            action = dist.sample().numpy()
            if actions is None:
                actions = np.empty((T, *action.shape), action.dtype)
            next_obs, reward, terminated, truncated, info = self.envs.step(policy.to_env(action))
            next_obs = _finite_obs(next_obs, N)
            infos.append(info)
            done = terminated | truncated
            final = next_obs.copy()
            if done.any():
                for i in np.flatnonzero(done):
                    final[i] = np.asarray(info["final_obs"][i], dtype=np.float32).reshape(obs_dim)
            obs_buf[t], actions[t], next_buf[t] = obs, action, final
            rew[t], term[t], trunc[t] = reward, terminated, truncated
            self._ret += reward
            self._len += 1
            for i in np.flatnonzero(done):
                ep_returns.append(float(self._ret[i]))
                ep_lengths.append(int(self._len[i]))
                self._ret[i] = 0.0
                self._len[i] = 0
            if state is not None and done.any():  # the next step begins a new episode
                state[torch.from_numpy(done)] = 0.0
                if t + 1 < T:
                    starts[t + 1] = done
            obs = next_obs
        self.obs = obs
        self.state = state
        trunc[-1] |= ~term[-1]  # the batch ends mid-episode: bootstrap there, as at a time limit
        fresh, self._fresh = self._fresh, False
        h0 = None
        if state_in is not None:  # per column: the carried state, then a zero state per episode start
            h0 = np.zeros((int(starts.sum()), state_in.shape[1]), np.float32)
            h0[np.r_[0, np.cumsum(starts.sum(0))[:-1]]] = state_in.numpy()
        return Rollout(obs_buf, actions, rew, term, trunc, next_buf, ep_returns, ep_lengths, infos, fresh,
                       starts if h0 is not None else None, h0)

    def close(self, terminate: bool = False) -> None:
        """Close the envs; when a worker process is gone (or ``terminate``), stop the others
        without waiting for them."""
        try:
            self.envs.close(terminate=terminate)
        except ENV_WORKER_DIED:
            for proc in getattr(self.envs, "processes", ()):
                if proc.is_alive():
                    proc.terminate()


ENV_WORKER_DIED = (BrokenPipeError, EOFError, ConnectionResetError)
"""What an async vector env raises when one of its worker processes is gone."""


def _finite_obs(obs, num_envs: int) -> np.ndarray:
    """A vector env's observations as (num_envs, obs_dim) float32; :class:`TrainingDiverged` on NaN/inf
    (the policy must not see them: its distribution would be undefined)."""
    obs = np.asarray(obs, dtype=np.float32).reshape(num_envs, -1)
    if not np.isfinite(obs).all():
        raise TrainingDiverged("the env returned NaN or inf observations")
    return obs


@dataclass
class Episode:
    observations: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terminated: bool

    @property
    def total_return(self) -> float:
        return float(self.rewards.sum())


def run_episode(env: gym.Env, act, seed: int, max_steps: int = 10_000) -> Episode:
    """One episode of a single env with ``act(obs) -> action`` (its ``reset()``, where it has one, is
    called first: a recurrent policy's :class:`~ngsim_gail.core.policies.Actor`); ``max_steps`` guards
    envs without a limit."""
    if callable(getattr(act, "reset", None)):
        act.reset()
    obs, _ = env.reset(seed=seed)
    observations, actions, rewards = [], [], []
    terminated = truncated = False
    while not (terminated or truncated) and len(rewards) < max_steps:
        action = act(obs)
        next_obs, r, terminated, truncated, _ = env.step(action)
        observations.append(np.asarray(obs, np.float32))
        actions.append(np.asarray(action))
        rewards.append(float(r))
        obs = next_obs
    return Episode(np.stack(observations), np.stack(actions), np.asarray(rewards), bool(terminated))


def random_policy_return(env_id: str, episodes: int, seed: int, env_kwargs: dict | None = None) -> float:
    """Mean return of uniformly random actions: the 0 of the thesis' scaled return."""
    env = make_env_fn(env_id, dict(env_kwargs or {}))()
    env.action_space.seed(seed)
    try:
        returns = [run_episode(env, lambda _obs: env.action_space.sample(), seed + k).total_return
                   for k in range(episodes)]
    finally:
        env.close()
    return float(np.mean(returns))


class EpisodeWindow:
    """The last ``size`` completed episode returns: the 'true return' a training iteration reports."""

    def __init__(self, size: int, values: list[float] | None = None):
        self.values: deque[float] = deque(values or [], maxlen=size)

    def extend(self, returns: list[float]) -> None:
        self.values.extend(returns)

    def mean(self) -> float:
        return float(np.mean(self.values)) if self.values else float("nan")
