"""SAC experts (``ngsim-gail expert train --algo sac``): a real, short Stable-Baselines3 run on Pendulum-v1,
its core-format checkpoint, resume, sampling, and the errors (missing extra, another env's checkpoint)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from ngsim_gail.core.checkpoint import load_checkpoint
from ngsim_gail.cli.core import main
from ngsim_gail.core.expert_data import load_expert_data
from ngsim_gail.core.policies import TanhGaussianMLPPolicy, load_policy

pytest.importorskip("stable_baselines3")

TINY = ["--set", "learning_starts=100", "--set", "buffer_size=5000", "--set", "net_arch=[32,32]",
        "--set", "batch_size=64", "--set", "log_every=100", "--set", "eval_every=200",
        "--set", "checkpoint_every=200", "--set", "eval_episodes=1"]


class Interrupted(Exception):
    pass


def test_sac_expert_trains_resumes_and_samples_in_the_core_format(tmp_path, capsys):
    from stable_baselines3 import SAC

    from ngsim_gail.core.sac import train_sac_expert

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
    config = json.loads((run / "config.json").read_text())
    assert config["algo"] == "sac" and config["seed"] == 3 and config["total_env_steps"] == 400
    state = json.loads((run / "sb3" / "state.json").read_text())
    assert state["env_steps"] == 400 and sorted(p.name for p in (run / "sb3").iterdir()) == \
        ["model_400.zip", "replay_buffer_400.pkl", "state.json"]

    # The core-format checkpoint: read weights-only by load_policy; its mean action is SB3's.
    policy = load_policy(run / "checkpoint.pt")
    assert isinstance(policy, TanhGaussianMLPPolicy) and load_checkpoint(run / "checkpoint.pt")["env_steps"] == 400
    model = SAC.load(run / "sb3" / state["model"], device="cpu")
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
