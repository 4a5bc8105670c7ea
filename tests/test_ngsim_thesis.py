"""The thesis' single-trajectory experiment on a hand-built overtaking scene in real SUMO."""

import json

import pandas as pd
import pytest

from ngsim_gail.core.expert_data import load_expert_data
from ngsim_gail.envs.scenes import straight_scene
from ngsim_gail.ngsim.data import NgsimInputError
from ngsim_gail.ngsim.thesis import ThesisConfig, choose_overtake, run_thesis


def test_gail_and_wgail_gp_curves_and_figure(overtaking_parquet, tmp_path):
    ot = choose_overtake(overtaking_parquet)
    assert (ot.vehicle_id, ot.passed_vehicle_id) == (1, 2)
    cfg = ThesisConfig(seeds=(0, 1), iterations=2, steps_per_iteration=150, num_envs=1,
                       overrides={"value_hidden": [32], "discriminator_hidden": [32], "disc_steps": 2})
    curves = run_thesis(overtaking_parquet, tmp_path, cfg, log=lambda s: None)
    assert len(curves) == 2 * 2 * 2 and set(curves["algo"]) == {"gail", "wgail-gp"}
    assert curves["position_error_m"].notna().all() and (curves["position_error_m"] > 0).all()
    assert curves["mean_episode_steps"].between(1, 100).all()
    expert = load_expert_data(tmp_path / "expert.npz")
    assert expert.num_episodes == 1 and int(expert.episode_lengths[0]) == 100
    record = json.loads((tmp_path / "config.json").read_text())
    assert record["algos"]["gail"] == {"disc_optimizer": "adam", "disc_lr": 0.0095}
    assert record["algos"]["wgail-gp"] == {"disc_optimizer": "rmsprop", "disc_lr": 0.0095}
    run_cfg = json.loads((tmp_path / "wgail-gp-s1" / "config.json").read_text())
    assert run_cfg["policy_hidden"] == [256, 128, 32] and run_cfg["disc_optimizer"] == "rmsprop"
    assert run_cfg["env_kwargs"]["ego_ids"] == [1] and run_cfg["env_kwargs"]["t_start_s"] == pytest.approx(1.6)
    assert (tmp_path / "figure_4_6.png").stat().st_size > 0
    assert pd.read_csv(tmp_path / "curves.csv").shape == curves.shape
    with pytest.raises(FileExistsError):
        run_thesis(overtaking_parquet, tmp_path, cfg, log=lambda s: None)


def test_data_without_an_overtake_is_refused(tmp_path):
    path = tmp_path / "straight.parquet"
    straight_scene([{"id": 1, "x_m": 100.0, "y_m": -9.15}, {"id": 2, "x_m": 140.0, "y_m": -9.15}], 120).to_parquet(path)
    with pytest.raises(NgsimInputError, match="no overtaking manoeuvre of 101 frames"):
        choose_overtake(path)
