"""Training on I-80 with the core's trainer: parallel SUMO processes, ego drawn among the
training vehicles only, throughput and time shares logged, start from BC, resumable."""

import numpy as np
import pandas as pd
import pytest
import torch

from ngsim_gail.core.config import ConfigError
from ngsim_gail.ngsim.baselines import BCConfig, load_env_policy, train_bc
from ngsim_gail.ngsim.data import NgsimInputError, eligible_vehicles, load_trajectories
from ngsim_gail.ngsim.egoenv import make_env
from ngsim_gail.ngsim.extract import extract_experts
from ngsim_gail.ngsim.train import ngsim_config, train


@pytest.fixture(scope="module")
def setup(study_parquet, tmp_path_factory):
    traj = load_trajectories(study_parquet)
    ids = eligible_vehicles(traj, 50)[:4].tolist()
    tmp = tmp_path_factory.mktemp("train")
    extract_experts(traj, ids, tmp / "experts.npz", horizon=50, progress=False)
    train_bc(tmp / "experts.npz", tmp / "bc.pt", BCConfig(hidden=(32, 32), epochs=3), progress=False)
    return study_parquet, ids, tmp


def test_ego_is_drawn_among_the_given_vehicles_only(setup):
    path, ids, _ = setup
    env = make_env(path, ego_ids=ids[:2], horizon=50)
    try:
        seen = {env.reset(seed=s)[1]["ego_id"] for s in range(6)}
        assert seen <= set(ids[:2]) and len(seen) == 2
        assert env.reset(seed=0)[1]["ego_id"] == env.reset(seed=0)[1]["ego_id"]
    finally:
        env.close()
    with pytest.raises(NgsimInputError, match="absent"):
        make_env(path, ego_ids=[10**7], horizon=50)


def test_wgail_gp_trains_in_parallel_sumo_processes_and_logs_throughput(setup, capsys):
    path, ids, tmp = setup
    lines = []
    cfg = ngsim_config("wgail-gp", path, ids, seed=0, steps=400, num_envs=2, horizon=50,
                       overrides=["steps_per_iteration=200", "policy_hidden=[32,32]", "value_hidden=[32,32]",
                                  "discriminator_hidden=[32,32]", "disc_steps=2", "checkpoint_every=1",
                                  "policy_warmup_iterations=1"], init_policy=tmp / "bc.pt")
    trainer = train(cfg, tmp / "run", tmp / "experts.npz", log=lines.append)
    assert trainer.env_steps == 400 and trainer.cfg.vector_env == "async"
    iteration_lines = [ln for ln in lines if ln.startswith("iter")]
    assert len(iteration_lines) == 2 and all("env steps/s" in ln and "SUMO+features" in ln and "learning" in ln for ln in iteration_lines)
    timing = pd.read_csv(tmp / "run" / "timing.csv")
    assert (timing["env_steps_per_s"] > 0).all() and timing["env_share"].between(0, 1).all()
    assert (timing["env_share"] <= timing["sampling_share"] + 0.05).all()  # the envs run inside sampling
    assert np.allclose(timing["sampling_share"] + timing["learning_share"], 1.0)
    policy = load_env_policy(trainer.ckpt_path)
    assert policy.obs_dim == 51 and policy.hidden == (32, 32)
    bc = load_env_policy(tmp / "bc.pt")  # started from BC: its observation statistics stay fixed
    assert trainer.cfg.init_policy == str((tmp / "bc.pt").resolve()) and not trainer.cfg.update_obs_stats
    assert trainer.cfg.init_std_floor == (0.0, 0.03) and trainer.cfg.policy_warmup_iterations == 1
    assert float(policy.log_std.detach().exp()[1]) > 0.025 > float(bc.log_std.detach().exp()[1])  # the widened turn-rate σ
    assert torch.equal(policy.obs_rms.mean, bc.obs_rms.mean) and torch.equal(policy.obs_rms.var, bc.obs_rms.var)
    assert not torch.equal(policy.mean_net[0].weight, bc.mean_net[0].weight)  # ...while the weights moved
    # resume: two more iterations continue the same run
    more = cfg.replace(total_env_steps=800)
    with pytest.raises(Exception, match="--resume"):
        train(more, tmp / "run", tmp / "experts.npz", log=lines.append)
    with pytest.raises(Exception, match="differs in total_env_steps"):
        train(more, tmp / "run", tmp / "experts.npz", resume=True, log=lines.append)


def test_bc_start_of_another_shape_and_expert_of_other_features_are_refused(setup, tmp_path):
    path, ids, tmp = setup
    cfg = ngsim_config("gail", path, ids, steps=200, num_envs=1, horizon=50,
                       overrides=["steps_per_iteration=100", "policy_hidden=[16]"], init_policy=tmp / "bc.pt")
    with pytest.raises(ConfigError, match="same kind, sizes and hidden layers"):
        train(cfg, tmp_path / "run", tmp / "experts.npz", log=lambda s: None)
    assert not (tmp_path / "run").exists()  # refused before anything was written
    bad = ngsim_config("gail", path, ids, steps=200, num_envs=1, horizon=50).replace(
        env_kwargs={**cfg.env_kwargs, "n_beams": 10})
    with pytest.raises(NgsimInputError, match="does not match the env's features"):
        train(bad, tmp_path / "run2", tmp / "experts.npz", log=lambda s: None)
