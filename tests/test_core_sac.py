"""SAC experts (``ngsim-gail expert train --algo sac``): a real, short Stable-Baselines3 run on Pendulum-v1,
its core-format checkpoint, resume (from files that load without executing code, restored exactly), sampling,
and the errors (missing extra, another env's checkpoint, an old pickled resume state)."""

from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from ngsim_gail.cli.core import main
from ngsim_gail.core.checkpoint import load_checkpoint
from ngsim_gail.core.expert_data import load_expert_data
from ngsim_gail.core.policies import TanhGaussianMLPPolicy, load_policy

pytest.importorskip("stable_baselines3")

TINY = ["--set", "learning_starts=100", "--set", "buffer_size=5000", "--set", "net_arch=[32,32]",
        "--set", "batch_size=64", "--set", "log_every=100", "--set", "eval_every=200",
        "--set", "checkpoint_every=200", "--set", "eval_episodes=1"]


class Interrupted(Exception):
    pass


def test_sac_expert_trains_resumes_and_samples_in_the_core_format(tmp_path, capsys):
    import gymnasium as gym

    from ngsim_gail.core.sac import SACConfig, new_sac_model, restore_sac_state, train_sac_expert

    run = tmp_path / "sac"

    def stop_after_first_checkpoint(line: str) -> None:  # an interruption right after a checkpoint
        print(line)
        if line.startswith("steps      300/"):
            raise Interrupted

    overrides = {k: json.loads(v) for k, _, v in (a.partition("=") for a in TINY[1::2])}
    with pytest.raises(Interrupted):
        train_sac_expert("Pendulum-v1", 3, 400, run, overrides=overrides, log=stop_after_first_checkpoint)
    assert json.loads((run / "sb3" / "state.json").read_text())["env_steps"] == 200
    assert main(["expert", "train", "--algo", "sac", "--env", "Pendulum-v1", "--seed", "3", "--out", str(run),
                 "--resume"]) == 0  # a bare --resume takes the run's own settings
    out = capsys.readouterr().out
    assert "resumed" in out and "steps/s" in out and "mean-action return" in out
    metrics = pd.read_csv(run / "metrics.csv")
    assert metrics["env_steps"].tolist() == [200, 400] and metrics["eval_return"].notna().all()
    best = load_checkpoint(run / "best.pt")  # the actor of the best evaluation, across the resume
    assert best["eval_return"] == metrics["eval_return"].max()
    assert best["env_steps"] == int(metrics.loc[metrics["eval_return"].idxmax(), "env_steps"])
    config = json.loads((run / "config.json").read_text())
    assert config["algo"] == "sac" and config["seed"] == 3 and config["total_env_steps"] == 400
    state = json.loads((run / "sb3" / "state.json").read_text())
    assert state["env_steps"] == 400 and sorted(p.name for p in (run / "sb3").iterdir()) == \
        ["model_400.pt", "replay_buffer_400.npz", "state.json"]

    # The core-format checkpoint: read weights-only by load_policy; its mean action is SB3's.
    policy = load_policy(run / "checkpoint.pt")
    assert isinstance(policy, TanhGaussianMLPPolicy) and load_checkpoint(run / "checkpoint.pt")["env_steps"] == 400
    model = new_sac_model(SACConfig.from_dict(config), gym.make("Pendulum-v1"))
    restore_sac_state(model, torch.load(run / "sb3" / state["model"], weights_only=True))
    obs = np.random.default_rng(0).normal(0.0, 3.0, (256, 3)).astype(np.float32)
    sb3_action, _ = model.predict(obs, deterministic=True)
    np.testing.assert_allclose(policy.act(obs, deterministic=True), sb3_action, atol=1e-5)
    assert np.abs(sb3_action).max() > 1.0  # Pendulum's bounds are ±2: the rescaling is exercised
    np.testing.assert_allclose(policy.act(obs[0]), sb3_action[0], atol=1e-5)
    with torch.no_grad():  # act's shortcut is the distribution's mode; samples stay within the bounds
        dist = policy.distribution(torch.from_numpy(obs))
        np.testing.assert_allclose(policy.mode(dist).numpy(), policy.act(obs), atol=1e-6)
        sampled = dist.sample()
    assert torch.all(sampled.abs() <= 2.0) and torch.isfinite(dist.log_prob(sampled)).all()

    npz = tmp_path / "pendulum.npz"
    assert main(["expert", "sample", "--checkpoint", str(run / "checkpoint.pt"), "--trajectories", "2",
                 "--out", str(npz)]) == 0
    data = load_expert_data(npz)
    assert data.env_id == "Pendulum-v1" and data.num_episodes == 2 and np.abs(data.actions).max() <= 2.0

    # Bad input, exit 2: another env's checkpoint; a resume with another config; an occupied directory.
    assert main(["expert", "sample", "--checkpoint", str(run / "checkpoint.pt"), "--env", "InvertedPendulum-v5",
                 "--trajectories", "1", "--out", str(tmp_path / "x.npz")]) == 2
    assert "expert for 'Pendulum-v1', not 'InvertedPendulum-v5'" in capsys.readouterr().err
    assert main(["expert", "train", "--env", "Pendulum-v1", "--out", str(tmp_path / "t"), "--steps", "100",
                 "--set", f"init_policy={run / 'checkpoint.pt'}"]) == 2
    assert "cannot start a run" in capsys.readouterr().err
    assert main(["expert", "train", "--algo", "sac", "--env", "Pendulum-v1", "--seed", "3", "--out", str(run),
                 "--resume", "--set", "gamma=0.9"]) == 2
    assert "differs in gamma" in capsys.readouterr().err
    assert main(["expert", "train", "--algo", "sac", "--env", "Pendulum-v1", "--out", str(run)]) == 2
    assert "already holds a run" in capsys.readouterr().err


def _assert_same(a, b, where="") -> None:
    """Nested dicts / lists / tuples of tensors and plain values, equal exactly."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), where
        for k in a:
            _assert_same(a[k], b[k], f"{where}/{k}")
    elif isinstance(a, (list, tuple)):
        assert isinstance(b, (list, tuple)) and len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b)):
            _assert_same(x, y, f"{where}[{k}]")
    elif torch.is_tensor(a):
        assert torch.is_tensor(b) and a.dtype == b.dtype and torch.equal(a, b), where
    else:
        assert a == b, where


BUFFER_ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


def test_sac_resume_state_loads_without_code_and_restores_exactly(tmp_path, capsys):
    """The resume files load weights-only / without pickles (no .pkl, no SB3 zip); a restored model has
    the same buffer, parameters, optimiser states and RNG states, so one more gradient step matches."""
    from stable_baselines3.common.logger import Logger

    from ngsim_gail.core.sac import SACRun, build_sac_config

    overrides = {k: json.loads(v) for k, _, v in (a.partition("=") for a in TINY[1::2])}
    cfg = build_sac_config("Pendulum-v1", 5, 500, overrides)
    run_dir = tmp_path / "sac"
    original = SACRun(cfg, run_dir, log=lambda line: None)
    original.model.learn(total_timesteps=300, progress_bar=False)  # 200 gradient steps, 1.5 episodes
    original.save_sb3()

    files = sorted(p.relative_to(run_dir).as_posix() for p in run_dir.rglob("*") if p.is_file())
    assert files == ["config.json", "metrics.csv", "reference.json", "sb3/model_300.pt",
                     "sb3/replay_buffer_300.npz", "sb3/state.json"]
    saved = torch.load(run_dir / "sb3" / "model_300.pt", weights_only=True)
    assert saved["num_timesteps"] == 300 and saved["n_updates"] == 200 and len(saved["ep_info"]) == 1
    with np.load(run_dir / "sb3" / "replay_buffer_300.npz", allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}  # an object array would raise here
    assert arrays["observations"].dtype == np.float32 and arrays["observations"].shape == (300, 1, 3)
    assert 1 <= len(arrays["next_observations_rows"]) <= 3  # one episode end (and the write position)

    buffer = original.model.replay_buffer
    before = {name: getattr(buffer, name).copy() for name in BUFFER_ARRAYS}
    params = copy.deepcopy(original.model.get_parameters())
    log_ent = original.model.log_ent_coef.detach().clone()
    original.model.train(gradient_steps=1, batch_size=cfg.batch_size)  # RNG as saved: nothing drew since
    after = copy.deepcopy(original.model.get_parameters())

    restored = SACRun(cfg, run_dir, resume=True, log=lambda line: None)
    model = restored.model
    for name in BUFFER_ARRAYS:
        assert getattr(model.replay_buffer, name).dtype == before[name].dtype
        np.testing.assert_array_equal(getattr(model.replay_buffer, name), before[name], err_msg=name)
    assert (model.replay_buffer.pos, model.replay_buffer.full) == (300, False)
    _assert_same(model.get_parameters(), params)
    assert torch.equal(model.log_ent_coef.detach(), log_ent) and model.log_ent_coef is \
        model.ent_coef_optimizer.param_groups[0]["params"][0]
    assert (model.num_timesteps, model._n_updates, model._episode_num) == (300, 200, 1)
    assert restored._train_return() == original._train_return()
    model.set_logger(Logger(folder=None, output_formats=[]))
    model.train(gradient_steps=1, batch_size=cfg.batch_size)
    _assert_same(model.get_parameters(), after)
    with pytest.raises(AssertionError):
        _assert_same(after["policy"], params["policy"])  # the step did change the networks

    restored.train()  # and it trains on to total_env_steps from there
    assert restored.env_steps == 500
    assert sorted(p.name for p in (run_dir / "sb3").iterdir()) == \
        ["model_500.pt", "replay_buffer_500.npz", "state.json"]
    assert not list(run_dir.rglob("*.pkl")) and not list(run_dir.rglob("*.zip"))

    # A run dir with the old SB3 zip / pickle state is refused, exit 2 (nothing unpickled).
    (run_dir / "sb3" / "state.json").write_text(json.dumps(
        {"env_steps": 500, "wall_time_s": 1.0, "evaluations": 1, "model": "model_500.zip",
         "replay_buffer": "replay_buffer_500.pkl"}))
    assert main(["expert", "train", "--algo", "sac", "--env", "Pendulum-v1", "--seed", "5", "--out",
                 str(run_dir), "--resume"]) == 2
    assert "old SB3 zip / pickle format" in capsys.readouterr().err


BLOCK_SB3 = """
import sys
class BlockSB3:
    def find_spec(self, name, path=None, target=None):
        if name.partition('.')[0] == 'stable_baselines3':
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
sys.meta_path.insert(0, BlockSB3())
from ngsim_gail.cli.core import main
sys.exit(main(['expert', 'train', '--algo', 'sac', '--env', 'Pendulum-v1', '--out', sys.argv[1]]))
"""


def test_sac_without_the_extra_exits_2_with_the_install_command(tmp_path):
    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run([sys.executable, "-c", BLOCK_SB3, str(tmp_path / "run")], capture_output=True,
                          text=True, env=env, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().count("\n") == 0 and 'pip install -e ".[experts]"' in proc.stderr
    assert not (tmp_path / "run").exists()


def test_replay_buffer_arrays_round_trip_a_wrapped_buffer(tmp_path):
    """A full buffer whose write position wrapped, float64 observations (the MuJoCo envs'), -0.0 and an
    episode end: the arrays from np.load(allow_pickle=False) restore it bit for bit."""
    from gymnasium import spaces
    from stable_baselines3.common.buffers import ReplayBuffer

    from ngsim_gail.core.sac import replay_buffer_arrays, restore_replay_buffer

    obs_space = spaces.Box(-np.inf, np.inf, (4,), np.float64)
    act_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
    rng = np.random.default_rng(0)
    buffer = ReplayBuffer(64, obs_space, act_space, device="cpu")
    obs = rng.normal(size=(1, 4))
    for t in range(150):
        nxt = rng.normal(size=(1, 4))
        nxt[0, 0] = -0.0 if t % 7 == 0 else nxt[0, 0]
        end = t % 40 == 39
        buffer.add(obs, nxt, rng.uniform(-1, 1, (1, 2)), np.array([t / 10]), np.array([end]),
                   [{"TimeLimit.truncated": end and t % 80 == 79}])
        obs = rng.normal(size=(1, 4)) if end else nxt.copy()
        obs[0, 0] = 0.0 if t % 7 == 0 else obs[0, 0]  # == -0.0 but other bits: stored, not inferred
    assert buffer.full and buffer.pos == 150 % 64
    with open(tmp_path / "b.npz", "wb") as fh:
        np.savez(fh, **replay_buffer_arrays(buffer))
    with np.load(tmp_path / "b.npz", allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    assert arrays["observations"].dtype == np.float64 and len(arrays["next_observations_rows"]) < 64 // 2
    fresh = ReplayBuffer(64, obs_space, act_space, device="cpu")
    restore_replay_buffer(fresh, arrays)
    for name in BUFFER_ARRAYS:
        a, b = getattr(buffer, name), getattr(fresh, name)
        assert a.dtype == b.dtype and a.tobytes() == b.tobytes(), name
    assert (fresh.pos, fresh.full) == (buffer.pos, buffer.full)
    with pytest.raises(ValueError, match="buffer_size"):
        restore_replay_buffer(ReplayBuffer(32, obs_space, act_space, device="cpu"), arrays)
