"""The end-to-end study at toy size: synthetic I-80 data through cleaning, experts, BC,
WGAIL-GP and evaluation to a report, in one call."""

import json

import pandas as pd
import pytest

from ngsim_gail.core.checkpoint import load_checkpoint
from ngsim_gail.ngsim.data import log_range_inputs
from ngsim_gail.ngsim.study import StudyConfig, check_targets, driver_targets_of, run_study


@pytest.mark.slow
def test_run_study_writes_report_table_plots_and_fcd(tmp_path):
    cfg = StudyConfig(synth_duration_s=40.0, max_train_vehicles=4, max_test_vehicles=2, rollouts=1, bc_epochs=2,
                      policy_hidden=(32,), train_steps=200, steps_per_iteration=200, num_envs=1,
                      multi_agent_windows=1, multi_agent_duration_s=5.0)
    lines = []
    paths = run_study(tmp_path, seed=1, config=cfg, progress=False, log=lines.append)
    assert [ln[:5] for ln in lines if ln.startswith("[")] == [f"[{k}/7]" for k in range(1, 8)]
    table = pd.read_csv(paths["metrics"])
    assert list(table["model"]) == ["human", "wgail-gp", "bc", "constant-velocity", "sumo"]
    report = paths["report"].read_text()
    assert "## Target figures" in report and report.count("wgail-gp") >= 4
    multi = pd.read_csv(paths["metrics_multi"])  # every vehicle driven at once by each model
    assert list(multi["model"]) == ["human", "wgail-gp", "bc", "sumo"] and (multi["agents"] > 10).all()
    assert "Every vehicle driven at once" in report and paths["time_space_plot"].stat().st_size > 0
    assert len(check_targets(table)) == 4 and len(driver_targets_of(table, multi)) == 9
    assert "## The driver targets" in report
    mean = pd.read_csv(paths["metrics_mean"])  # learned policies again with their mean actions
    assert list(mean["model"]) == ["human", "wgail-gp", "bc", "constant-velocity"] and (mean["rollouts"] == 2).all()
    assert sum(1 for _ in paths["fcd"].rglob("rollout-*.xml.gz")) == 2 + 2 + 2 + 2 + 2  # human + 4 models
    assert json.loads((tmp_path / "study.json").read_text())["config"]["train_steps"] == 200
    assert (tmp_path / "train" / "timing.csv").is_file() and paths["rwse_plot"].stat().st_size > 0
    vehicles = pd.read_parquet(paths["trajectories"])["vehicle_id"].nunique()
    assert paths["routes"].read_text().count("<vehicle ") == vehicles
    with pytest.raises(FileExistsError, match="--force"):
        run_study(tmp_path, seed=1, config=cfg, progress=False, log=lines.append)


@pytest.mark.slow
def test_run_study_on_ngsim_files(tmp_path):
    """``--ngsim FILE``: a raw NGSIM TXT file (written by the synthesiser in the real layout) is
    read, cleaned and studied instead of synthesising data."""
    from preprocessing.synth import SynthConfig, synthesise

    raw = synthesise(tmp_path / "raw", SynthConfig(duration_s=40.0, seed=2), progress=False)["raw"]
    cfg = StudyConfig(synth_duration_s=0.0, max_train_vehicles=3, max_test_vehicles=1, rollouts=1, bc_epochs=1,
                      policy_hidden=(16,), train_steps=100, steps_per_iteration=100, num_envs=1,
                      write_fcd=False, mean_action_table=False, multi_agent_windows=0)
    lines = []
    paths = run_study(tmp_path / "study", seed=0, ngsim_files=[raw], config=cfg, progress=False, log=lines.append)
    assert "real NGSIM files" in lines[0] and str(raw) in lines[0]
    assert not (tmp_path / "study" / "data" / raw.name).exists()  # nothing synthesised
    assert paths["trajectories"] == tmp_path / "study" / "data" / "clean" / "trajectories-0400-0415.parquet"
    assert (paths["trajectories"].parent / "report-0400-0415" / "report.md").is_file()  # the quality report too
    assert len(pd.read_csv(paths["metrics"])) == 5 and "metrics_mean" not in paths  # human + 4 models


def test_driver_targets_compare_with_bc_and_the_human_rows():
    cols = ["rwse_position_5s", "collision_rate", "offroad_rate", "hard_brake_rate", "kl_speed_mps", "kl_accel_mps2",
            "kl_jerk_mps3", "kl_turn_rate_radps"]
    table = pd.DataFrame([["human", 0, 0, 0, 0.02, 0, 0, 0, 0], ["wgail-gp", 6.6, 0.04, 0.01, 0.039, 0.1, 0.1, 1, 0.2],
                          ["bc", 7.4, 0.4, 0.2, 0.01, 0.2, 0.2, 2, 0.3]], columns=["model", *cols])
    mcols = ["collision_per_agent_step", "offroad_per_agent_step", "hard_brake_per_agent_step", "rwse_position_20s"]
    multi = pd.DataFrame([["human", 0, 0, 0.005, 0], ["wgail-gp", 0.01, 0.004, 0.011, 40.0],
                          ["bc", 0.2, 0.1, 0.007, 60.0]], columns=["model", *mcols])
    reached = {s: ok for s, ok, _ in driver_targets_of(table, multi)}
    assert reached == {"position RWSE at 5 s at least 10 % below BC's": True,  # 6.6 <= 0.9 * 7.4 = 6.66
                       "collision rate per trace <= 0.05": True, "off-road rate per trace <= 0.01": True,
                       "hard-brake rate within ±0.02 of the human row": True,
                       "KL divergences of speed, acceleration, jerk and turn rate all below BC's": True,
                       "every vehicle driven: collisions <= 0.01 per agent step": True,
                       "every vehicle driven: off-road <= 0.003 per agent step": False,
                       "every vehicle driven: hard brakes <= 2x the human rate": False,
                       "every vehicle driven: position RWSE at 20 s below BC's": True}
    assert len(driver_targets_of(table, None)) == 5


@pytest.mark.slow
def test_run_study_trains_ps_gail_with_rail_when_asked(tmp_path):
    from ngsim_gail.ngsim.train import RAIL_PENALTIES

    cfg = StudyConfig(synth_duration_s=40.0, max_train_vehicles=4, max_test_vehicles=2, rollouts=1, bc_epochs=2,
                      policy_hidden=(32,), train_steps=300, steps_per_iteration=300, num_envs=1,
                      multi_agent_windows=0, mean_action_table=False, write_fcd=False, train_agents=5,
                      reward_penalties=RAIL_PENALTIES["strong"], checkpoint_every=10, log_ranges=True,
                      drive_through=True, train_horizon=60, train_overrides={"gamma": 0.99}, safety="gipps",
                      policy="gru", baseline_policy="mlp")
    paths = run_study(tmp_path, seed=1, config=cfg, progress=False, log=lambda _line: None)
    config = json.loads((tmp_path / "train" / "config.json").read_text())
    assert config["env_id"].endswith("NgsimI80Parallel-v0") and config["env_kwargs"]["agents"] == 5
    assert config["env_kwargs"]["horizon"] == 60 and config["env_kwargs"]["terminate_on_flags"] is False
    assert config["env_kwargs"]["safety"] == "gipps"
    # WGAIL-GP evaluated under the bound it trained with; BC both without it (the targets' baseline) and with it
    models = json.loads((tmp_path / "eval" / "config.json").read_text())["models"]
    assert {n: m["safety"] for n, m in models.items() if m["driver"] == "policy"} == {
        "wgail-gp": "gipps", "bc": None, "bc-gipps": "gipps", "constant-velocity": None}
    assert config["gamma"] == 0.99 and config["log_inputs"] == list(log_range_inputs())
    assert load_checkpoint(tmp_path / "bc-log-ranges.pt")["policy_spec"]["log_inputs"] == list(log_range_inputs())
    assert "log_inputs" not in load_checkpoint(tmp_path / "bc.pt")["policy_spec"]  # the baseline: plain ranges
    assert config["init_policy"] == str((tmp_path / "bc-log-ranges.pt").resolve())
    # a GRU WGAIL-GP from a GRU BC, against the MLP BC baseline
    assert config["policy"] == "gru" and load_checkpoint(tmp_path / "bc-log-ranges.pt")["policy_spec"]["kind"] == \
        load_checkpoint(tmp_path / "train" / "checkpoint.pt")["policy_spec"]["kind"] == "gaussian_gru"
    assert load_checkpoint(tmp_path / "bc.pt")["policy_spec"]["kind"] == "gaussian"  # the MLP
    # any training vehicle may be an agent, not only the 4 whose driving are the experts
    assert len(config["env_kwargs"]["agent_pool"]) > 4
    assert config["reward_penalties"] == RAIL_PENALTIES["strong"] and config["checkpoint_every"] == 10
    report = paths["report"].read_text()
    assert "agent steps (5 agents per window, PS-GAIL)" in report and "## The driver targets" in report
    assert ("windows of 60 steps, log beam ranges (from a BC fitted so; the BC row keeps plain ranges), driving on "
            "through collisions and off-road, actions bounded by the gipps safety bound, gamma 0.99") in report
