"""Reward augmentation (RAIL) in the core: each step's reward loses ``weight * info[key]`` of that
step's own info; weights are checked; an info key the env never reports is refused."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
import torch

from ngsim_gail.cli import main
from ngsim_gail.core.config import Config, ConfigError
from ngsim_gail.core.policies import make_policy
from ngsim_gail.core.rollout import Sampler
from ngsim_gail.core.trainer import augmented_rewards


class Lean(gym.Wrapper):
    """CartPole with ``info["lean"]`` = |pole angle| / 0.21 rad (0 upright, 1 where the episode ends)."""

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, {**info, "lean": abs(float(obs[2])) / 0.2095}


def test_penalties_use_each_steps_own_info_across_episode_ends():
    envs = gym.vector.SyncVectorEnv([lambda: Lean(gym.make("CartPole-v1"))] * 2,
                                    autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
    sampler = Sampler(envs)
    sampler.reset(0)
    torch.manual_seed(0)
    policy = make_policy(envs.single_observation_space, envs.single_action_space, (8,), 0.0, 10.0)
    ro = sampler.collect(policy, 120)            # random-ish policy: several episodes end in the batch
    assert ro.done.sum() >= 2
    rewards = np.random.default_rng(0).normal(size=ro.env_rewards.shape)
    out = augmented_rewards(rewards, ro, {"lean": 2.5})
    # the lean of the state each action led to: the next observation of the same episode
    lean = np.abs(ro.next_obs[..., 2]) / 0.2095
    np.testing.assert_allclose(out, rewards - 2.5 * lean, rtol=0, atol=1e-5)
    np.testing.assert_array_equal(augmented_rewards(rewards, ro, {"lean": 0.0}), rewards)
    with pytest.raises(ConfigError, match="hold no 'collision'"):
        augmented_rewards(rewards, ro, {"collision": 1.0})
    envs.close()


@pytest.mark.parametrize("bad", [{"collision": -1.0}, {"collision": math.inf}, {"collision": math.nan},
                                 {"collision": True}, {"collision": "1"}, ["collision"]])
def test_penalty_weights_must_be_finite_and_non_negative(bad):
    with pytest.raises(ConfigError, match="reward_penalties"):
        Config(reward_penalties=bad)


def test_the_cli_refuses_a_negative_weight_with_exit_2(tmp_path, capsys):
    assert main(["expert", "train", "--env", "CartPole-v1", "--steps", "512", "--out", str(tmp_path / "r"),
                 "--set", 'reward_penalties={"lean": -1}']) == 2
    assert "must be a finite number >= 0" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()
