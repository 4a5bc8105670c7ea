"""Sampling PettingZoo ``ParallelEnv`` envs with one shared policy: many agents per env, several envs
in worker processes or Ray actors.

Each worker holds one multi-agent env (an :class:`EnvRunner`): it steps the env with one action per
live agent, resets it when no agent is left, and sends back arrays, not dicts of objects. The
:class:`AgentSampler` batches every live agent of every worker into one policy forward pass per step,
and treats each agent's episode as its own trajectory stream: agents enter and leave mid-batch, and a
stream still running when the batch is full is cut there (bootstrapped, as a time limit is).

The batch is an :class:`AgentRollout`: arrays shaped ``(rows, 1, ...)``, one row per agent step, the
rows of each stream contiguous and in time order, so GAE over the single column runs along each
stream and stops at its end (``terminated`` or ``truncated`` on its last row). Everything downstream of
the sampler (discriminator, GAE, TRPO) is the single-agent code, unchanged.

Where the workers run (:func:`make_agent_workers`): ``sync`` in this process (one env), ``async`` one
process per env, or Ray actors (``ray_address``), each holding its own simulator, so a cluster adds
simulators. A worker process that dies raises one of :data:`~ngsim_gail.core.rollout.ENV_WORKER_DIED`
in the main process, as the Gymnasium vector envs do.
"""

from __future__ import annotations

import multiprocessing as mp
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from ngsim_gail.core.policies import Policy
from ngsim_gail.core.rollout import Rollout, _finite_obs, make_parallel_env


class WorkerDied(EOFError):
    """A worker (process or Ray actor) is gone; an :class:`EOFError`, as a dead vector-env worker gives."""


@dataclass
class Packet:
    """What a worker sends back from a reset or step (arrays over agents)."""

    acted: list[str]
    """Agents that took the step's actions (empty after a reset)."""
    next_obs: np.ndarray
    """(acted, obs_dim): each acting agent's observation after the step (its last one if it ended)."""
    rewards: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    infos: dict[str, np.ndarray]
    """Numeric scalar entries of the acting agents' infos, one array per key (NaN where absent)."""
    live: list[str]
    """Agents to act next; after an automatic reset, the new episode's."""
    live_obs: np.ndarray
    reset: bool
    """The env finished its episode in this step and was reset."""
    env_time_s: float
    """Wall time spent inside the env (steps and resets) since the worker started."""


def _numeric_infos(infos: dict, names: list[str]) -> dict[str, np.ndarray]:
    keys: dict[str, None] = {}
    for n in names:
        for k, v in infos.get(n, {}).items():
            if isinstance(v, (bool, int, float, np.bool_, np.integer, np.floating)):
                keys.setdefault(k)
    return {k: np.array([float(infos.get(n, {}).get(k, np.nan)) for n in names]) for k in keys}


def _stack(obs: dict, names: list[str], obs_dim: int) -> np.ndarray:
    if not names:
        return np.empty((0, obs_dim), np.float32)
    return np.stack([np.asarray(obs[n], np.float32).reshape(obs_dim) for n in names])


class EnvRunner:
    """One multi-agent env in a worker: reset, step with arrays, reset again when its episode ends."""

    def __init__(self, env_id: str, env_kwargs: dict):
        self.env = make_parallel_env(env_id, env_kwargs)
        agent = self.env.possible_agents[0]
        self.observation_space = self.env.observation_space(agent)
        self.action_space = self.env.action_space(agent)
        self.obs_dim = int(np.prod(self.observation_space.shape))
        self.env_time_s = 0.0
        self._seed = 0
        self._episode = 0
        self.options: dict = {}
        """Options of the env's resets from now on (e.g. a curriculum's agent count)."""

    def spaces(self):
        return self.observation_space, self.action_space

    def set_options(self, options: dict) -> None:
        self.options = dict(options)

    def _reset(self) -> tuple[list[str], np.ndarray]:
        seed = int(np.random.SeedSequence([self._seed, self._episode]).generate_state(1)[0])
        self._episode += 1
        obs, _ = self.env.reset(seed=seed, options=dict(self.options) or None)
        live = list(self.env.agents)
        if not live:
            raise RuntimeError("the multi-agent env has no agent after reset")
        return live, _stack(obs, live, self.obs_dim)

    def reset(self, seed: int, options: dict | None = None) -> Packet:
        t0 = time.perf_counter()
        self._seed, self._episode = int(seed), 0
        if options is not None:
            self.options = dict(options)
        live, live_obs = self._reset()
        self.env_time_s += time.perf_counter() - t0
        e = np.empty(0)
        return Packet([], np.empty((0, self.obs_dim), np.float32), e, e.astype(bool), e.astype(bool), {},
                      live, live_obs, True, self.env_time_s)

    def step(self, names: list[str], actions: np.ndarray) -> Packet:
        t0 = time.perf_counter()
        obs, rew, term, trunc, infos = self.env.step({n: actions[i] for i, n in enumerate(names)})
        next_obs = _stack(obs, names, self.obs_dim)
        rewards = np.array([float(rew.get(n, 0.0)) for n in names])
        terminated = np.array([bool(term.get(n, False)) for n in names])
        truncated = np.array([bool(trunc.get(n, False)) for n in names]) & ~terminated
        packed = _numeric_infos(infos, names)
        live = list(self.env.agents)
        reset = not live
        if reset:
            live, live_obs = self._reset()
        else:
            live_obs = _stack(obs, live, self.obs_dim)
        self.env_time_s += time.perf_counter() - t0
        return Packet(names, next_obs, rewards, terminated, truncated, packed, live, live_obs, reset,
                      self.env_time_s)

    def close(self) -> None:
        self.env.close()


# ---------------------------------------------------------------------------------------------- workers
class InProcessWorkers:
    """The envs in this process, stepped one after another (for one env, or envs that can share a process)."""

    def __init__(self, env_id: str, num_envs: int, env_kwargs: dict):
        self.runners = [EnvRunner(env_id, env_kwargs) for _ in range(num_envs)]
        self.num_envs = num_envs
        self.single_observation_space, self.single_action_space = self.runners[0].spaces()

    def call(self, method: str, args: list[tuple]) -> list[Any]:
        return [getattr(r, method)(*a) for r, a in zip(self.runners, args)]

    def close(self, terminate: bool = False) -> None:
        for r in self.runners:
            r.close()


def _serve(conn, env_id: str, env_kwargs: dict) -> None:
    """A worker process: one :class:`EnvRunner`, commands from the pipe until ``close``."""
    try:
        runner = EnvRunner(env_id, env_kwargs)
        conn.send(("ok", runner.spaces()))
    except Exception as exc:  # sent to the main process, which raises it
        conn.send(("error", exc))
        return
    while True:
        method, args = conn.recv()
        if method == "close":
            runner.close()
            conn.send(("ok", None))
            return
        try:
            conn.send(("ok", getattr(runner, method)(*args)))
        except Exception as exc:
            conn.send(("error", exc))


class ProcessWorkers:
    """One process per env (the ``async`` kind), each holding its own simulator; calls run in parallel."""

    def __init__(self, env_id: str, num_envs: int, env_kwargs: dict):
        ctx = mp.get_context("fork")
        self.num_envs = num_envs
        self.conns, self.processes = [], []
        for _ in range(num_envs):
            parent, child = ctx.Pipe()
            proc = ctx.Process(target=_serve, args=(child, env_id, env_kwargs), daemon=True)
            proc.start()
            child.close()
            self.conns.append(parent)
            self.processes.append(proc)
        spaces = self._receive_all()
        self.single_observation_space, self.single_action_space = spaces[0]

    def _receive_all(self) -> list[Any]:
        results, error = [], None
        for conn in self.conns:
            try:
                status, value = conn.recv()
            except (EOFError, ConnectionResetError) as exc:
                raise WorkerDied(f"an env worker process died: {exc!r}") from exc
            if status == "error" and error is None:
                error = value
            results.append(value)
        if error is not None:
            raise error
        return results

    def call(self, method: str, args: list[tuple]) -> list[Any]:
        try:
            for conn, a in zip(self.conns, args):
                conn.send((method, a))
        except (BrokenPipeError, ConnectionResetError) as exc:
            raise WorkerDied(f"an env worker process died: {exc!r}") from exc
        return self._receive_all()

    def close(self, terminate: bool = False) -> None:
        for conn, proc in zip(self.conns, self.processes):
            if terminate or not proc.is_alive():
                proc.terminate()
                continue
            try:
                conn.send(("close", ()))
                conn.recv()
            except (EOFError, BrokenPipeError, ConnectionResetError):
                pass
        for proc in self.processes:
            proc.join(timeout=5)
            if proc.is_alive():
                proc.kill()


class RayWorkers:
    """One Ray actor per env, each holding its own simulator; calls run in parallel on the cluster."""

    def __init__(self, env_id: str, num_envs: int, env_kwargs: dict, address: str):
        import ray

        self._ray = ray
        self._owns_ray = not ray.is_initialized()  # then close() shuts down what this started
        if self._owns_ray:
            if address == "local":
                ray.init(num_cpus=num_envs, include_dashboard=False, log_to_driver=False)
            else:
                ray.init(address=address, log_to_driver=False)
        actor = ray.remote(num_cpus=1)(EnvRunner)
        self.num_envs = num_envs
        self.actors = [actor.remote(env_id, env_kwargs) for _ in range(num_envs)]
        self.single_observation_space, self.single_action_space = self._get(
            [a.spaces.remote() for a in self.actors])[0]

    def _get(self, futures):
        try:
            return self._ray.get(futures)
        except self._ray.exceptions.RayActorError as exc:
            raise WorkerDied(f"a Ray env actor died: {exc}") from exc
        except self._ray.exceptions.RayTaskError as exc:
            raise exc.as_instanceof_cause() from None

    def call(self, method: str, args: list[tuple]) -> list[Any]:
        return self._get([getattr(a, method).remote(*x) for a, x in zip(self.actors, args)])

    def close(self, terminate: bool = False) -> None:
        for a in self.actors:
            self._ray.kill(a)
        if self._owns_ray:
            self._ray.shutdown()


def make_agent_workers(env_id: str, num_envs: int, kind: str = "async", env_kwargs: dict | None = None,
                       ray_address: str | None = None):
    """``num_envs`` multi-agent envs: Ray actors when ``ray_address`` is given (``local`` starts Ray here),
    else ``kind`` ``sync`` (this process) or ``async`` (one process each)."""
    kwargs = dict(env_kwargs or {})
    if ray_address:
        return RayWorkers(env_id, num_envs, kwargs, ray_address)
    if kind == "sync":
        return InProcessWorkers(env_id, num_envs, kwargs)
    if kind == "async":
        return ProcessWorkers(env_id, num_envs, kwargs)
    raise ValueError(f"vector env kind must be 'sync' or 'async', got {kind!r}")


# ---------------------------------------------------------------------------------------------- sampling
@dataclass
class AgentRollout(Rollout):
    """A multi-agent batch (see the module doc): one column, one row per agent step."""

    row_infos: dict[str, np.ndarray] = field(default_factory=dict)
    """Numeric info entries of each row (the step's own info), shape (rows,)."""
    stream_ids: np.ndarray = field(default_factory=lambda: np.empty(0, np.int64))
    """(rows,) id of the agent episode each row belongs to, unique across batches of a sampler."""
    ended: np.ndarray = field(default_factory=lambda: np.empty(0, bool))
    """(rows,) the env ended the agent's episode at this row (not the batch cut)."""
    worker_env_time_s: np.ndarray = field(default_factory=lambda: np.empty(0))

    @property
    def done(self) -> np.ndarray:
        return self.ended[:, None]

    def step_info(self, key: str, fill: float = np.nan) -> np.ndarray:
        values = self.row_infos.get(key)
        return np.full(self.env_rewards.shape, fill) if values is None else values[:, None].astype(np.float64)

    @property
    def env_time_s(self) -> np.ndarray:
        return self.worker_env_time_s


class AgentSampler:
    """Steps multi-agent workers with one shared policy; agent episodes run across batches.

    ``collect(policy, steps_per_env)`` gathers at least ``steps_per_env * num_envs`` agent steps
    (the last joint step may add a few more). ``reset(seed)`` starts every env afresh.
    """

    num_columns = 1

    def __init__(self, workers):
        self.workers = workers
        self.num_envs = workers.num_envs
        self.obs: list | None = None   # per worker: (live agent names, their observations)
        self._streams: dict[tuple[int, str], int] = {}
        self._returns: dict[int, float] = {}
        self._lengths: dict[int, int] = {}
        self._next_stream = 0
        self._states: dict[int, torch.Tensor] = {}   # a recurrent policy's state of each running stream
        self._fresh = False
        self._env_time = np.zeros(self.num_envs)
        self.reset_options: dict = {}
        """Options every env's reset gets (:meth:`set_reset_options`)."""

    def set_reset_options(self, options: dict) -> None:
        """Options for every env's resets from now on (an episode running keeps its own): how a
        callback changes what the envs sample, e.g. a curriculum of agent counts."""
        self.reset_options = dict(options)
        if self.obs is not None:
            self.workers.call("set_options", [(self.reset_options,)] * self.num_envs)

    def reset(self, seed: int) -> None:
        seeds = np.random.SeedSequence(int(seed)).generate_state(self.num_envs)
        packets = self.workers.call("reset", [(int(s), self.reset_options) for s in seeds])
        self.obs = [(p.live, p.live_obs) for p in packets]
        self._streams.clear()
        self._returns.clear()
        self._lengths.clear()
        self._states.clear()
        self._env_time = np.array([p.env_time_s for p in packets])
        self._fresh = True

    def _stream(self, w: int, name: str) -> int:
        key = (w, name)
        sid = self._streams.get(key)
        if sid is None:
            sid = self._streams[key] = self._next_stream
            self._returns[sid], self._lengths[sid] = 0.0, 0
            self._next_stream += 1
        return sid

    @torch.no_grad()
    def collect(self, policy: Policy, steps_per_env: int) -> AgentRollout:
        if self.obs is None:
            raise RuntimeError("AgentSampler.reset(seed) must be called before collect()")
        target = steps_per_env * self.num_envs
        chunks: dict[str, list] = {k: [] for k in ("obs", "act", "next", "rew", "term", "trunc", "sid")}
        info_chunks: list[dict[str, np.ndarray]] = []
        ep_returns, ep_lengths = [], []
        h0: dict[int, torch.Tensor] = {}   # recurrent: each stream's state at its first row of this batch
        rows = 0
        while rows < target:
            obs_all = _finite_obs(np.concatenate([o for _, o in self.obs]), sum(len(n) for n, _ in self.obs))
            if policy.recurrent:
                live = [self._stream(w, n) for w, (names, _) in enumerate(self.obs) for n in names]
                dist, state_in = policy.step_keyed(torch.from_numpy(obs_all), live, self._states)
                for sid, h in zip(live, state_in):
                    h0.setdefault(sid, h)
            else:
                dist = policy.distribution(torch.from_numpy(obs_all))
            action = dist.sample().numpy()
            env_action = np.asarray(policy.to_env(action))
            bounds = np.cumsum([0] + [len(n) for n, _ in self.obs])
            packets = self.workers.call("step", [(names, env_action[bounds[w]:bounds[w + 1]])
                                                 for w, (names, _) in enumerate(self.obs)])
            for w, p in enumerate(packets):
                sids = np.array([self._stream(w, n) for n in p.acted], dtype=np.int64)
                done = p.terminated | p.truncated
                for j, sid in enumerate(sids.tolist()):
                    self._returns[sid] += float(p.rewards[j])
                    self._lengths[sid] += 1
                    if done[j]:
                        ep_returns.append(self._returns.pop(sid))
                        ep_lengths.append(self._lengths.pop(sid))
                        self._states.pop(sid, None)
                        del self._streams[(w, p.acted[j])]
                if p.reset:  # a new episode: every agent of the old one has ended
                    for key in [k for k in self._streams if k[0] == w]:
                        self._states.pop(self._streams.pop(key), None)
                sl = slice(bounds[w], bounds[w + 1])
                chunks["obs"].append(obs_all[sl])
                chunks["act"].append(action[sl])
                chunks["next"].append(_finite_obs(p.next_obs, len(p.acted)))
                chunks["rew"].append(p.rewards)
                chunks["term"].append(p.terminated)
                chunks["trunc"].append(p.truncated)
                chunks["sid"].append(sids)
                info_chunks.append(p.infos)
                self._env_time[w] = p.env_time_s
            self.obs = [(p.live, p.live_obs) for p in packets]
            rows += len(obs_all)
        sid = np.concatenate(chunks["sid"])
        order = _stream_order(sid)
        obs = np.concatenate(chunks["obs"])[order]
        term = np.concatenate(chunks["term"])[order]
        trunc = np.concatenate(chunks["trunc"])[order]
        sid = sid[order]
        ended = term | trunc
        last = np.r_[sid[1:] != sid[:-1], True]     # each stream's last row in this batch
        trunc = trunc | (last & ~term)              # a stream still running: cut, bootstrap there
        keys = {k for chunk in info_chunks for k in chunk}
        n_rows = [len(c) for c in chunks["rew"]]
        row_infos = {k: np.concatenate([c.get(k, np.full(n, np.nan)) for c, n in zip(info_chunks, n_rows)])[order]
                     for k in keys}
        fresh, self._fresh = self._fresh, False
        col = (lambda a: a[:, None])
        starts = np.r_[True, sid[1:] != sid[:-1]] if len(sid) else np.zeros(0, bool)
        seg_h0 = None
        if policy.recurrent:  # one segment per stream; h0 from the state it entered the batch with
            seg_h0 = torch.stack([h0[s] for s in sid[starts].tolist()]).numpy()
        return AgentRollout(
            obs=col(obs), actions=col(np.concatenate(chunks["act"])[order]),
            env_rewards=col(np.concatenate(chunks["rew"])[order]), terminated=col(term), truncated=col(trunc),
            next_obs=col(np.concatenate(chunks["next"])[order]), episode_returns=ep_returns,
            episode_lengths=ep_lengths, infos=[], fresh_start=fresh, row_infos=row_infos, stream_ids=sid,
            ended=ended, worker_env_time_s=self._env_time.copy(),
            segment_starts=None if seg_h0 is None else col(starts), segment_h0=seg_h0)

    def close(self, terminate: bool = False) -> None:
        self.workers.close(terminate=terminate)


def _stream_order(stream_ids: np.ndarray) -> np.ndarray:
    """Row order that makes each stream's rows contiguous (streams by first appearance, rows in time order)."""
    _, first, inverse = np.unique(stream_ids, return_index=True, return_inverse=True)
    rank = np.argsort(np.argsort(first))       # streams ranked by their first row
    return np.argsort(rank[inverse], kind="stable")


def parallel_random_return(env_id: str, episodes: int, seed: int, env_kwargs: dict | None = None) -> float:
    """Mean return of ``episodes`` agent episodes with uniformly random actions (the thesis' 0 of the
    scaled return, for a multi-agent env)."""
    runner = EnvRunner(env_id, dict(env_kwargs or {}))
    space = runner.action_space
    space.seed(seed)
    returns: list[float] = []
    running: dict[str, float] = {}
    try:
        p = runner.reset(seed)
        while len(returns) < episodes:
            actions = np.stack([space.sample() for _ in p.live]) if p.live else np.empty((0, *space.shape))
            p = runner.step(p.live, actions)
            for j, n in enumerate(p.acted):
                running[n] = running.get(n, 0.0) + float(p.rewards[j])
                if p.terminated[j] or p.truncated[j]:
                    returns.append(running.pop(n))
            if p.reset:
                running.clear()
    finally:
        runner.close()
    return float(np.mean(returns))
