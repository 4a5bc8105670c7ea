"""Expert trajectories from a trained policy checkpoint (``ngsim-gail expert sample``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm import tqdm

from ngsim_gail.core.checkpoint import load_checkpoint
from ngsim_gail.core.expert_data import ExpertData, load_expert_data, write_expert_data
from ngsim_gail.core.policies import load_policy
from ngsim_gail.core.rollout import _make_one, resolve_env_id


def sample_expert(checkpoint: str | Path, trajectories: int, out: str | Path, seed: int = 12345,
                  deterministic: bool = True, force: bool = False, env_id: str | None = None) -> ExpertData:
    """Roll out the checkpoint's policy for ``trajectories`` episodes and write them as an expert file."""
    out = Path(out)
    if out.exists() and not force:
        raise FileExistsError(f"{out} exists (pass --force to overwrite)")
    ckpt = load_checkpoint(checkpoint)
    env_id = env_id or ckpt["config"]["env_id"]
    resolve_env_id(env_id)
    env_kwargs = ckpt["config"].get("env_kwargs", {}) if env_id == ckpt["config"]["env_id"] else {}
    policy = load_policy(checkpoint)
    env = _make_one(env_id, env_kwargs)()
    if int(np.prod(env.observation_space.shape)) != policy.obs_dim:
        raise ValueError(f"{checkpoint}: policy observes {policy.obs_dim} values, {env_id} gives "
                         f"{env.observation_space.shape}")
    obs_list, act_list, rew_list, lengths, terminated = [], [], [], [], []
    try:
        for k in tqdm(range(trajectories), desc=f"expert {env_id}", unit="traj"):
            obs, _ = env.reset(seed=seed + k)
            done, n = False, 0
            while not done:
                action = policy.act(np.asarray(obs, np.float32).reshape(-1), deterministic=deterministic)
                next_obs, r, term, trunc, _ = env.step(action)
                obs_list.append(np.asarray(obs, np.float32))
                act_list.append(np.asarray(action))
                rew_list.append(float(r))
                obs, done, n = next_obs, term or trunc, n + 1
            lengths.append(n)
            terminated.append(bool(term))
    finally:
        env.close()
    write_expert_data(out, np.stack(obs_list), np.stack(act_list), np.asarray(lengths), env_id,
                      rewards=np.asarray(rew_list), episode_terminated=np.asarray(terminated), force=force)
    return load_expert_data(out)
