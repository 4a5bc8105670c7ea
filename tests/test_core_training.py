"""End-to-end training on real CartPole: learning beyond random, exact resume after a kill, bad input."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch
from core_fixtures import small_config, write_cartpole_expert

from ngsim_gail.base.errors import OutputExistsError
from ngsim_gail.core.callbacks import Callback
from ngsim_gail.core.checkpoint import CheckpointError, load_checkpoint
from ngsim_gail.core.config import Config, ConfigError
from ngsim_gail.core.expert_data import ExpertDataError, load_expert_data, write_expert_data
from ngsim_gail.core.policies import load_policy
from ngsim_gail.core.rollout import EnvIdError
from ngsim_gail.core.trainer import METRICS_COLUMNS, RunDirError, Trainer, TrainingDiverged

REPO = Path(__file__).resolve().parents[1]


def quiet(_msg: str) -> None:
    pass


def test_trpo_on_cartpole_improves_true_return_well_beyond_random(tmp_path):
    cfg = small_config(steps_per_iteration=1024, total_env_steps=1024 * 14, num_envs=4, seed=1,
                       value_epochs=5, max_kl=0.02, checkpoint_every=100)
    Trainer(cfg, tmp_path / "run", log=quiet).train()
    metrics = pd.read_csv(tmp_path / "run" / "metrics.csv")
    reference = load_checkpoint(tmp_path / "run" / "checkpoint.pt")["reference"]
    assert list(metrics.columns) == list(METRICS_COLUMNS)
    assert reference["random_return"] < 30
    assert metrics["true_return"].iloc[-1] > 4 * reference["random_return"]
    assert metrics["kl"].max() <= 0.02


def test_gail_on_cartpole_imitates_a_controller_beyond_random(tmp_path):
    expert = write_cartpole_expert(tmp_path / "expert.npz", episodes=4)
    cfg = small_config(algo="gail", steps_per_iteration=1024, total_env_steps=1024 * 14, num_envs=4,
                       seed=2, value_epochs=5, max_kl=0.02, checkpoint_every=100, expert_trajectories=4)
    Trainer(cfg, tmp_path / "run", expert=expert, log=quiet).train()
    metrics = pd.read_csv(tmp_path / "run" / "metrics.csv")
    random_return = load_checkpoint(tmp_path / "run" / "checkpoint.pt")["reference"]["random_return"]
    assert metrics["true_return"].iloc[-1] > 4 * random_return
    assert metrics["disc_loss"].notna().all()
    # The saved policy is usable on its own through the public loader.
    policy = load_policy(tmp_path / "run" / "checkpoint.pt")
    action = policy.act(np.zeros(4, np.float32), deterministic=True)
    assert action.shape == () and action in (0, 1)


def test_wgail_gp_on_cartpole_imitates_beyond_random_and_penalises_falling(tmp_path):
    expert = write_cartpole_expert(tmp_path / "expert.npz", episodes=4)
    cfg = Config.from_preset("thesis-wgail-gp", env_id="CartPole-v1", steps_per_iteration=1024,
                             total_env_steps=1024 * 20, num_envs=4, seed=2, gamma=0.99, gae_lambda=0.95,
                             value_epochs=5, max_kl=0.02, checkpoint_every=100, expert_trajectories=4,
                             policy_hidden=(32, 32), value_hidden=(32, 32), discriminator_hidden=(32, 32))
    assert cfg.use_absorbing
    Trainer(cfg, tmp_path / "run", expert=expert, log=quiet).train()
    metrics = pd.read_csv(tmp_path / "run" / "metrics.csv")
    random_return = load_checkpoint(tmp_path / "run" / "checkpoint.pt")["reference"]["random_return"]
    assert metrics["true_return"].iloc[-1] > 4 * random_return
    assert metrics["wasserstein"].iloc[-5:].min() > 0
    # The expert never drops the pole: the learned absorbing state is worth less than an average step.
    assert metrics["reward_absorbing"].dropna().iloc[-10:].mean() < -0.3


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "ngsim_gail.cli.core", *args]


@pytest.mark.parametrize("algo", ["wgail-gp"])
def test_killed_run_resumed_ends_exactly_like_an_uninterrupted_run(tmp_path, algo):
    expert = write_cartpole_expert(tmp_path / "expert.npz", episodes=3)
    common = ["train", "--algo", algo, "--env", "CartPole-v1", "--expert", str(expert), "--seed", "5",
              "--steps", str(256 * 8), "--num-envs", "2", "--set", "steps_per_iteration=256",
              "--set", "checkpoint_every=2", "--set", "policy_hidden=[16,16]", "--set", "value_hidden=[16,16]",
              "--set", "discriminator_hidden=[16,16]", "--set", "value_epochs=2"]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    full, part = tmp_path / "full", tmp_path / "part"
    subprocess.run(_cli(*common, "--out", str(full)), check=True, env=env, capture_output=True)

    proc = subprocess.Popen(_cli(*common, "--out", str(part)), env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline:  # kill it once a mid-run checkpoint exists
        ckpt = part / "checkpoint.pt"
        if ckpt.exists():
            try:
                if 2 <= load_checkpoint(ckpt)["iteration"] < 8:
                    break
            except CheckpointError:
                pass
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    killed_at = load_checkpoint(part / "checkpoint.pt")["iteration"]
    assert killed_at < 8, "the run finished before it could be killed"

    subprocess.run(_cli(*common, "--out", str(part), "--resume"), check=True, env=env, capture_output=True)
    a, b = load_checkpoint(full / "checkpoint.pt"), load_checkpoint(part / "checkpoint.pt")
    assert a["iteration"] == b["iteration"] == 8
    for key in ("policy", "value", "discriminator"):
        for name in a[key]:
            torch.testing.assert_close(a[key][name], b[key][name], rtol=0, atol=0, msg=f"{key}.{name}")
    ma, mb = pd.read_csv(full / "metrics.csv"), pd.read_csv(part / "metrics.csv")
    cols = [c for c in METRICS_COLUMNS if c not in ("wall_time_s", "sampling_s", "learning_s")]
    pd.testing.assert_frame_equal(ma[cols], mb[cols])


def test_a_run_records_its_software_versions_and_a_resume_under_others_is_logged(tmp_path):
    import json

    run = tmp_path / "run"
    Trainer(small_config(total_env_steps=512 * 2), run, log=quiet).train()
    record = json.loads((run / "versions.json").read_text())
    assert record["started"]["packages"]["numpy"] == np.__version__ and record["resumed"] == []
    assert record["started"]["packages"]["torch"] == torch.__version__
    record["started"]["packages"]["numpy"] = "0.0.1"          # as if the run had started under another numpy
    (run / "versions.json").write_text(json.dumps(record))
    lines = []
    Trainer.resume(run, small_config(total_env_steps=512 * 3), log=lines.append).train()
    assert any(f"numpy 0.0.1 -> {np.__version__}" in line for line in lines)
    record = json.loads((run / "versions.json").read_text())
    assert [r["iteration"] for r in record["resumed"]] == [2]
    assert record["resumed"][0]["versions"]["packages"]["numpy"] == np.__version__


# ---------------------------------------------------------------------------------------------------
# Bad input: a clear error naming the problem, nothing lost.

def test_expert_file_of_another_env_is_refused(tmp_path):
    expert = write_cartpole_expert(tmp_path / "cartpole.npz", episodes=1)
    with pytest.raises(ExpertDataError, match=r"cartpole\.npz.*CartPole-v1.*Acrobot-v1"):
        Trainer(small_config(algo="gail", env_id="Acrobot-v1"), tmp_path / "run", expert=expert, log=quiet)


def test_expert_file_with_wrong_observation_shape_is_refused(tmp_path):
    bad = write_expert_data(tmp_path / "bad.npz", np.zeros((10, 5)), np.zeros(10, np.int64), [10],
                            "CartPole-v1")
    with pytest.raises(ExpertDataError, match=r"bad\.npz: observations have shape \(5,\).*\(4,\)"):
        Trainer(small_config(algo="gail"), tmp_path / "run", expert=bad, log=quiet)


def test_corrupt_or_foreign_expert_file_is_refused(tmp_path):
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip at all")
    with pytest.raises(ExpertDataError, match="junk.npz: cannot read"):
        load_expert_data(junk)
    np.savez(tmp_path / "other.npz", observations=np.zeros((3, 4)))
    with pytest.raises(ExpertDataError, match="missing field"):
        load_expert_data(tmp_path / "other.npz")
    with pytest.raises(ExpertDataError, match="sum to the 10 steps"):
        write_expert_data(tmp_path / "x.npz", np.zeros((10, 4)), np.zeros(10), [4, 4], "CartPole-v1")


def test_unknown_env_id_and_algo_are_refused(tmp_path):
    with pytest.raises(EnvIdError, match="unknown env id 'NoSuchEnv-v9'"):
        Trainer(small_config(env_id="NoSuchEnv-v9"), tmp_path / "run", log=quiet)
    with pytest.raises(ConfigError, match="unknown algo 'gial'"):
        small_config(algo="gial")
    with pytest.raises(ConfigError, match="unknown preset"):
        Config.from_preset("nope")


def test_corrupt_checkpoint_is_refused_by_resume_and_load_policy(tmp_path):
    run = tmp_path / "run"
    Trainer(small_config(total_env_steps=512), run, log=quiet).train()
    ckpt = run / "checkpoint.pt"
    data = ckpt.read_bytes()
    ckpt.write_bytes(data[: len(data) // 2])  # a torn write
    with pytest.raises(CheckpointError, match="checkpoint.pt: corrupt"):
        Trainer(small_config(total_env_steps=512), run, resume=True, log=quiet)
    with pytest.raises(CheckpointError, match="corrupt"):
        load_policy(ckpt)
    torch.save({"weights": torch.zeros(2)}, ckpt)
    with pytest.raises(CheckpointError, match="not an ngsim-gail checkpoint"):
        load_policy(ckpt)


def test_existing_run_is_not_overwritten_and_resume_needs_the_same_config(tmp_path):
    run = tmp_path / "run"
    Trainer(small_config(total_env_steps=512), run, log=quiet).train()
    before = (run / "metrics.csv").read_text()
    with pytest.raises(OutputExistsError, match="already holds a run"):
        Trainer(small_config(total_env_steps=512), run, log=quiet)
    with pytest.raises(RunDirError, match="differs in seed"):
        Trainer(small_config(total_env_steps=512, seed=99), run, resume=True, log=quiet)
    assert (run / "metrics.csv").read_text() == before


def test_nan_reward_stops_with_clear_message_and_keeps_last_good_checkpoint(tmp_path):
    run = tmp_path / "run"
    cfg = small_config(env_id="core_fixtures:CartPoleNaNReward-v0", steps_per_iteration=200, num_envs=2,
                       total_env_steps=200 * 6, checkpoint_every=1)
    # Each env gives NaN rewards from its 301st step on: iteration 4 (steps 301-400 per env).
    with pytest.raises(TrainingDiverged, match=r"iteration 4 .*NaN.*iteration 3\) is kept"):
        Trainer(cfg, run, log=quiet).train()
    ckpt = load_checkpoint(run / "checkpoint.pt")
    assert ckpt["iteration"] == 3
    assert all(torch.isfinite(t).all() for t in ckpt["policy"].values())
    assert len(pd.read_csv(run / "metrics.csv")) == 3


def test_async_vector_env_samples_exactly_what_sync_does():
    from ngsim_gail.core.policies import make_policy
    from ngsim_gail.core.rollout import Sampler, make_vector_env

    rollouts = []
    for kind in ("sync", "async"):
        envs = make_vector_env("Pendulum-v1", 2, kind)
        torch.manual_seed(0)  # same policy weights, same action noise
        policy = make_policy(envs.single_observation_space, envs.single_action_space, hidden=(8,))
        sampler = Sampler(envs)
        sampler.reset(7)
        rollouts.append(sampler.collect(policy, 250))  # Pendulum truncates at 200: crosses an episode end
        sampler.close()
    sync, async_ = rollouts
    np.testing.assert_array_equal(sync.obs, async_.obs)
    np.testing.assert_array_equal(sync.next_obs, async_.next_obs)
    assert sync.truncated[199].all() and not sync.terminated.any()
    assert not np.array_equal(sync.next_obs[199], sync.obs[200])  # final obs kept, not the reset one
    assert sync.episode_lengths == [200, 200]


def test_gaussian_policy_checkpoint_acts_on_numpy_within_bounds(tmp_path):
    Trainer(small_config(env_id="Pendulum-v1", total_env_steps=512), tmp_path / "run", log=quiet).train()
    policy = load_policy(tmp_path / "run" / "checkpoint.pt")
    one = policy.act(np.array([1.0, 0.0, 0.5], np.float32), deterministic=True)
    batch = policy.act(np.random.default_rng(0).normal(size=(5, 3)).astype(np.float32) * 100, deterministic=False)
    assert one.shape == (1,) and batch.shape == (5, 1)
    assert np.all(np.abs(batch) <= 2.0)  # Pendulum's torque bound
    assert policy.obs_rms.count.item() > 500  # the observation statistics travelled with the policy


def test_force_with_a_bad_expert_file_keeps_the_existing_run(tmp_path):
    expert = write_cartpole_expert(tmp_path / "cartpole.npz", episodes=1)
    run = tmp_path / "run"
    Trainer(small_config(algo="gail", total_env_steps=512), run, expert=expert, log=quiet).train()
    before = {p.name: p.read_bytes() for p in run.iterdir()}
    with pytest.raises(ExpertDataError):
        Trainer(small_config(algo="gail", env_id="Acrobot-v1"), run, expert=expert, force=True, log=quiet)
    assert {p.name: p.read_bytes() for p in run.iterdir()} == before


def test_run_starts_from_init_policy_and_can_keep_its_observation_statistics(tmp_path):
    Trainer(small_config(env_id="Pendulum-v1", total_env_steps=512), tmp_path / "first", log=quiet).train()
    start = load_policy(tmp_path / "first" / "checkpoint.pt")
    cfg = small_config(env_id="Pendulum-v1", total_env_steps=256, steps_per_iteration=256, seed=3,
                       init_policy=str(tmp_path / "first" / "checkpoint.pt"), update_obs_stats=False)
    trainer = Trainer(cfg, tmp_path / "second", log=quiet)
    for name, value in start.state_dict().items():  # weights and statistics copied before any step
        torch.testing.assert_close(trainer.policy.state_dict()[name], value, rtol=0, atol=0)
    trainer.train()
    after = load_policy(tmp_path / "second" / "checkpoint.pt")
    assert torch.equal(after.obs_rms.mean, start.obs_rms.mean) and after.obs_rms.count == start.obs_rms.count
    assert not torch.equal(after.mean_net[0].weight, start.mean_net[0].weight)
    # a floor on the starting σ (per action dimension) widens a too-narrow start, nothing else
    floored = Trainer(cfg.replace(init_std_floor=(3.0,)), tmp_path / "floored", log=quiet)
    assert torch.allclose(floored.policy.log_std.exp(), torch.tensor([3.0]))
    assert torch.equal(floored.policy.mean_net[0].weight, start.mean_net[0].weight)
    floored.sampler.close()
    with pytest.raises(ConfigError, match="has 2 value.s.; the policy has 1 Gaussian"):
        Trainer(cfg.replace(init_std_floor=(3.0, 1.0)), tmp_path / "floored2", log=quiet)
    with pytest.raises(ConfigError, match="needs an init_policy"):
        cfg.replace(init_policy=None, init_std_floor=(3.0,))
    # the default keeps updating them
    Trainer(cfg.replace(update_obs_stats=True), tmp_path / "third", log=quiet).train()
    assert load_policy(tmp_path / "third" / "checkpoint.pt").obs_rms.count > start.obs_rms.count
    row = pd.read_csv(tmp_path / "third" / "metrics.csv").iloc[-1]
    assert row["sampling_s"] > 0 and row["learning_s"] > 0
    assert row["sampling_s"] + row["learning_s"] <= row["wall_time_s"] + 1e-3


def test_final_std_pulls_sigma_down_late_in_the_run_and_ends_on_it(tmp_path):
    # Pendulum, 4 iterations of 256 steps, σ starting at e^0.5: from half the run on (iterations 3
    # and 4) each iteration moves log σ 1/(iterations left) of the way down, so 1/2 then all of it.
    cfg = small_config(env_id="Pendulum-v1", total_env_steps=1024, steps_per_iteration=256, init_log_std=0.5,
                       checkpoint_every=1)
    sigmas = {}

    class RecordSigma(Callback):
        def on_iteration(self, trainer, rollout, row):
            sigmas[trainer.run_dir.name].append(trainer.policy.log_std.exp().item())

    for name, final in (("free", None), ("zero", (0.0,)), ("lowered", (0.2,))):
        sigmas[name] = []
        Trainer(cfg.replace(final_std=final), tmp_path / name, log=quiet).train(callbacks=[RecordSigma()])
    assert sigmas["zero"] == sigmas["free"]  # 0 leaves that dimension to TRPO
    assert sigmas["lowered"][:2] == sigmas["free"][:2]  # nothing before final_std_from (half the run)
    assert sigmas["lowered"][2] < sigmas["free"][2] and sigmas["lowered"][2] > 0.2
    assert sigmas["lowered"][3] == pytest.approx(0.2, rel=1e-6)
    assert load_policy(tmp_path / "lowered" / "checkpoint.pt").log_std.exp().item() == pytest.approx(0.2, rel=1e-6)
    with pytest.raises(ConfigError, match="has 2 value.s.; the policy has 1 Gaussian"):
        Trainer(cfg.replace(final_std=(0.2, 0.1)), tmp_path / "two", log=quiet)
    for bad in ((-0.1,), (float("nan"),), ()):
        with pytest.raises(ConfigError, match="final_std must be"):
            cfg.replace(final_std=bad)
    with pytest.raises(ConfigError, match="final_std_from"):
        cfg.replace(final_std=(0.2,), final_std_from=1.0)


def test_init_policy_of_another_shape_is_refused_before_anything_is_written(tmp_path):
    Trainer(small_config(env_id="Pendulum-v1", total_env_steps=512), tmp_path / "first", log=quiet).train()
    cfg = small_config(env_id="Pendulum-v1", policy_hidden=(8,), init_policy=str(tmp_path / "first" / "checkpoint.pt"))
    with pytest.raises(ConfigError, match="same kind, sizes and hidden layers"):
        Trainer(cfg, tmp_path / "second", log=quiet)
    assert not (tmp_path / "second").exists()
    with pytest.raises(CheckpointError):
        Trainer(cfg.replace(init_policy=str(tmp_path / "missing.pt")), tmp_path / "second", log=quiet)


def test_policy_warmup_holds_the_policy_while_value_and_discriminator_learn(tmp_path):
    expert = write_cartpole_expert(tmp_path / "expert.npz", episodes=2)
    cfg = small_config(algo="gail", total_env_steps=512 * 3, policy_warmup_iterations=2, checkpoint_every=1)
    trainer = Trainer(cfg, tmp_path / "run", expert=expert, log=quiet)
    net = trainer.policy.logits_net  # CartPole: the softmax policy
    policy0 = {k: v.clone() for k, v in net.state_dict().items()}
    value0 = {k: v.clone() for k, v in trainer.value.state_dict().items()}
    disc0 = {k: v.clone() for k, v in trainer.disc.state_dict().items()}
    for _ in range(2):
        row = trainer.iterate()
        assert row["kl"] == 0 and row["line_search_steps"] == 0
    assert all(torch.equal(net.state_dict()[k], v) for k, v in policy0.items())
    assert not all(torch.equal(trainer.value.state_dict()[k], v) for k, v in value0.items())
    assert not all(torch.equal(trainer.disc.state_dict()[k], v) for k, v in disc0.items())
    row = trainer.iterate()  # the third iteration steps the policy
    assert row["kl"] > 0 and not all(torch.equal(net.state_dict()[k], v) for k, v in policy0.items())
    trainer.sampler.close()


@pytest.mark.parametrize("kind", ["mlp", "gru"])
def test_log_inputs_survive_the_spec_and_an_index_outside_the_observation_is_refused(kind):
    import gymnasium as gym

    from ngsim_gail.core.policies import make_policy, policy_from_spec

    obs_space = gym.spaces.Box(-np.inf, np.inf, (3,), np.float32)
    act_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    policy = make_policy(obs_space, act_space, (8,), kind=kind, gru_hidden=4, log_inputs=(2, 0))
    assert policy.spec()["log_inputs"] == [0, 2] and policy_from_spec(policy.spec()).obs_rms.log_index == (0, 2)
    policy.obs_rms.update(np.array([[1.0, 5.0, 0.0], [np.e ** 2, -5.0, 10.0]]))
    np.testing.assert_allclose(policy.obs_rms.mean.numpy(), [1.0, 0.0, (np.log(0.1) + np.log(10.0)) / 2])
    assert "log_inputs" not in make_policy(obs_space, act_space, (8,), kind=kind, gru_hidden=4).spec()
    with pytest.raises(ValueError, match=r"log_inputs \[1, 3\]: the policy observes 3 values"):
        make_policy(obs_space, act_space, (8,), kind=kind, log_inputs=(3, 1))
    with pytest.raises(ConfigError, match="log_inputs must be observation indices"):
        Config(log_inputs=(1, -2))
