"""Training on I-80 with the core's trainer: parallel SUMO processes, ego drawn among the
training vehicles only, throughput, time shares and position errors from callbacks, start from BC,
resumable."""

import json

import numpy as np
import pandas as pd
import pytest
import torch

from ngsim_gail.core.callbacks import Callback
from ngsim_gail.core.config import ConfigError
from ngsim_gail.core.rollout import make_env_fn
from ngsim_gail.envs import FEATURE_INDEX
from ngsim_gail.ngsim.baselines import BCConfig, load_env_policy, train_bc
from ngsim_gail.ngsim.data import ENV_ID, NgsimInputError, eligible_vehicles, load_trajectories, log_range_inputs
from ngsim_gail.ngsim.extract import extract_experts
from ngsim_gail.ngsim.train import PositionErrors, Timing, ngsim_config, train


@pytest.fixture(scope="module")
def setup(study_parquet, tmp_path_factory):
    traj = load_trajectories(study_parquet)
    ids = eligible_vehicles(traj, 50)[:4].tolist()
    tmp = tmp_path_factory.mktemp("train")
    extract_experts(traj, ids, tmp / "experts.npz", horizon=50, progress=False)
    train_bc(tmp / "experts.npz", tmp / "bc.pt", BCConfig(hidden=(32, 32), epochs=3), progress=False)
    return study_parquet, ids, tmp


def test_ego_is_drawn_among_the_given_vehicles_only(setup, tmp_path):
    path, ids, tmp = setup
    cfg = ngsim_config("gail", path, ids[:2], horizon=50)
    assert cfg.env_id == ENV_ID == "ngsim_gail.envs:NgsimI80-v0" and cfg.env_kwargs["ego_ids"] == ids[:2]
    env = make_env_fn(cfg.env_id, cfg.env_kwargs)()  # as the trainer's workers make it
    try:
        seen = {env.reset(seed=s)[1]["ego_id"] for s in range(6)}
        assert seen <= set(ids[:2]) and len(seen) == 2
        assert env.reset(seed=0)[1]["ego_id"] == env.reset(seed=0)[1]["ego_id"]
    finally:
        env.close()
    bad = ngsim_config("gail", path, [10**7], horizon=50)
    with pytest.raises(NgsimInputError, match="absent"):
        train(bad, tmp_path / "run", tmp / "experts.npz", log=lambda s: None)
    assert not (tmp_path / "run").exists()


class CheckAgainstWorkers(Callback):
    """Compares the callbacks' figures with what the workers hold and with the old formula."""

    def __init__(self, timing: Timing, errors: PositionErrors):
        self.timing, self.errors = timing, errors
        self.env_times: list[tuple[float, float]] = []
        self.episodes: list[tuple[list, list]] = []
        self._running: list[list[float]] = []

    def on_iteration(self, trainer, rollout, row):
        # the env time the Timing callback read from the infos is each worker's own total
        self.env_times.append((self.timing.env_time_s, float(np.mean(trainer.envs.get_attr("env_time_s")))))
        if rollout.fresh_start:
            self._running = [[] for _ in range(trainer.cfg.num_envs)]
        expected = []
        for info in rollout.infos:  # the old per-step formula on the raw infos
            for i, running in enumerate(self._running):
                ended = "final_info" in info and info["_final_info"][i]
                own = {k: info["final_info"][k][i] for k in info["final_info"]} if ended else \
                    {k: info[k][i] for k in info if not k.startswith("_") and k != "final_info"}
                running.append(np.hypot(own["ego_x_m"] - own["recorded_x_m"], own["ego_y_m"] - own["recorded_y_m"]))
                if ended:
                    expected.append((float(np.mean(running)), len(running)))
                    running.clear()
        self.episodes.append((expected, list(self.errors.episodes)))
        assert [n for _, n in self.errors.episodes] == rollout.episode_lengths  # the sampler's own count


def test_wgail_gp_trains_in_parallel_sumo_processes_and_logs_throughput(setup, capsys):
    path, ids, tmp = setup
    lines = []
    cfg = ngsim_config("wgail-gp", path, ids, seed=0, steps=600, num_envs=2, horizon=50,
                       overrides={"steps_per_iteration": 200, "policy_hidden": [32, 32], "value_hidden": [32, 32],
                                  "discriminator_hidden": [32, 32], "disc_steps": 2, "checkpoint_every": 2,
                                  "policy_warmup_iterations": 1}, init_policy=tmp / "bc.pt")
    timing, errors = Timing(), PositionErrors()
    check = CheckAgainstWorkers(timing, errors)
    trainer = train(cfg, tmp / "run", tmp / "experts.npz", log=lines.append, callbacks=[timing, errors, check])
    assert trainer.env_steps == 600 and trainer.cfg.vector_env == "async"
    assert len(check.env_times) == 3 and all(0 < a == b for a, b in check.env_times)
    assert check.env_times[0][0] < check.env_times[-1][0]
    finished = [e for expected, _ in check.episodes for e in expected]
    assert len(finished) >= 6  # 50-step episodes, 100 steps per env and iteration
    for expected, got in check.episodes:
        assert [n for _, n in got] == [n for _, n in expected]
        np.testing.assert_allclose([e for e, _ in got], [e for e, _ in expected], rtol=1e-12)
    assert [r["episodes"] for r in errors.rows] == [len(e) for e, _ in check.episodes]
    assert all(r["position_error_m"] >= 0 for r in errors.rows if r["episodes"])
    iteration_lines = [ln for ln in lines if ln.startswith("iter")]
    assert len(iteration_lines) == 3
    assert all("env steps/s" in ln and "SUMO+features" in ln and "learning" in ln for ln in iteration_lines)
    timing = pd.read_csv(tmp / "run" / "timing.csv")
    assert (timing["env_steps_per_s"] > 0).all() and timing["env_share"].between(0, 1).all()
    assert (timing["env_share"] <= timing["sampling_share"] + 0.05).all()  # the envs run inside sampling
    assert np.allclose(timing["sampling_share"] + timing["learning_share"], 1.0)
    policy = load_env_policy(trainer.ckpt_path)
    assert policy.obs_dim == 52 and policy.hidden == (32, 32)
    bc = load_env_policy(tmp / "bc.pt")  # started from BC: its observation statistics stay fixed
    assert trainer.cfg.init_policy == str((tmp / "bc.pt").resolve()) and not trainer.cfg.update_obs_stats
    assert trainer.cfg.init_std_floor == (0.0, 0.03) and trainer.cfg.policy_warmup_iterations == 1
    # the widened turn-rate σ
    assert float(policy.log_std.detach().exp()[1]) > 0.025 > float(bc.log_std.detach().exp()[1])
    assert torch.equal(policy.obs_rms.mean, bc.obs_rms.mean) and torch.equal(policy.obs_rms.var, bc.obs_rms.var)
    assert not torch.equal(policy.mean_net[0].weight, bc.mean_net[0].weight)  # ...while the weights moved
    # resume: two more iterations continue the same run
    more = cfg.replace(total_env_steps=800)
    with pytest.raises(Exception, match="--resume"):
        train(more, tmp / "run", tmp / "experts.npz", log=lines.append)
    resumed = train(more, tmp / "run", tmp / "experts.npz", resume=True, log=lines.append)  # a larger budget
    assert resumed.env_steps == 800 and any("budget 600 -> 800 env steps" in line for line in lines)
    assert json.loads((tmp / "run" / "config.json").read_text())["total_env_steps"] == 800
    with pytest.raises(Exception, match="differs in gamma"):
        train(more.replace(gamma=0.5), tmp / "run", tmp / "experts.npz", resume=True, log=lines.append)


def test_bc_start_of_another_shape_and_expert_of_other_features_are_refused(setup, tmp_path):
    path, ids, tmp = setup
    cfg = ngsim_config("gail", path, ids, steps=200, num_envs=1, horizon=50,
                       overrides={"steps_per_iteration": 100, "policy_hidden": [16]}, init_policy=tmp / "bc.pt")
    with pytest.raises(ConfigError, match="same kind, sizes and hidden layers"):
        train(cfg, tmp_path / "run", tmp / "experts.npz", log=lambda s: None)
    assert not (tmp_path / "run").exists()  # refused before anything was written
    bad = ngsim_config("gail", path, ids, steps=200, num_envs=1, horizon=50).replace(
        env_kwargs={**cfg.env_kwargs, "n_beams": 10})
    with pytest.raises(NgsimInputError, match="does not match the env's features"):
        train(bad, tmp_path / "run2", tmp / "experts.npz", log=lambda s: None)


def test_log_ranges_reach_bc_the_policy_and_the_critic_and_a_mismatched_bc_start_is_refused(setup, tmp_path):
    path, ids, tmp = setup
    ranges = FEATURE_INDEX["beam_range"]
    assert log_range_inputs() == (*range(ranges.start, ranges.stop), FEATURE_INDEX["lane_end_m"].start)
    train_bc(tmp / "experts.npz", tmp_path / "bc-log.pt", BCConfig(hidden=(32, 32), epochs=3, log_ranges=True),
             progress=False)
    bc = load_env_policy(tmp_path / "bc-log.pt")  # the checkpoint keeps its inputs
    assert bc.spec()["log_inputs"] == list(log_range_inputs()) and "log_inputs" not in load_env_policy(
        tmp / "bc.pt").spec()
    expert = np.load(tmp / "experts.npz", allow_pickle=False)["observations"]
    logged = expert.astype(np.float64)
    logs = list(log_range_inputs())
    logged[:, logs] = np.log(np.maximum(logged[:, logs], 0.1))
    np.testing.assert_allclose(bc.obs_rms.mean.numpy(), logged.mean(0), rtol=1e-6, atol=1e-9)  # statistics of logs
    z = bc.normalize(torch.as_tensor(expert[:5]))
    np.testing.assert_allclose(z.numpy(), ((logged[:5] - bc.obs_rms.mean.numpy()) /
                                           np.sqrt(bc.obs_rms.var.numpy() + 1e-8)).clip(-10, 10), atol=1e-4)
    small = {"steps_per_iteration": 100, "policy_hidden": [32, 32], "value_hidden": [32, 32],
             "discriminator_hidden": [32, 32], "disc_steps": 2, "policy_warmup_iterations": 0}
    cfg = ngsim_config("wgail-gp", path, ids, steps=100, num_envs=1, horizon=50, overrides=small,
                       init_policy=tmp_path / "bc-log.pt", log_ranges=True)
    assert cfg.log_inputs == log_range_inputs()
    trainer = train(cfg, tmp_path / "run", tmp / "experts.npz", log=lambda s: None)
    assert load_env_policy(trainer.ckpt_path).spec()["log_inputs"] == list(log_range_inputs())
    x = torch.zeros(1, trainer.disc.input_mean.numel())
    x[0, ranges.start] = 3.0  # the critic standardises log(3 m), not 3 m
    z = trainer.disc.standardize(x)[0, ranges.start]
    mean, std = float(trainer.disc.input_mean[ranges.start]), float(trainer.disc.input_std[ranges.start])
    expected = (np.log(3.0) - mean) / std
    assert float(z) == pytest.approx(max(min(expected, 10.0), -10.0), rel=1e-5)
    for start, flag in ((tmp / "bc.pt", True), (tmp_path / "bc-log.pt", False)):  # BC and the run must agree
        bad = ngsim_config("wgail-gp", path, ids, steps=100, num_envs=1, horizon=50, overrides=small,
                           init_policy=start, log_ranges=flag)
        with pytest.raises(ConfigError, match="log of observation entries .* --log-ranges"):
            train(bad, tmp_path / f"bad-{flag}", tmp / "experts.npz", log=lambda s: None)
        assert not (tmp_path / f"bad-{flag}").exists()


def test_a_run_with_the_safety_bound_records_it_and_its_envs_apply_it(setup, tmp_path):
    from ngsim_gail.envs.safety import GippsBound
    from ngsim_gail.ngsim.baselines import trained_safety

    path, ids, tmp = setup
    small = {"steps_per_iteration": 100, "policy_hidden": [32, 32], "value_hidden": [32, 32],
             "discriminator_hidden": [32, 32], "disc_steps": 2, "policy_warmup_iterations": 0}
    cfg = ngsim_config("wgail-gp", path, ids, steps=100, num_envs=1, horizon=50, overrides=small,
                       init_policy=tmp / "bc.pt", safety="gipps")
    assert cfg.env_kwargs["safety"] == "gipps"
    assert "safety" not in ngsim_config("wgail-gp", path, ids, steps=100).env_kwargs  # older configs unchanged
    env = make_env_fn(cfg.env_id, cfg.env_kwargs)()
    assert isinstance(env.unwrapped.safety, GippsBound)
    env.close()
    trainer = train(cfg, tmp_path / "run", tmp / "experts.npz", log=lambda s: None)
    assert trained_safety(trainer.ckpt_path) == "gipps" and trained_safety(tmp / "bc.pt") is None
    with pytest.raises(NgsimInputError, match="--safety must be one of"):
        ngsim_config("wgail-gp", path, ids, safety="idm")
