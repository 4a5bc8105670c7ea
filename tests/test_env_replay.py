"""Replay, drivers, determinism, Gymnasium compliance, rendering and FCD export in real SUMO."""

import gymnasium as gym
import libsumo
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import ngsim_gail.envs  # noqa: F401  (registers NgsimI80-v0)
from ngsim_gail.envs import FEATURE_INDEX, read_fcd
from ngsim_gail.envs.env import EGO, NgsimI80Env
from ngsim_gail.envs.episode import start_episode, warm_up
from ngsim_gail.envs.scene import SceneError


def busy_ego(df, horizon):
    """An ego recorded over the whole window from frame 0, in the thick of the traffic."""
    first = df.groupby("vehicle_id")["frame"].agg(["min", "max"])
    ok = first[(first["min"] == 0) & (first["max"] >= horizon)].index
    start = df[(df["frame"] == 0) & df["vehicle_id"].isin(ok) & df["x_m"].between(150, 400)]
    return int(start["vehicle_id"].iloc[0])


def test_replay_places_every_vehicle_exactly_and_inserts_and_removes_on_time(traffic):
    ego = busy_ego(traffic, 40)
    with NgsimI80Env(traffic, ego_id=ego, t_start_s=0.0, horizon=40, driver="expert") as env:
        env.reset(seed=0)
        scene = env.scene
        assert scene.n_background > 100
        assert sum(map(len, scene.bg.enter[1:])) > 0 and sum(map(len, scene.bg.leave)) > 0
        for k in range(1, 41):
            _, _, term, trunc, info = env.step(np.zeros(2, dtype=np.float32))
            rows = scene.bg.step_rows[k]
            present = set(libsumo.vehicle.getIDList())
            assert present == set(scene.bg.ids[rows]) | {EGO}
            pos = np.array([libsumo.vehicle.getPosition(v) for v in scene.bg.ids[rows]])
            np.testing.assert_allclose(pos[:, 0], scene.bg.x[rows], atol=1e-9)
            np.testing.assert_allclose(pos[:, 1], scene.bg.y[rows], atol=1e-9)
            assert info["ego_x_m"] == info["recorded_x_m"] and info["ego_y_m"] == info["recorded_y_m"]
            assert libsumo.vehicle.getPosition(EGO) == pytest.approx((info["ego_x_m"], info["ego_y_m"]))
        assert trunc and not term


def test_policy_fed_the_expert_actions_reproduces_speed_and_heading(traffic):
    ego = busy_ego(traffic, 30)
    with NgsimI80Env(traffic, ego_id=ego, t_start_s=0.0, horizon=30, driver="expert") as env:
        _, info = env.reset(seed=0)
        actions = [info["expert_action"]]
        for _ in range(29):
            _, _, _, _, info = env.step(np.zeros(2, dtype=np.float32))
            actions.append(info["expert_action"])
        recorded = env.scene
    with NgsimI80Env(traffic, ego_id=ego, t_start_s=0.0, horizon=30, driver="policy") as env:
        env.reset(seed=0)
        for k, a in enumerate(actions, start=1):
            _, _, term, _, info = env.step(np.clip(a, env.action_space.low, env.action_space.high))
            assert info["ego_speed_mps"] == pytest.approx(recorded.ego_speed[k], abs=1e-6)
            assert info["ego_heading_rad"] == pytest.approx(recorded.ego_heading[k], abs=1e-6)
        # positions follow within a few centimetres (the recording's displacement vs. v' dt)
        assert abs(info["ego_x_m"] - info["recorded_x_m"]) < 0.5


def test_sumo_driver_moves_the_ego_by_its_own_model(traffic):
    ego = busy_ego(traffic, 30)
    with NgsimI80Env(traffic, ego_id=ego, t_start_s=0.0, horizon=30, driver="sumo") as env:
        _, info0 = env.reset(seed=0)
        xs = []
        for _ in range(30):
            obs, _, term, trunc, info = env.step(np.zeros(2, dtype=np.float32))
            xs.append(info["ego_x_m"])
            assert libsumo.vehicle.getPosition(EGO) == pytest.approx((info["ego_x_m"], info["ego_y_m"]))
            if term or trunc:
                break
        assert np.all(np.diff(xs) >= 0) and xs[-1] > info0["ego_x_m"]
        assert np.isfinite(info["ego_action"]).all()


def test_reactive_background_is_driven_by_sumo(traffic):
    ego = busy_ego(traffic, 30)
    with NgsimI80Env(traffic, ego_id=ego, t_start_s=0.0, horizon=30, background="reactive") as env:
        obs, _ = env.reset(seed=0)
        scene = env.scene
        for _ in range(30):
            obs, _, term, trunc, _ = env.step(np.zeros(2, dtype=np.float32))
            if term or trunc:
                break
        rows = scene.bg.step_rows[env._k]
        ids = [v for v in scene.bg.ids[rows] if v in set(libsumo.vehicle.getIDList())]
        assert len(ids) > 50
        assert libsumo.vehicle.getSpeedMode(ids[0]) != 0  # SUMO's own model, not replay
        pos = np.array([libsumo.vehicle.getPosition(v) for v in ids])
        rec = {v: (x, y) for v, x, y in zip(scene.bg.ids[rows], scene.bg.x[rows], scene.bg.y[rows])}
        err = np.abs(pos - np.array([rec[v] for v in ids]))
        assert err.max() > 0.01  # they drive themselves: not pinned to the recording
        assert (obs[FEATURE_INDEX["beam_range"]] < 100).sum() > 3  # the lidar sees them


def test_same_seed_same_episode_and_different_seed_other_ego(traffic_parquet):
    def episode(seed):
        with gym.make("NgsimI80-v0", trajectories=traffic_parquet, horizon=15) as env:
            obs, info = env.reset(seed=seed)
            out = [obs]
            rng = np.random.default_rng(seed)
            for _ in range(15):
                obs, _, term, trunc, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32) * [2.0, 0.05])
                out.append(obs)
                if term or trunc:
                    break
            return info["ego_id"], np.array(out)
    ego_a, a = episode(7)
    ego_b, b = episode(7)
    assert ego_a == ego_b and np.array_equal(a, b)
    others = {episode(s)[0] for s in (1, 2, 3)}
    assert len(others | {ego_a}) > 1


def test_gymnasium_env_checker_passes(traffic_parquet):
    env = gym.make("NgsimI80-v0", trajectories=traffic_parquet, horizon=20, render_mode="rgb_array")
    try:
        check_env(env.unwrapped, skip_render_check=False)
    finally:
        env.close()


def test_render_draws_a_top_down_frame(traffic):
    ego = busy_ego(traffic, 10)
    with NgsimI80Env(traffic, ego_id=ego, t_start_s=0.0, horizon=10, render_mode="rgb_array") as env:
        env.reset(seed=0)
        env.step(np.zeros(2, dtype=np.float32))
        frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    red = (frame[..., 0] > 200) & (frame[..., 1] < 90) & (frame[..., 2] < 90)
    green = (frame[..., 1] > 150) & (frame[..., 0] < 120)
    grey = (np.abs(frame[..., 0].astype(int) - 176) < 6) & (np.abs(frame[..., 2].astype(int) - 197) < 6)
    assert red.sum() > 50 and green.sum() > 50 and grey.sum() > 500  # ego, beams, other vehicles


@pytest.mark.parametrize("suffix", [".xml", ".csv", ".parquet"])
def test_fcd_output_holds_ego_and_background_as_replayed(traffic, tmp_path, suffix):
    ego = busy_ego(traffic, 20)
    path = tmp_path / f"fcd{suffix}"
    with NgsimI80Env(traffic, ego_id=ego, t_start_s=0.0, horizon=20, driver="expert", fcd_output=path) as env:
        env.reset(seed=0)
        for _ in range(20):
            env.step(np.zeros(2, dtype=np.float32))
        assert not path.exists()  # SUMO still writes to a temporary file
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]
    fcd = read_fcd(path)
    assert set(fcd.columns) >= {"time_s", "vehicle_id", "x_m", "y_m", "heading_rad", "speed_mps", "lane_id"}
    assert fcd["time_s"].min() == 0.0 and fcd["time_s"].max() == pytest.approx(2.0)
    rec = traffic[traffic["frame"] <= 20].assign(vehicle_id=lambda d: d["vehicle_id"].astype(str))
    rec.loc[rec["vehicle_id"] == str(ego), "vehicle_id"] = EGO
    rec = rec.assign(time_s=np.round(rec["time_s"], 3))
    merged = fcd.merge(rec, on=["time_s", "vehicle_id"], suffixes=("", "_rec"))
    assert len(merged) == len(fcd) == len(rec)
    # SUMO writes positions rounded to 0.01 m
    assert np.abs(merged["x_m"] - merged["x_m_rec"]).max() <= 0.006
    assert np.abs(merged["y_m"] - merged["y_m_rec"]).max() <= 0.006


def test_fcd_episode_field_numbers_the_files(traffic, tmp_path):
    ego = busy_ego(traffic, 5)
    with NgsimI80Env(traffic, ego_id=ego, t_start_s=0.0, horizon=5, fcd_output=tmp_path / "ep{episode}.xml") as env:
        for _ in range(2):
            env.reset(seed=0)
            for _ in range(5):
                env.step(np.zeros(2, dtype=np.float32))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ep0.xml", "ep1.xml"]
    assert read_fcd(tmp_path / "ep1.xml")["time_s"].nunique() == 6


def test_random_ego_fits_a_given_window(traffic):
    with NgsimI80Env(traffic, t_start_s=3.0, horizon=40, driver="expert") as env:
        for seed in range(3):
            _, info = env.reset(seed=seed)
            assert info["time_s"] == pytest.approx(3.0) and env.scene.t0_s == pytest.approx(3.0)
            rec = traffic[traffic["vehicle_id"] == info["ego_id"]]
            assert rec["time_s"].min() <= 3.0 + 1e-9 and rec["time_s"].max() >= 7.0 - 1e-9


def test_a_warm_up_replays_the_recording_then_hands_the_ego_over(traffic):
    ego, warm, horizon = busy_ego(traffic, 50), 20, 30
    with NgsimI80Env(traffic, ego_id=ego, t_start_s=0.0, horizon=warm + horizon, driver="expert") as env:
        recorded = [env.reset(seed=0)[0]]
        recorded += [env.step(np.zeros(2, dtype=np.float32))[0] for _ in range(warm)]
    for driver in ("policy", "sumo"):
        with NgsimI80Env(traffic, ego_id=ego, t_start_s=0.0, horizon=horizon, driver=driver,
                         warm_up_steps=warm) as env:
            obs, info = env.reset(seed=0)
            # the hand-over step's observation and the warm-up's are the recording's own
            np.testing.assert_allclose(info["warm_up_obs"], np.stack(recorded[:warm]), atol=1e-9)
            np.testing.assert_allclose(obs, recorded[warm], atol=1e-6)
            assert info["step"] == warm and info["time_s"] == pytest.approx(warm * 0.1)
            assert info["position_error_m"] == 0.0
            # SUMO's own models take the ego over at its recorded speed, not from a standstill
            assert libsumo.vehicle.getSpeed(EGO) == pytest.approx(info["recorded_speed_mps"], abs=0.05)
            steps, done = 0, False
            while not done:
                _, _, term, trunc, info = env.step(np.zeros(2, dtype=np.float32))
                steps, done = steps + 1, term or trunc
            assert trunc and steps == horizon and info["step"] == warm + horizon


def test_a_warm_up_needs_a_recording_that_covers_it_and_a_whole_number_of_steps(traffic):
    first = traffic.groupby("vehicle_id")["frame"].agg(["min", "max"])
    short = int(first[(first["max"] - first["min"]).between(40, 60)].index[0])
    with NgsimI80Env(traffic, ego_id=short, horizon=30, warm_up_steps=40) as env:
        with pytest.raises(SceneError, match=f"ego vehicle {short} is recorded at"):
            env.reset(seed=0)
    with pytest.raises(SceneError, match=f"vehicle {short} is too short for the horizon"):
        NgsimI80Env(traffic, ego_ids=[short], horizon=30, warm_up_steps=40)
    for bad in (-1, 1.5, True, "2"):
        with pytest.raises(ValueError, match="warm_up_steps must be a whole number of steps >= 0"):
            NgsimI80Env(traffic, horizon=30, warm_up_steps=bad)


def test_a_driver_with_memory_reads_the_warm_up_and_one_without_is_not_called():
    class Remembering:
        def __init__(self):
            self.seen = []

        def reset(self):
            self.seen = []

        def __call__(self, obs):
            self.seen.append(obs)
            return np.zeros(2)

    observations = np.arange(12.0).reshape(4, 3)
    driver = Remembering()
    start_episode(driver)
    warm_up(driver, observations)
    np.testing.assert_array_equal(np.stack(driver.seen), observations)
    calls = []
    warm_up(lambda obs: calls.append(obs), observations)  # no memory: nothing to read it
    warm_up(driver, None)  # no warm-up
    assert calls == [] and len(driver.seen) == 4
