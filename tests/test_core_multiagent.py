"""The core's multi-agent sampling: one stream per agent episode, GAE along each stream, workers in
this process, in processes and on Ray; training and resuming on a multi-agent env."""

from __future__ import annotations

import os
import signal
from collections import Counter

import numpy as np
import pandas as pd
import pytest
import torch
from core_fixtures import Corridor, small_config
from pettingzoo.test import parallel_api_test

from ngsim_gail.core.gae import compute_gae
from ngsim_gail.core.multiagent import AgentSampler, WorkerDied, make_agent_workers
from ngsim_gail.core.policies import make_policy
from ngsim_gail.core.rollout import ENV_WORKER_DIED, is_parallel_env, same_env
from ngsim_gail.core.trainer import Trainer

ENV = "core_fixtures:Corridor-v0"


def _policy():
    env = Corridor()
    torch.manual_seed(0)
    return make_policy(env.observation_space("a0"), env.action_space("a0"), (16,), 0.0, 10.0)


def test_the_fixture_follows_the_pettingzoo_api():
    parallel_api_test(Corridor(n_agents=5), num_cycles=50)
    assert is_parallel_env(ENV) and not is_parallel_env("CartPole-v1")


def test_each_agent_episode_is_one_contiguous_stream_with_its_end_and_the_batch_cut():
    n = 4  # agent i enters at step i and lives 3 + i steps: an episode holds 3+4+5+6 = 18 agent steps
    sampler = AgentSampler(make_agent_workers(ENV, 1, "sync", {"n_agents": n}))
    sampler.reset(7)
    ro = sampler.collect(_policy(), 25)   # one episode (18 rows) and part of the next
    sid, obs, term, trunc = ro.stream_ids, ro.obs[:, 0], ro.terminated[:, 0], ro.truncated[:, 0]
    assert ro.obs.shape[1] == 1 and ro.num_steps == len(sid) >= 25
    # rows of a stream are contiguous and in time order (steps left counts down by one)
    starts = np.r_[True, sid[1:] != sid[:-1]]
    assert len(np.unique(sid)) == starts.sum()
    for s in np.unique(sid):
        rows = np.flatnonzero(sid == s)
        assert np.all(np.diff(rows) == 1) and np.all(np.diff(obs[rows, 2]) == -1)
        np.testing.assert_array_equal(ro.next_obs[rows[:-1], 0], ro.obs[rows[1:], 0])  # s_{t+1} of the same agent
    # the first episode: each agent's whole life, ended by the env (odd agents terminated, even truncated)
    first = [s for s in np.unique(sid)[:n]]
    for s in first:
        rows = np.flatnonzero(sid == s)
        i = int(obs[rows[0], 1])
        assert len(rows) == 3 + i and ro.ended[rows[-1]] and not ro.ended[rows[:-1]].any()
        assert term[rows[-1]] == (i % 2 == 1) and trunc[rows[-1]] == (i % 2 == 0)
    # streams still running at the batch's end are cut there: truncated, not ended
    cut = [s for s in np.unique(sid) if not ro.ended[np.flatnonzero(sid == s)[-1]]]
    assert cut and all(trunc[np.flatnonzero(sid == s)[-1]] and not term[np.flatnonzero(sid == s)[-1]] for s in cut)
    lengths = Counter(ro.episode_lengths)  # the first episode's four agents, perhaps some of the next
    assert all(lengths[k] >= 1 for k in (3, 4, 5, 6)) and sum(lengths.values()) == ro.ended.sum()
    assert ro.step_info("agent")[:, 0].tolist() == obs[:, 1].tolist()  # infos travel with their rows
    # GAE over the single column equals GAE run on each stream alone
    rng = np.random.default_rng(0)
    rew, val, nxt = (rng.normal(size=len(sid))[:, None] for _ in range(3))
    adv, _ = compute_gae(rew, val, nxt, ro.terminated, ro.truncated, 0.99, 0.95)
    for s in np.unique(sid):
        rows = np.flatnonzero(sid == s)
        a_s, _ = compute_gae(rew[rows], val[rows], nxt[rows], ro.terminated[rows], ro.truncated[rows], 0.99, 0.95)
        np.testing.assert_allclose(adv[rows], a_s, rtol=0, atol=1e-12)
    # a stream cut by the batch continues in the next batch under the same id
    ro2 = sampler.collect(_policy(), 10)
    assert set(cut) <= set(ro2.stream_ids.tolist())
    sampler.close()


def test_worker_processes_sample_what_one_process_samples_and_a_dead_worker_is_reported():
    kwargs = {"n_agents": 5}
    batches = []
    for kind in ("sync", "async"):
        sampler = AgentSampler(make_agent_workers(ENV, 2, kind, kwargs) if kind == "async" else
                               make_agent_workers(ENV, 2, "sync", kwargs))
        sampler.reset(11)
        torch.manual_seed(5)
        batches.append(sampler.collect(_policy(), 30))
        if kind == "async":
            os.kill(sampler.workers.processes[0].pid, signal.SIGKILL)
            sampler.workers.processes[0].join()
            with pytest.raises(ENV_WORKER_DIED) as err:
                sampler.collect(_policy(), 30)
            assert isinstance(err.value, WorkerDied)
            sampler.close(terminate=True)
        else:
            sampler.close()
    a, b = batches
    np.testing.assert_array_equal(a.obs, b.obs)
    np.testing.assert_array_equal(a.actions, b.actions)
    np.testing.assert_array_equal(a.truncated, b.truncated)
    assert a.episode_returns == b.episode_returns and len(a.episode_returns) >= 2


def test_trpo_on_a_multi_agent_env_learns_and_resumes_exactly(tmp_path):
    cfg = small_config(env_id=ENV, env_kwargs={"n_agents": 6}, num_envs=2, vector_env="async",
                       steps_per_iteration=256, total_env_steps=256 * 6, gamma=0.9)
    full = Trainer.new(cfg, tmp_path / "full", log=lambda _: None)
    full.train()
    rows = pd.read_csv(tmp_path / "full" / "metrics.csv")
    assert len(rows) == 6 and rows["episodes"].gt(0).all()
    assert rows["true_return"].iloc[-1] > rows["true_return"].iloc[0]   # the reward rewards action 0.5
    part = Trainer.new(cfg.replace(total_env_steps=256 * 4), tmp_path / "part", log=lambda _: None)
    part.train()
    resumed = Trainer.resume(tmp_path / "part", cfg, log=lambda _: None)
    resumed.train()
    again = pd.read_csv(tmp_path / "part" / "metrics.csv")
    cols = ["env_steps", "true_return", "kl", "entropy", "value_loss"]
    pd.testing.assert_frame_equal(rows[cols], again[cols])


def test_expert_data_of_the_single_agent_twin_fits_the_multi_agent_env():
    import ngsim_gail.envs  # noqa: F401  (registers NgsimI80Parallel-v0 with its twin NgsimI80-v0)

    assert same_env("ngsim_gail.envs:NgsimI80Parallel-v0", "ngsim_gail.envs:NgsimI80-v0")
    assert same_env("NgsimI80Parallel-v0", "NgsimI80-v0") and not same_env("NgsimI80Parallel-v0", "Hopper-v5")


def test_reset_options_reach_every_envs_next_episodes():
    sampler = AgentSampler(make_agent_workers(ENV, 2, "async", {"n_agents": 5}))
    sampler.reset(3)
    sampler.collect(_policy(), 10)
    sampler.set_reset_options({"n_agents": 2})   # e.g. a curriculum's next stage
    ro = sampler.collect(_policy(), 60)           # the running episodes end, the next ones have 2 agents
    agents = ro.obs[:, 0, 1]
    late = ro.stream_ids > ro.stream_ids[0] + 12   # streams begun well after the change
    assert late.any() and set(agents[late].tolist()) <= {0.0, 1.0}
    sampler.reset(3)                              # a fresh start keeps the options
    assert set(sampler.collect(_policy(), 20).obs[:, 0, 1].tolist()) <= {0.0, 1.0}
    sampler.close()
