"""Expert trajectories from a trained policy checkpoint (``ngsim-gail expert sample``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from ngsim_gail.base.outputs import refuse_existing
from ngsim_gail.core.checkpoint import CheckpointError, load_checkpoint
from ngsim_gail.core.expert_data import ExpertData, load_expert_data, write_expert_data
from ngsim_gail.core.policies import Actor, load_policy
from ngsim_gail.core.rollout import env_name, make_env_fn, resolve_env_id, run_episode


def sample_expert(checkpoint: str | Path, trajectories: int, out: str | Path, seed: int = 12345,
                  deterministic: bool = True, force: bool = False, env_id: str | None = None) -> ExpertData:
    """Roll out the checkpoint's policy for ``trajectories`` episodes and write them as an expert file.

    Torch runs with the checkpoint's ``torch_threads`` (1 by default) while sampling, as in training:
    one observation a step, where more threads only contend on a shared machine; the previous setting
    is restored afterwards.
    """
    out = Path(out)
    refuse_existing([out], force)
    ckpt = load_checkpoint(checkpoint)
    env_id = env_id or ckpt["config"]["env_id"]
    resolve_env_id(env_id)
    if env_name(env_id) != env_name(ckpt["config"]["env_id"]):  # another version of the same env is fine
        raise CheckpointError(f"{checkpoint}: the policy is an expert for {ckpt['config']['env_id']!r}, "
                              f"not {env_id!r}")
    env_kwargs = ckpt["config"].get("env_kwargs", {}) if env_id == ckpt["config"]["env_id"] else {}
    policy = load_policy(checkpoint)
    env = make_env_fn(env_id, env_kwargs)()
    if int(np.prod(env.observation_space.shape)) != policy.obs_dim:
        env.close()
        raise CheckpointError(f"{checkpoint}: policy observes {policy.obs_dim} values, {env_id} gives "
                              f"{env.observation_space.shape}")
    act_dim = getattr(policy, "act_dim", None)
    if act_dim is not None and int(np.prod(env.action_space.shape)) != act_dim:
        env.close()
        raise CheckpointError(f"{checkpoint}: policy acts with {act_dim} values, {env_id} takes "
                              f"{env.action_space.shape}")
    act = Actor(policy, deterministic)
    threads = torch.get_num_threads()
    torch.set_num_threads(int(ckpt["config"].get("torch_threads", 1)))
    try:
        episodes = [run_episode(env, act, seed + k)
                    for k in tqdm(range(trajectories), desc=f"expert {env_id}", unit="traj")]
    finally:
        torch.set_num_threads(threads)
        env.close()
    write_expert_data(out, np.concatenate([e.observations for e in episodes]),
                      np.concatenate([e.actions for e in episodes]), [len(e.rewards) for e in episodes],
                      env_id, rewards=np.concatenate([e.rewards for e in episodes]),
                      episode_terminated=[e.terminated for e in episodes], force=force)
    return load_expert_data(out)
