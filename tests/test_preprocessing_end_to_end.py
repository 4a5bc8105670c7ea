"""Synthetic data from real SUMO, cleaning it against its truth, the report, SUMO routes in the
real ``sumo`` binary, and the ``ngsim-gail demo`` main job."""

from __future__ import annotations

import functools
import json
import re

import numpy as np
import pandas as pd
import pytest
import sumolib
from preprocessing_fixtures import SMALL_SYNTH

import sumo_networks as net
from ngsim_gail.base.schema import CLEAN_COLUMNS, RAW_COLUMNS
from ngsim_gail.cli.preprocess import main as preprocess_main
from preprocessing.ngsim_io import read_ngsim
from preprocessing.pipeline import clean
from preprocessing.quality import REPORT_FILES
from preprocessing.routes import check_routes, departures
from preprocessing.synth import SynthConfig, synthesise


def test_synth_writes_the_raw_txt_layout_with_ngsim_errors(small_synth, raw_table):
    assert list(raw_table.columns) == list(RAW_COLUMNS) and raw_table.notna().all().all()
    first = small_synth["raw"].read_text().splitlines()[0].split()
    assert len(first) == 18
    # ms timestamps, 0.1 s frames: Global_Time - 100 * Frame_ID is one constant epoch
    assert (raw_table["Global_Time"] - 100 * raw_table["Frame_ID"]).nunique() == 1
    assert raw_table["Global_Time"].min() > 1.1e12
    truth = pd.read_parquet(small_synth["truth"])
    cfg = json.loads(small_synth["config"].read_text())
    assert cfg["synth"]["seed"] == SMALL_SYNTH.seed and cfg["rows"] == len(raw_table)
    # duplicates, reused ids, saturated accelerations, lanes 1..7 incl. the on-ramp
    assert raw_table.duplicated(["Vehicle_ID", "Frame_ID"]).sum() > 0
    reused = truth.groupby("source_id")["true_id"].nunique()
    assert (reused > 1).sum() >= 1
    assert np.isclose(raw_table["v_Acc"].abs().max(), 11.2, atol=0.01)
    assert set(raw_table["Lane_ID"]) >= {1, 2, 3, 4, 5, 6, 7}
    assert truth["true_id"].nunique() > 80 and (raw_table["Local_Y"] * 0.3048).max() <= net.STUDY_LENGTH_M + 3
    # dimensions vary within some vehicles' trajectories
    assert (raw_table.groupby("Vehicle_ID")["v_Length"].nunique() > 1).sum() > 0


def test_synth_refuses_to_overwrite(small_synth):
    with pytest.raises(FileExistsError):
        synthesise(small_synth["raw"].parent, SMALL_SYNTH, progress=False)


def test_congestion_forms_in_the_simulation(tmp_path):
    paths = synthesise(tmp_path, SynthConfig(duration_s=200.0, warmup_s=40.0, seed=4), progress=False)
    truth = pd.read_parquet(paths["truth"])
    early = truth[truth["frame"] < truth["frame"].min() + 300]
    late = truth[truth["frame"] > truth["frame"].max() - 300]
    assert late["speed_mps"].mean() < 0.75 * early["speed_mps"].mean()
    # lane changes happen (truth lanes from the simulated positions)
    changes = ((truth["lane"].diff() != 0) & (truth["true_id"].diff() == 0)).sum()
    assert changes > 20


def _rmse(a, b):
    return float(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2)))


def test_default_pipeline_is_closer_to_truth_than_raw(small_synth):
    raw = read_ngsim([small_synth["raw"]])
    cleaned, steps = clean(raw, progress=False)
    truth = pd.read_parquet(small_synth["truth"])
    t = truth.rename(columns={c: f"t_{c}" for c in ("x_m", "y_m", "speed_mps", "accel_mps2")})
    d = cleaned.merge(t, on=["source_id", "frame"])
    r = raw.drop_duplicates(["source_id", "frame"]).merge(t, on=["source_id", "frame"])
    assert len(d) > 0.9 * len(cleaned)
    pos = lambda df: np.sqrt(np.mean((df["x_m"] - df["t_x_m"]) ** 2 + (df["y_m"] - df["t_y_m"]) ** 2))
    assert pos(d) <= pos(r)
    assert _rmse(d["accel_mps2"], d["t_accel_mps2"]) < 0.35 * _rmse(r["raw_accel_mps2"], r["t_accel_mps2"])
    assert _rmse(d["speed_mps"], d["t_speed_mps"]) < 0.5 * _rmse(r["raw_speed_mps"], r["t_speed_mps"])
    by = {s["step"]: s for s in steps}
    assert by["deduplicate"]["duplicate_rows_removed"] > 0 and by["split_ids"]["ids_split"] > 0
    assert by["kinematics"]["max_distance_error_pct"] < 1.0
    assert by["lanes"]["lane_changes"] < by["lanes"]["raw_lane_changes"]


def test_clean_cli_writes_parquet_report_and_routes_that_sumo_loads(small_synth, tmp_path):
    out = tmp_path / "clean"
    assert preprocess_main(["clean", str(small_synth["raw"]), "--out", str(out), "--quiet"]) == 0
    cleaned = pd.read_parquet(out / "trajectories-0400-0415.parquet")
    assert list(cleaned.columns) == list(CLEAN_COLUMNS)
    assert cleaned.groupby("vehicle_id")["length_m"].nunique().max() == 1
    rep_dir = out / "report-0400-0415"
    assert sorted(p.name for p in rep_dir.iterdir()) == sorted(REPORT_FILES)
    report = json.loads((rep_dir / "report.json").read_text())
    assert report["raw"]["share_abs_jerk_gt_15"] > 10 * report["cleaned"]["share_abs_jerk_gt_15"]
    assert report["raw"]["rms_speed_minus_ds_dt_mps"] > 5 * report["cleaned"]["rms_speed_minus_ds_dt_mps"]
    assert report["summary"]["duplicates_removed"] > 0
    for png in rep_dir.glob("*.png"):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    assert "| share of points with abs(a) > 3 m/s² |" in (rep_dir / "report.md").read_text()
    config = json.loads((out / "clean-config.json").read_text())
    assert config["smoother"]["method"] == "local_quadratic" and "repair" in config["steps"]
    # the report command rebuilds the same figures from the Parquet and the raw file
    assert preprocess_main(["report", str(small_synth["raw"]), "--cleaned", str(out),
                            "--out", str(tmp_path / "rep")]) == 0
    again = json.loads((tmp_path / "rep" / "report-0400-0415" / "report.json").read_text())
    assert again["cleaned"] == report["cleaned"] and again["steps"] == report["steps"]
    routes = out / "routes-0400-0415.rou.xml"
    assert check_routes(routes) == []
    text = routes.read_text()
    assert len(re.findall(r"<vehicle ", text)) == cleaned["vehicle_id"].nunique()


def test_route_departures_match_the_first_frames(small_synth):
    cleaned, _ = clean(read_ngsim([small_synth["raw"]]), progress=False)
    dep = departures(cleaned).set_index("vehicle_id")
    first = cleaned.sort_values("frame").drop_duplicates("vehicle_id").set_index("vehicle_id")
    assert np.allclose(dep.loc[first.index, "depart_s"], first["time_s"])
    on_merge = dep["edge"] == net.EDGE_MERGE
    merge_len = sumolib.net.readNet(str(net.I80_NET)).getEdge(net.EDGE_MERGE).getLength()
    merge_x = (first.loc[dep.index[on_merge], "x_m"] - net.RAMP_JOIN_X_M).clip(0.1, merge_len - 0.1)
    assert on_merge.any() and np.allclose(dep.loc[on_merge, "pos_m"], merge_x, atol=0.01)
    ramp = first["lane"] == net.RAMP_LANE_ID
    assert (dep.loc[first.index[ramp], "lane_index"] == 0).all()
    # upstream of the join a lane-7 vehicle departs on the curved ramp, at its distance along it
    on_ramp = (dep["edge"] == net.EDGE_RAMP).to_numpy()
    ramp_x = first.loc[dep.index[on_ramp], "x_m"].to_numpy()
    assert on_ramp.any() and (ramp_x < net.RAMP_JOIN_X_M).all()
    shape = sumolib.net.readNet(str(net.I80_NET)).getEdge(net.EDGE_RAMP).getLane(0).getShape()
    at = [sumolib.geomhelper.positionAtShapeOffset(shape, p)[0] for p in dep.loc[on_ramp, "pos_m"]]
    assert np.allclose(at, ramp_x, atol=0.01)
    mainline = (first["lane"] <= 6) & (dep.loc[first.index, "edge"] == net.EDGE_MERGE).to_numpy()
    assert (dep.loc[first.index[mainline], "lane_index"] == 7 - first.loc[mainline, "lane"]).all()
    assert np.all(np.diff(dep["depart_s"].to_numpy()) >= 0)  # sorted, as SUMO wants


def test_sumo_reports_a_broken_route_file(tmp_path):
    bad = tmp_path / "bad.rou.xml"
    bad.write_text('<routes><vType id="t"/><route id="r" edges="i80_main i80_up"/>'
                   '<vehicle id="1" type="t" route="r" depart="0"/></routes>')
    assert check_routes(bad, end_s=1.0)  # a disconnected route is an error, and we see it


def test_demo_main_job_runs_and_refuses_to_overwrite(tmp_path, capsys, monkeypatch):
    from ngsim_gail.cli import demo as demo_cli
    from ngsim_gail.cli import main as gail_main
    from ngsim_gail.ngsim.study import StudyConfig
    # the embedded default, shortened to one minute of traffic and a toy study
    toy_study = StudyConfig(max_train_vehicles=3, max_test_vehicles=1, rollouts=1, bc_epochs=1,
                            policy_hidden=(16,), train_steps=100, steps_per_iteration=100, num_envs=1,
                            write_fcd=True, mean_action_table=False, multi_agent_windows=1,
                            multi_agent_duration_s=5.0)
    monkeypatch.setattr(demo_cli, "DemoConfig", functools.partial(
        demo_cli.DemoConfig, synth=SynthConfig(duration_s=60.0, warmup_s=30.0), study=toy_study))
    assert gail_main(["demo", "--out", str(tmp_path / "demo"), "--seed", "2", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "sumo loaded the routes" in out and "report" in out
    assert "[4/4] study" in out and "study done" in out
    table = pd.read_csv(tmp_path / "demo" / "study" / "eval" / "metrics.csv")
    assert set(table["model"]) == {"human", "wgail-gp", "bc", "constant-velocity", "sumo"}
    multi = pd.read_csv(tmp_path / "demo" / "study" / "eval-multi" / "metrics.csv")  # everyone driven at once
    assert set(multi["model"]) == {"human", "wgail-gp", "bc", "sumo"}
    assert any((tmp_path / "demo" / "study" / "eval" / "fcd").rglob("rollout-*.xml.gz"))
    cfg = json.loads((tmp_path / "demo" / "demo-config.json").read_text())
    assert cfg["seed"] == 2 and cfg["synth"]["seed"] == 2
    assert cfg["versions"]["packages"]["eclipse-sumo"] and cfg["versions"]["packages"]["torch"]  # what it ran on
    assert gail_main(["demo", "--out", str(tmp_path / "demo"), "--quiet"]) == 2
    assert gail_main(["demo", "--out", str(tmp_path / "demo"), "--quiet", "--force"]) == 0


def test_synth_leaves_a_running_libsumo_simulation_alone():
    import libsumo

    from preprocessing.synth import simulate
    libsumo.start(["sumo", "-n", str(net.I80_NET), "--step-length", "0.1", "--no-step-log", "true"])
    try:
        for _ in range(7):
            libsumo.simulationStep()
        truth = simulate(SynthConfig(duration_s=20.0, warmup_s=20.0, seed=5), progress=False)
        assert len(truth) > 1000
        assert libsumo.simulation.isLoaded() and abs(libsumo.simulation.getTime() - 0.7) < 1e-9
    finally:
        libsumo.close()
