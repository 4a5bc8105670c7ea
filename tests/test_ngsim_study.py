"""The end-to-end study at toy size: synthetic I-80 data through cleaning, experts, BC,
WGAIL-GP and evaluation to a report, in one call."""

import json

import pandas as pd
import pytest

from ngsim_gail.ngsim.study import StudyConfig, check_targets, run_study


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
    assert len(check_targets(table)) == 4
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
