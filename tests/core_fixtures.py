"""Shared helpers for the learning-core tests: real CartPole experts, small configs, a NaN-reward env,
a small multi-agent env (``Corridor``).

Imported by ``tests/test_core_*.py`` (pytest puts ``tests/`` on ``sys.path``); the NaN env is reachable
from a trainer as ``core_fixtures:CartPoleNaNReward-v0`` (Gymnasium's ``module:Id``).
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from gymnasium.envs.classic_control.cartpole import CartPoleEnv
from pettingzoo import ParallelEnv

from ngsim_gail.core.config import Config
from ngsim_gail.core.expert_data import write_expert_data
from ngsim_gail.core.rollout import register_parallel_env, run_episode

# Tiny nets: more threads than one per xdist worker only oversubscribe the 2 CI cores.
torch.set_num_threads(1)


def cartpole_controller(obs: np.ndarray) -> int:
    """A hand-tuned PD balance controller: push towards where the pole is falling (returns 500)."""
    x, x_dot, theta, theta_dot = obs
    return int(theta + 0.5 * theta_dot + 0.01 * x + 0.1 * x_dot > 0)


def write_cartpole_expert(path: Path, episodes: int = 4, seed: int = 0) -> Path:
    """Roll the controller out in the real CartPole-v1 and write an expert file."""
    env = gym.make("CartPole-v1")
    episodes = [run_episode(env, cartpole_controller, seed + k) for k in range(episodes)]
    env.close()
    return write_expert_data(path, np.concatenate([e.observations for e in episodes]),
                             np.concatenate([e.actions for e in episodes]), [len(e.rewards) for e in episodes],
                             "CartPole-v1", rewards=np.concatenate([e.rewards for e in episodes]),
                             episode_terminated=[e.terminated for e in episodes])


def small_config(**overrides) -> Config:
    """A fast CartPole config: 2 envs, 512 steps per iteration, checkpoints every 2 iterations."""
    values = dict(algo="trpo", env_id="CartPole-v1", seed=3, num_envs=2, steps_per_iteration=512,
                  total_env_steps=512 * 4, gamma=0.99, gae_lambda=0.95, value_epochs=2, value_minibatch=128,
                  checkpoint_every=2, policy_hidden=(32, 32), value_hidden=(32, 32),
                  discriminator_hidden=(32, 32))
    values.update(overrides)
    return Config(**values)


class CartPoleNaNReward(CartPoleEnv):
    """CartPole whose reward turns NaN after ``nan_after`` steps of this instance (a diverging reward)."""

    def __init__(self, nan_after: int = 300, **kwargs):
        super().__init__(**kwargs)
        self.nan_after = nan_after
        self.steps_taken = 0

    def step(self, action):
        obs, reward, terminated, truncated, info = super().step(action)
        self.steps_taken += 1
        return obs, float("nan") if self.steps_taken > self.nan_after else reward, terminated, truncated, info


if "CartPoleNaNReward-v0" not in gym.registry:
    gym.register("CartPoleNaNReward-v0", entry_point=CartPoleNaNReward, max_episode_steps=500)


class Corridor(ParallelEnv):
    """A small multi-agent env for the core's multi-agent sampler: agent ``i`` of ``n_agents`` enters at
    step ``i`` (staggered), walks a corridor for ``3 + i`` steps (position += action, 1-D action in
    [-1, 1]) and then leaves: odd agents ``terminated`` (they fall off its end), even ones ``truncated``.
    Reward ``1 - (action - target)^2``; observation ``(position, agent index, steps left)``. The episode
    ends when every agent has left. Reachable as ``core_fixtures:Corridor-v0`` (:func:`register_parallel_env`)."""

    metadata = {"name": "Corridor-v0"}

    def __init__(self, n_agents: int = 4, target: float = 0.5):
        self.n_agents, self.target = int(n_agents), float(target)
        self.possible_agents = [f"a{i}" for i in range(self.n_agents)]
        self._obs_space = gym.spaces.Box(-np.inf, np.inf, (3,), np.float32)
        self._act_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.agents: list[str] = []

    def observation_space(self, agent):
        return self._obs_space

    def action_space(self, agent):
        return self._act_space

    def _obs(self, i: int) -> np.ndarray:
        return np.array([self.pos[i], i, self.left[i]], np.float32)

    def reset(self, seed=None, options=None):
        self.rng = np.random.default_rng(seed)
        if options and "n_agents" in options:  # how a curriculum changes the env between episodes
            self.n_agents = int(options["n_agents"])
        self.k = 0
        self.pos = self.rng.normal(0.0, 1.0, self.n_agents)
        self.left = np.array([3 + i for i in range(self.n_agents)])
        self.agents = ["a0"]
        return {"a0": self._obs(0)}, {"a0": {"step": 0}}

    def step(self, actions):
        assert set(actions) == set(self.agents), (sorted(actions), self.agents)
        self.k += 1
        obs, rew, term, trunc, infos = {}, {}, {}, {}, {}
        for name in self.agents:
            i = int(name[1:])
            a = float(np.asarray(actions[name]).reshape(-1)[0])
            self.pos[i] += a
            self.left[i] -= 1
            obs[name], rew[name] = self._obs(i), 1.0 - (a - self.target) ** 2
            done = self.left[i] == 0
            term[name], trunc[name] = done and i % 2 == 1, done and i % 2 == 0
            infos[name] = {"step": self.k, "agent": i}
        still = [n for n in self.agents if not (term[n] or trunc[n])]
        new = [f"a{self.k}"] if self.k < self.n_agents else []
        for name in new:
            i = int(name[1:])
            obs[name], rew[name], term[name], trunc[name] = self._obs(i), 0.0, False, False
            infos[name] = {"step": self.k, "agent": i}
        self.agents = still + new
        return obs, rew, term, trunc, infos


register_parallel_env("Corridor-v0", "core_fixtures:Corridor")
