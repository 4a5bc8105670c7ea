"""The GRU policy through the study's commands on a real SUMO scene: BC on whole expert episodes,
GAIL started from it with many agents per SUMO, the single-ego and multi-agent evaluations driving
it with a state per agent, and a GRU checkpoint refused where an MLP run is asked for."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from ngsim_fixtures import study_parquet  # noqa: F401  (fixture)

from ngsim_gail.cli import main
from ngsim_gail.core.checkpoint import load_checkpoint
from ngsim_gail.core.expert_data import load_expert_data
from ngsim_gail.core.policies import load_policy
from ngsim_gail.ngsim.baselines import BCConfig, train_bc
from ngsim_gail.ngsim.data import eligible_vehicles, load_trajectories, split_vehicles
from ngsim_gail.ngsim.extract import extract_experts

SMALL = ["--set", "steps_per_iteration=600", "--set", "disc_steps=2", "--set", "value_hidden=[32, 32]",
         "--set", "discriminator_hidden=[32, 32]", "--set", "gru_hidden=16"]


@pytest.fixture(scope="module")
def gru_bc(study_parquet, tmp_path_factory):  # noqa: F811
    traj = load_trajectories(study_parquet)
    root = tmp_path_factory.mktemp("gru")
    experts = root / "experts.npz"
    extract_experts(traj, eligible_vehicles(traj, 40)[:6].tolist(), experts, horizon=40, progress=False)
    bc = root / "bc.pt"
    assert main(["ngsim", "bc", "--expert", str(experts), "--out", str(bc), "--policy", "gru", "--gru-hidden", "16",
                 "--epochs", "400"]) == 0
    return experts, bc


def test_bc_fits_a_gru_on_whole_episodes_better_than_a_constant_gaussian(gru_bc, tmp_path):
    experts, bc = gru_bc
    ckpt = load_checkpoint(bc)
    assert ckpt["policy_spec"]["kind"] == "gaussian_gru" and ckpt["config"]["policy"] == "gru"
    data = load_expert_data(experts)
    a = data.actions
    # a constant Gaussian: each action dimension's mean, and the σ BC starts from (the actions' std,
    # at least 1e-3: the synthetic turn rates spread by less)
    std = np.maximum(a.std(0), 1e-3)
    constant = float(np.mean(np.sum(-0.5 * ((a - a.mean(0)) / std) ** 2 - np.log(std * np.sqrt(2 * np.pi)), axis=1)))
    # the fit itself, on all 6 episodes: the CLI's fit above stops early on its one validation
    # episode, which on so few pairs lands anywhere between 3.9 and 4.6 by seed; 1,000 epochs on the
    # training pairs reach 4.9-6.7 over seeds 0-4
    fit = train_bc(experts, tmp_path / "fit.pt", BCConfig(policy="gru", gru_hidden=16, epochs=1000,
                                                          validation_fraction=0.0), progress=False)
    assert fit["train_log_likelihood"] > constant + 0.5
    policy = load_policy(bc)
    assert policy.recurrent and policy.act(data.observations[0]).shape == (2,)


def test_gail_from_the_gru_bc_trains_with_many_agents_and_both_evaluations_drive_it(study_parquet, gru_bc,  # noqa: F811
                                                                                  tmp_path, capsys):
    experts, bc = gru_bc
    run = tmp_path / "run"
    assert main(["ngsim", "train", "--trajectories", str(study_parquet), "--expert", str(experts), "--out", str(run),
                 "--algo", "gail", "--horizon", "40", "--agents", "8", "--steps", "600", "--init-policy", str(bc),
                 "--set", "policy=gru", *SMALL]) == 0
    ckpt = load_checkpoint(run / "checkpoint.pt")
    assert ckpt["policy_spec"]["kind"] == "gaussian_gru" and ckpt["config"]["policy"] == "gru"
    assert pd.read_csv(run / "metrics.csv")["episodes"].sum() > 0
    capsys.readouterr()

    ids = eligible_vehicles(load_trajectories(study_parquet), 50)[6:8]
    out = tmp_path / "eval"
    assert main(["ngsim", "evaluate", "--trajectories", str(study_parquet), "--egos", ",".join(map(str, ids)),
                 "--horizon", "50", "--rollouts", "1", "--policy", f"gru={run / 'checkpoint.pt'}", "--bc", str(bc),
                 "--no-fcd", "--out", str(out)]) == 0
    table = pd.read_csv(out / "metrics.csv").set_index("model")
    assert {"gru", "bc", "human"} <= set(table.index)
    assert np.isfinite(table.loc["gru"].filter(like="rwse").astype(float)).any()
    multi = tmp_path / "multi"
    assert main(["ngsim", "evaluate", "--multi-agent", "--trajectories", str(study_parquet), "--policy",
                 f"gru={run / 'checkpoint.pt'}", "--windows", "1", "--duration", "3", "--out", str(multi)]) == 0
    rows = pd.read_csv(multi / "metrics.csv").set_index("model")
    assert rows.loc["gru", "agents"] > 10 and np.isfinite(rows.loc["gru", "collision_per_agent_step"])


def test_a_gru_checkpoint_is_refused_by_an_mlp_run(study_parquet, gru_bc, tmp_path, capsys):  # noqa: F811
    experts, bc = gru_bc
    rc = main(["ngsim", "train", "--trajectories", str(study_parquet), "--expert", str(experts),
               "--out", str(tmp_path / "mlp"), "--algo", "gail", "--horizon", "40", "--steps", "600",
               "--init-policy", str(bc), *SMALL])
    assert rc == 2
    err = capsys.readouterr().err
    assert "recurrent (GRU) policy checkpoint cannot start a run whose policy is a feed-forward" in err
    assert not (tmp_path / "mlp").exists()


def test_a_warm_up_evaluation_passes_over_short_recordings_and_says_so(study_parquet, gru_bc, tmp_path,  # noqa: F811
                                                                       capsys):
    _, bc = gru_bc
    traj = load_trajectories(study_parquet)
    split = split_vehicles(traj, 50, 0)
    long_enough = set(eligible_vehicles(traj, 50 + 30).tolist())
    chosen = [i for i in split.test if i in long_enough][:4]
    passed_over = [i for i in split.test[:split.test.index(chosen[-1])] if i not in long_enough]
    assert passed_over, "the scene must hold held-out vehicles too short for the warm-up"
    out = tmp_path / "eval"
    assert main(["ngsim", "evaluate", "--trajectories", str(study_parquet), "--vehicle-set", "test",
                 "--max-vehicles", "4", "--horizon", "50", "--warm-up-s", "3", "--rollouts", "1", "--deterministic",
                 "--no-fcd", "--policy", f"gru={bc}", "--out", str(out)]) == 0
    assert f"passed over, recorded for less than the warm-up and the horizon: {passed_over}" in capsys.readouterr().out
    cfg = json.loads((out / "config.json").read_text())["evaluation"]
    assert cfg["ego_ids"] == chosen and cfg["warm_up_steps"] == 30 and cfg["left_out_for_warm_up"] == passed_over
    report = (out / "report.md").read_text()
    assert "after a warm-up of 30 steps (3 s)" in report
    assert f"{len(passed_over)} vehicle(s) of the chosen set left out" in report
    table = pd.read_csv(out / "metrics.csv").set_index("model")
    assert table.loc["human", "rwse_position_5s"] == 0.0 and table.loc["gru", "rwse_position_5s"] > 0.0


@pytest.mark.parametrize("args, message", [
    (["--warm-up-s", "0.25"], "argument --warm-up-s: expected seconds >= 0 in whole frames of 0.1 s, got '0.25'"),
    (["--warm-up-s", "1", "--multi-agent"], "the multi-agent evaluation has no warm-up"),
    (["--warm-up-s", "12", "--egos", "EGO"], "is too short for the horizon"),
])
def test_a_bad_warm_up_exits_2_and_writes_nothing(study_parquet, gru_bc, tmp_path, capsys, args, message):  # noqa: F811
    _, bc = gru_bc
    ego = str(eligible_vehicles(load_trajectories(study_parquet), 50)[0])
    rc = main(["ngsim", "evaluate", "--trajectories", str(study_parquet), "--horizon", "50", "--rollouts", "1",
               "--policy", f"gru={bc}", "--out", str(tmp_path / "eval"), *[ego if a == "EGO" else a for a in args]])
    assert rc == 2 and message in capsys.readouterr().err
    assert not (tmp_path / "eval").exists()
