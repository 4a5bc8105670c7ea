"""Evaluation end to end on real SUMO rollouts: the recording scores zero against itself,
constant velocity does not; every output is written, nothing is overwritten without force."""

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
import torch
from gymnasium import spaces

from ngsim_gail.core.checkpoint import save_checkpoint
from ngsim_gail.core.policies import make_policy
from ngsim_gail.envs import FEATURE_NAMES, read_fcd
from ngsim_gail.envs.kinematics import action_space
from ngsim_gail.ngsim.baselines import PolicyActor, constant_velocity
from ngsim_gail.ngsim.data import ENV_ID, NgsimInputError, eligible_vehicles, load_trajectories
from ngsim_gail.ngsim.evaluate import COLLISION_CAUSES, COLLISION_COLUMNS, EvalConfig, evaluate
from ngsim_gail.ngsim.rollouts import Model


@pytest.fixture(scope="module")
def evaluated(study_parquet, tmp_path_factory):
    traj = load_trajectories(study_parquet)
    ids = tuple(eligible_vehicles(traj, 50)[:3].tolist())
    out = tmp_path_factory.mktemp("eval")
    models = [Model("replay", "expert", deterministic=True),
              Model("constant-velocity", "policy", constant_velocity, deterministic=True),
              Model("sumo", "sumo")]
    cfg = EvalConfig(str(study_parquet), ids, rollouts=2, horizon=50, seed=0)
    return traj, cfg, out, evaluate(traj, models, cfg, out, progress=False)


def test_recording_scores_zero_against_itself_and_constant_velocity_does_not(evaluated):
    _, _, _, table = evaluated
    r = table.set_index("model")
    for h in ("0.5", "1", "2", "3", "4", "5"):
        assert r.loc["replay", f"rwse_position_{h}s"] == pytest.approx(0.0, abs=1e-9)
        assert r.loc["replay", f"rwse_speed_{h}s"] == pytest.approx(0.0, abs=1e-9)
    assert r.loc["replay", "kl_speed_mps"] == pytest.approx(0.0, abs=1e-9)
    assert r.loc["replay", "collision_rate"] == 0.0 and r.loc["replay", "offroad_rate"] == 0.0
    cv = [r.loc["constant-velocity", f"rwse_position_{h}s"] for h in ("0.5", "1", "2", "5")]
    assert cv[0] > 0 and np.all(np.diff([v for v in cv if np.isfinite(v)]) > 0)  # error grows with horizon
    assert r.loc["constant-velocity", "kl_accel_mps2"] > 1.0  # zero acceleration is not human
    assert (r.loc["sumo", "rollouts"], r.loc["replay", "rollouts"]) == (6, 3)
    # the first row is the human reference, measured by the same code as every model
    assert table["model"].iloc[0] == "human"
    for col in [c for c in table.columns if c.startswith(("rwse_", "kl_"))]:
        assert r.loc["human", col] == pytest.approx(0.0, abs=1e-9) or not np.isfinite(r.loc["human", col]), col
    for col in ("collision_rate", "offroad_rate", "hard_brake_rate", "lane_changes_per_rollout"):
        assert r.loc["human", col] == pytest.approx(r.loc["replay", col]), col
    # the collision rate's interval over the vehicles brackets it (0 to 0 where nothing collided)
    assert (r["collision_rate_ci_low"] <= r["collision_rate"]).all()
    assert (r["collision_rate"] <= r["collision_rate_ci_high"]).all()
    assert (r.loc["replay", "collision_rate_ci_low"], r.loc["replay", "collision_rate_ci_high"]) == (0.0, 0.0)
    # every collided rollout has one cause of its first collision
    causes = r[[f"collision_{kind}_rate" for kind in COLLISION_CAUSES]]
    np.testing.assert_allclose(causes.sum(axis=1), r["collision_rate"], atol=1e-12)
    np.testing.assert_allclose(r[["collision_rear_end_rate", "collision_cut_in_rate",
                                  "collision_own_lane_change_rate"]].sum(axis=1), r["collision_into_leader_rate"])
    # lateral position across the road (y): one component of the position error, 0 for the recording
    for h in ("0.5", "1", "2", "3", "4", "5"):
        assert r.loc["replay", f"rwse_lateral_{h}s"] == pytest.approx(0.0, abs=1e-9)
        for m in ("constant-velocity", "sumo"):
            assert 0.0 <= r.loc[m, f"rwse_lateral_{h}s"] <= r.loc[m, f"rwse_position_{h}s"] + 1e-9, (m, h)


def test_two_workers_give_the_same_figures_as_one(evaluated, tmp_path):
    # Each model's rollouts draw from their own seeded stream, whichever SUMO worker runs them.
    traj, cfg, _, _ = evaluated
    torch.manual_seed(0)
    policy = make_policy(spaces.Box(-np.inf, np.inf, (len(FEATURE_NAMES),)), action_space())
    ckpt = save_checkpoint(tmp_path / "random.pt", {"config": {"env_id": ENV_ID}, "policy_spec": policy.spec(),
                                                    "policy": policy.state_dict()})
    models = [Model("random", "policy", PolicyActor(ckpt)), Model("sumo", "sumo"),
              Model("constant-velocity", "policy", constant_velocity, deterministic=True)]
    one = evaluate(traj, models, replace(cfg, write_fcd=False), tmp_path / "one", progress=False)
    two = evaluate(traj, models, replace(cfg, write_fcd=False), tmp_path / "two", progress=False, workers=2)
    assert one.loc[one["model"] == "random", "rwse_position_5s"].item() > 0
    pd.testing.assert_frame_equal(one, two)


def test_outputs_are_written_and_fcd_files_readable(evaluated):
    traj, cfg, out, table = evaluated
    for name in ("metrics.csv", "report.md", "rwse.png", "distributions.png", "config.json", "collisions.csv"):
        assert (out / name).stat().st_size > 0, name
    assert pd.read_csv(out / "metrics.csv").shape[0] == 4  # human + 3 models
    assert "RWSE of position" in (out / "report.md").read_text()
    index = pd.read_csv(out / "fcd" / "sumo" / "rollouts.csv")
    assert len(index) == 6 and set(index["ego_id"]) == set(cfg.ego_ids)
    fcd = read_fcd(out / "fcd" / "sumo" / index["fcd_file"].iloc[0])
    assert "ego" in set(fcd["vehicle_id"]) and fcd["time_s"].nunique() == 51
    assert len(pd.read_csv(out / "failed_rollouts.csv")) == 0 and (table["failed_rollouts"] == 0).all()
    assert not [p for p in out.rglob("*") if ".part-" in p.name or p.name.startswith(".staging-")]
    with pytest.raises(FileExistsError, match="--force"):
        evaluate(traj, [], cfg, out, progress=False)


def test_each_collided_rollout_is_listed_at_its_first_collision_with_its_kind():
    from env_fixtures import LANE

    from ngsim_gail.envs.scenes import straight_scene
    from ngsim_gail.ngsim.evaluate import collisions_frame
    from ngsim_gail.ngsim.rollouts import run_model

    # ego 1 closes on a slower leader; ego 3 is run into by a faster replayed follower; ego 5 is alone
    frame = straight_scene([{"id": 1, "x_m": 60.0, "y_m": LANE[2], "speed_mps": 25.0},
                            {"id": 2, "x_m": 100.0, "y_m": LANE[2], "speed_mps": 15.0},
                            {"id": 3, "x_m": 100.0, "y_m": LANE[5], "speed_mps": 15.0},
                            {"id": 4, "x_m": 70.0, "y_m": LANE[5], "speed_mps": 25.0},
                            {"id": 5, "x_m": 100.0, "y_m": LANE[4], "speed_mps": 15.0}], 70)
    egos = [1, 3, 5]
    human = run_model(frame, Model("human", "expert", deterministic=True), egos, 1, horizon=50, progress=False)
    cv = run_model(frame, Model("cv", "policy", constant_velocity, deterministic=True), egos, 1, horizon=50,
                   progress=False)
    listed = collisions_frame(human, cv, np.array([10.0, 20.0, 30.0])).set_index("ego_id")
    assert list(listed.index) == [1, 3]
    hit = np.nan_to_num(cv.series["collision"]) > 0
    for i, ego in enumerate(egos[:2]):
        assert listed.loc[ego, "step"] == hit[i, 0].argmax() > 0
    assert listed.loc[1, "time_s"] == pytest.approx(10.0 + 0.1 * listed.loc[1, "step"])
    assert (listed.loc[1, "kind"], listed.loc[1, "leader_id"]) == ("rear_end", 2)
    assert listed.loc[1, "leader_gap_m"] <= 0 < listed.loc[3, "leader_gap_m"]
    # constant velocity is this recording: the ego is on its human's track when the follower hits it
    assert listed.loc[3, "kind"] == "hit_on_track" and abs(listed.loc[3, "ahead_of_human_m"]) < 0.1
    assert listed.loc[3, "speed_mps"] == pytest.approx(listed.loc[3, "human_speed_mps"], abs=0.1)
    assert (listed["model"] == "cv").all()
    # the vehicle each one overlaps, and where its recording was: 2 just ahead in the ego's lane, 4 behind
    assert listed.loc[1, "other_id"] == 2 and listed.loc[3, "other_id"] == 4
    assert listed["other_ahead_m"].isna().all() and (listed["other_lane_id"] == -1).all()  # no trajectories given
    from ngsim_gail.envs.scene import Trajectories

    placed = collisions_frame(human, cv, np.zeros(3), Trajectories(frame)).set_index("ego_id")
    assert 0.0 < placed.loc[1, "other_ahead_m"] <= 4.6 + 0.1 and -4.6 - 0.1 <= placed.loc[3, "other_ahead_m"] < 0.0
    assert placed.loc[1, "other_lane_id"] == placed.loc[1, "lane_id"] and placed.loc[3, "other_lane_id"] == \
        placed.loc[3, "lane_id"]
    none = replace(cv, series={**cv.series, "collision": np.zeros_like(cv.series["collision"])})
    empty = collisions_frame(human, none, np.zeros(3))
    assert empty.empty and list(empty.columns) == list(COLLISION_COLUMNS)


def test_horizon_shorter_than_five_seconds_is_refused(study_parquet, tmp_path):
    traj = load_trajectories(study_parquet)
    cfg = EvalConfig(str(study_parquet), (1,), rollouts=1, horizon=30)
    with pytest.raises(NgsimInputError, match="shorter than the longest RWSE horizon"):
        evaluate(traj, [], cfg, tmp_path, progress=False)


def test_a_model_that_does_not_pickle_is_refused_by_name(study_parquet):
    from ngsim_gail.ngsim.rollouts import run_model

    traj = load_trajectories(study_parquet)
    local = Model("local", "policy", lambda obs: np.zeros(2, np.float32), deterministic=True)
    with pytest.raises(TypeError, match="model local: its act and driver must pickle"):
        run_model(traj, local, eligible_vehicles(traj, 50)[:1].tolist(), 1, horizon=50, progress=False)


def test_model_names_must_be_distinct_and_not_the_reference(study_parquet, tmp_path):
    traj = load_trajectories(study_parquet)
    cfg = EvalConfig(str(study_parquet), (1,), rollouts=1, horizon=50)
    for models in ([Model("human", "sumo")], [Model("a", "sumo"), Model("a", "sumo")]):
        with pytest.raises(NgsimInputError, match="distinct and not 'human'"):
            evaluate(traj, models, cfg, tmp_path, progress=False)


def veer_left(obs):
    """A driver model's act (module-level: it is sent to SUMO's worker process)."""
    return np.array([0.0, 0.3], np.float32)


def test_rollouts_run_through_events_unless_told_to_stop_there(study_parquet):
    from ngsim_gail.ngsim.evaluate import model_metrics
    from ngsim_gail.ngsim.rollouts import run_model

    traj = load_trajectories(study_parquet)
    first_lane = pd.read_parquet(study_parquet).sort_values("frame").groupby("vehicle_id")["lane"].first()
    # 5 s of veering left takes the ego's centre off the road from lanes 1-5; from lane 6 it ends just inside
    ids = [i for i in eligible_vehicles(traj, 50).tolist() if first_lane[i] <= 5][:2]
    assert len(ids) == 2
    veer = Model("veer-left", "policy", veer_left, deterministic=True)
    through = run_model(traj, veer, ids, 1, horizon=50, progress=False)
    stopped = run_model(traj, veer, ids, 1, horizon=50, progress=False, terminate_on_events=True)
    assert (through.steps == 50).all() and (through.end == "horizon").all()
    assert set(stopped.end[:, 0]) <= {"collision", "offroad"} and (stopped.steps < 50).all()
    first = stopped.steps[:, 0]  # where the stopped rollouts ended: the same event there, and driven on
    assert all(through.series[stopped.end[i, 0]][i, 0, first[i]] == 1.0 for i in range(len(ids)))
    assert (through.series["offroad"][:, 0, -1] == 1.0).all() and np.isfinite(through.series["x_m"]).all()
    assert np.isnan(stopped.series["x_m"][0, 0, first[0] + 1:]).all()
    human = run_model(traj, Model("human", "expert", deterministic=True), ids, 1, horizon=50, progress=False)
    row = model_metrics(human, through)
    assert row["offroad_rate"] == 1.0 and 0 < row["offroad_duration"] < 1.0
    assert np.isfinite(row["rwse_position_5s"])  # measured on every rollout, not only on survivors
    assert np.isnan(model_metrics(human, stopped)["rwse_position_5s"])


def test_a_collision_counts_as_into_the_leader_only_when_the_ego_drove_into_it():
    from env_fixtures import LANE

    from ngsim_gail.envs.scenes import straight_scene
    from ngsim_gail.ngsim.evaluate import into_leader
    from ngsim_gail.ngsim.rollouts import run_model

    # ego 1 holds 25 m/s behind a 15 m/s leader; ego 3 holds 15 m/s ahead of a replayed 25 m/s follower
    frame = straight_scene([{"id": 1, "x_m": 60.0, "y_m": LANE[2], "speed_mps": 25.0},
                            {"id": 2, "x_m": 100.0, "y_m": LANE[2], "speed_mps": 15.0},
                            {"id": 3, "x_m": 100.0, "y_m": LANE[5], "speed_mps": 15.0},
                            {"id": 4, "x_m": 70.0, "y_m": LANE[5], "speed_mps": 25.0}], 70)
    rs = run_model(frame, Model("cv", "policy", constant_velocity, deterministic=True), [1, 3], 1, horizon=50,
                   progress=False)
    collided = np.nan_to_num(rs.series["collision"]).max(axis=-1) > 0
    assert collided.tolist() == [[True], [True]]
    assert into_leader(rs.series).tolist() == [[True], [False]]
