"""The env's parts as data: driver and background objects, the ego_ids draw, the position
error in ``info`` and the feature index, in real SUMO."""

import numpy as np
import pandas as pd
import pytest
from env_fixtures import LANE, three_car_scene

from ngsim_gail.envs import (
    BACKGROUNDS,
    DRIVERS,
    FEATURE_INDEX,
    FEATURE_NAMES,
    ExpertDriver,
    PolicyDriver,
    ReactiveBackground,
    ReplayBackground,
    SceneError,
    SumoDriver,
    feature_index,
    feature_names,
)
from ngsim_gail.envs.drivers import EgoState
from ngsim_gail.envs.env import NgsimI80Env
from ngsim_gail.envs.features import FEATURE_GROUPS
from ngsim_gail.envs.scenes import straight_scene

ZERO = np.zeros(2, dtype=np.float32)


@pytest.mark.parametrize("n_beams", [20, 7])
def test_feature_index_covers_every_feature_exactly_once(n_beams):
    names, index = feature_names(n_beams), feature_index(n_beams)
    groups = [index[g] for g in FEATURE_GROUPS]
    covered = np.concatenate([np.arange(len(names))[s] for s in groups])
    assert covered.tolist() == list(range(len(names)))
    assert FEATURE_GROUPS == ("core", "beam_range", "beam_range_rate", "flags", "road")
    assert set(index) == set(names) | set(FEATURE_GROUPS)
    for i, name in enumerate(names):
        assert index[name] == slice(i, i + 1)
    assert names[index["beam_range"]][0] == "beam0_range_m" and names[index["flags"]] == ["collision", "offroad",
                                                                                          "reversing"]
    assert names[index["road"]] == ["lane_end_m"] and len(names) == 8 + 2 * n_beams + 3 + 1
    assert tuple(feature_names()) == FEATURE_NAMES and feature_index() == FEATURE_INDEX


def test_drivers_and_backgrounds_by_string_and_by_instance():
    for name, cls in DRIVERS.items():
        with NgsimI80Env(three_car_scene(), ego_id=1, horizon=5, driver=name) as env:
            assert type(env.driver) is cls and env.driver.name == name
    for name, cls in BACKGROUNDS.items():
        with NgsimI80Env(three_car_scene(), ego_id=1, horizon=5, background=name) as env:
            assert type(env.background) is cls and env.background.name == name
    assert set(DRIVERS.values()) == {PolicyDriver, ExpertDriver, SumoDriver}
    assert set(BACKGROUNDS.values()) == {ReplayBackground, ReactiveBackground}
    runs = []
    for driver, background in (("expert", "replay"), (ExpertDriver(), ReplayBackground())):
        with NgsimI80Env(three_car_scene(), ego_id=1, horizon=10, driver=driver, background=background) as env:
            obs = [env.reset(seed=0)[0]] + [env.step(ZERO)[0] for _ in range(10)]
        runs.append(np.array(obs))
    np.testing.assert_array_equal(runs[0], runs[1])
    with pytest.raises(ValueError, match=r"driver must be one of \('policy', 'expert', 'sumo'\)"):
        NgsimI80Env(three_car_scene(), driver="human")
    with pytest.raises(ValueError, match=r"background must be one of \('replay', 'reactive'\)"):
        NgsimI80Env(three_car_scene(), background=ReplayBackground)


class CreepDriver(PolicyDriver):
    """A user driver: the ego creeps along +x at 1 m/s whatever the action."""

    name = "creep"

    def next_pose(self, ego, scene, k, action):
        return EgoState(ego.x + 0.1, ego.y, 0.0, 1.0, np.zeros(2))


def test_a_driver_of_ones_own_drives_the_ego():
    with NgsimI80Env(three_car_scene(), ego_id=1, horizon=10, driver=CreepDriver()) as env:
        _, info0 = env.reset(seed=0)
        for _ in range(10):
            obs, _, _, _, info = env.step(ZERO)
        assert info["ego_x_m"] == pytest.approx(info0["ego_x_m"] + 1.0)
        assert obs[FEATURE_INDEX["speed_mps"]][0] == pytest.approx(1.0)


def _five_cars(n_frames=40):
    return straight_scene([{"id": i, "x_m": 60.0 + 30.0 * i, "y_m": LANE[1 + i % 5]} for i in range(1, 6)],
                          n_frames)


def test_ego_ids_draw_reproducibly_and_only_among_the_given_ids():
    def draws(seed, n=12):
        with NgsimI80Env(_five_cars(), horizon=5, driver="expert", ego_ids=[2, 4, 5]) as env:
            first = env.reset(seed=seed)[1]["ego_id"]
            return [first] + [env.reset()[1]["ego_id"] for _ in range(n - 1)]

    a, b, c = draws(0), draws(0), draws(1)
    assert a == b and a != c
    assert set(a) | set(c) == {2, 4, 5}
    with NgsimI80Env(_five_cars(), horizon=5, ego_ids=[2, 4, 5]) as env:
        assert env.reset(seed=0, options={"ego_id": 1})[1]["ego_id"] == 1  # options override
    with NgsimI80Env(_five_cars(), ego_id=3, horizon=5, ego_ids=[2, 4, 5]) as env:
        assert {env.reset(seed=s)[1]["ego_id"] for s in range(4)} == {3}  # so does ego_id


def test_bad_ego_ids_are_refused_with_the_reason():
    df = straight_scene([{"id": 1, "x_m": 100.0, "y_m": LANE[3]},
                         {"id": 2, "x_m": 150.0, "y_m": LANE[2], "frames": 8},
                         {"id": 3, "x_m": 200.0, "y_m": LANE[4]},
                         {"id": 4, "x_m": 100.0, "y_m": 1.0}], 30)   # 1 m left of the road
    df = df[~((df["vehicle_id"] == 3) & (df["frame"] == 12))]
    with pytest.raises(SceneError, match=r"ego id\(s\) \[99\] absent from the data \(ids range 1..4\)"):
        NgsimI80Env(df, horizon=10, ego_ids=[1, 99])
    with pytest.raises(SceneError, match=r"vehicle 2 is too short for the horizon: 8 frames"):
        NgsimI80Env(df, horizon=10, ego_ids=[2])
    with pytest.raises(SceneError, match=r"vehicle 3 has missing frames \(29 of 30"):
        NgsimI80Env(df, horizon=10, ego_ids=[3])
    with pytest.raises(SceneError, match=r"vehicle 4 does not start on a drivable lane"):
        NgsimI80Env(df, horizon=10, ego_ids=[4])
    with pytest.raises(SceneError, match=r"vehicle 2 is not recorded at every one of the 11 frames from t=1.0 s"):
        NgsimI80Env(df, horizon=10, t_start_s=1.0, ego_ids=[1, 2])
    with pytest.raises(SceneError, match="no ego vehicle given"):
        NgsimI80Env(df, horizon=10, ego_ids=[])


def test_position_error_is_zero_for_the_expert_in_replay_and_the_distance_otherwise():
    with NgsimI80Env(three_car_scene(), ego_id=1, horizon=20, driver="expert") as env:
        infos = [env.reset(seed=0)[1]] + [env.step(ZERO)[4] for _ in range(20)]
    assert all(i["position_error_m"] == 0.0 for i in infos)
    with NgsimI80Env(three_car_scene(), ego_id=1, horizon=20, driver="policy") as env:
        infos = [env.reset(seed=0)[1]] + [env.step(np.array([-1.0, 0.0], np.float32))[4] for _ in range(20)]
    for i in infos:
        assert i["position_error_m"] == pytest.approx(np.hypot(i["ego_x_m"] - i["recorded_x_m"],
                                                               i["ego_y_m"] - i["recorded_y_m"]))
    assert infos[0]["position_error_m"] == 0.0 and infos[-1]["position_error_m"] > 1.0


def test_test_scenes_derive_acceleration_by_the_pipelines_central_differences():
    from ngsim_gail.envs.scenes import complete_schema

    t = np.arange(30) * 0.1
    speed = 10.0 + 0.5 * t ** 2                      # dv/dt = t, exactly by central differences
    df = complete_schema(pd.DataFrame({"vehicle_id": 1, "frame": np.arange(30), "x_m": 100.0 + 10.0 * t,
                                       "y_m": LANE[2] - 1.83, "heading_rad": 0.0, "speed_mps": speed,
                                       "length_m": 4.6, "width_m": 1.8, "v_class": 2}))
    np.testing.assert_allclose(df["accel_mps2"].to_numpy()[1:-1], t[1:-1], atol=1e-9)
    assert (df["lane"] == 3).all()                  # on the line between lanes 2 and 3: lane 3
