"""The ``ngsim-gail`` expert / train / plot / sweep commands on real CartPole runs."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from core_fixtures import write_cartpole_expert

from ngsim_gail.cli.core import main  # the core's commands alone (ngsim_gail.cli adds other parts')
from ngsim_gail.core.expert_data import load_expert_data

TINY = ["--num-envs", "2", "--set", "steps_per_iteration=256", "--set", "policy_hidden=[16,16]",
        "--set", "value_hidden=[16,16]", "--set", "discriminator_hidden=[16,16]", "--set", "value_epochs=1"]


def test_expert_train_sample_then_train_and_plot(tmp_path, capsys):
    expert_run = tmp_path / "expert"
    assert main(["expert", "train", "--env", "CartPole-v1", "--out", str(expert_run), "--steps", "768",
                 *TINY]) == 0
    out = capsys.readouterr().out
    assert out.count("iter ") == 3  # one line per iteration
    config = json.loads((expert_run / "config.json").read_text())
    assert config["algo"] == "trpo" and config["total_env_steps"] == 768

    npz = tmp_path / "expert.npz"
    assert main(["expert", "sample", "--checkpoint", str(expert_run / "checkpoint.pt"), "--trajectories", "3",
                 "--out", str(npz)]) == 0
    data = load_expert_data(npz)
    assert data.num_episodes == 3 and data.env_id == "CartPole-v1"
    assert data.mean_return == pytest.approx(data.episode_returns.mean())
    assert main(["expert", "sample", "--checkpoint", str(expert_run / "checkpoint.pt"), "--trajectories", "3",
                 "--out", str(npz)]) == 2  # no silent overwrite
    assert "exists" in capsys.readouterr().err

    runs = []
    for algo, seed in (("gail", 0), ("gail", 1), ("wgail", 0)):
        run = tmp_path / f"{algo}-{seed}"
        assert main(["train", "--algo", algo, "--env", "CartPole-v1", "--expert", str(npz), "--seed", str(seed),
                     "--out", str(run), "--steps", "512", *TINY]) == 0
        metrics = pd.read_csv(run / "metrics.csv")
        assert len(metrics) == 2 and metrics["env_steps"].tolist() == [256, 512]
        for column in ("iteration", "env_steps", "wall_time_s", "true_return", "scaled_return", "disc_loss",
                       "wasserstein", "kl", "entropy"):
            assert column in metrics.columns
        runs.append(str(run))
    figure = tmp_path / "fig" / "cartpole.png"
    assert main(["plot", *runs, "--out", str(figure)]) == 0
    assert figure.stat().st_size > 10_000
    assert main(["plot", *runs, "--out", str(figure)]) == 2  # exists, no --force
    assert main(["plot", str(tmp_path), "--out", str(tmp_path / "x.png")]) == 2  # not a run directory


def test_bad_input_exits_2_with_a_message(tmp_path, capsys):
    expert = write_cartpole_expert(tmp_path / "cp.npz", episodes=1)
    cases = [
        (["train", "--algo", "gial", "--env", "CartPole-v1", "--expert", str(expert)], "unknown algo 'gial'"),
        (["train", "--algo", "gail", "--env", "NoSuchEnv-v0", "--expert", str(expert), "--out",
          str(tmp_path / "a")], "unknown env id 'NoSuchEnv-v0'"),
        (["train", "--algo", "gail", "--env", "Pendulum-v1", "--expert", str(expert), "--out",
          str(tmp_path / "b")], "expert data is for env 'CartPole-v1', not 'Pendulum-v1'"),
        (["train", "--algo", "gail", "--env", "CartPole-v1", "--expert", str(tmp_path / "none.npz"), "--out",
          str(tmp_path / "c")], "no such expert file"),
        (["expert", "train", "--env", "CartPole-v1", "--out", str(tmp_path / "d"), "--resume"],
         "nothing to resume"),
        (["expert", "train", "--env", "CartPole-v1", "--out", str(tmp_path / "e"), "--set", "gamma=2"],
         "gamma must lie in [0, 1]"),
        (["expert", "train", "--env", "CartPole-v1", "--out", str(tmp_path / "f"), "--set", "no_such=1"],
         "unknown config field(s): no_such"),
    ]
    for argv, message in cases:
        assert main(argv) == 2, argv
        assert message in capsys.readouterr().err, argv


def _sweep_args(tmp_path, expert, *extra):
    return ["sweep", "--algos", "gail", "wgail-gp", "--envs", "CartPole-v1", "--seeds", "0",
            "--expert", str(expert), "--out", str(tmp_path / "sweep"), "--steps", "256",
            "--set", "steps_per_iteration=256", "--set", "num_envs=2", "--set", "policy_hidden=[16,16]",
            "--set", "value_epochs=1", *extra]


def test_sweep_runs_the_grid_as_local_processes(tmp_path):
    expert = write_cartpole_expert(tmp_path / "cp.npz", episodes=1)
    assert main(_sweep_args(tmp_path, expert, "--workers", "2")) == 0
    for algo in ("gail", "wgail-gp"):
        run = tmp_path / "sweep" / f"{algo}-CartPole-v1-s0"
        assert json.loads((run / "config.json").read_text())["algo"] == algo
        assert len(pd.read_csv(run / "metrics.csv")) == 1
    assert main(["sweep", "--algos", "gail", "--envs", "CartPole-v1", "--out", str(tmp_path / "s2")]) == 2


def test_sweep_on_ray_in_local_mode(tmp_path):
    pytest.importorskip("ray")
    expert = write_cartpole_expert(tmp_path / "cp.npz", episodes=1)
    assert main(_sweep_args(tmp_path, expert, "--ray-address", "local")) == 0
    runs = sorted((tmp_path / "sweep").glob("*/metrics.csv"))
    assert [p.parent.name for p in runs] == ["gail-CartPole-v1-s0", "wgail-gp-CartPole-v1-s0"]
    assert all(np.isfinite(pd.read_csv(p)["kl"]).all() for p in runs)
