"""Bad input: clear errors naming the scene, vehicle and time; SUMO always released; the env
can be reset after an error."""

import libsumo
import numpy as np
import pandas as pd
import pytest
from env_fixtures import LANE, three_car_scene

from ngsim_gail.envs import SceneError, SimulationError, SumoStartError
from ngsim_gail.envs import sumo as sumo_session
from ngsim_gail.envs.env import NgsimI80Env
from ngsim_gail.envs.scenes import straight_scene

ZERO = np.zeros(2, dtype=np.float32)


def test_unknown_ego_id():
    with NgsimI80Env(three_car_scene(), ego_id=999) as env:
        with pytest.raises(SceneError, match=r"ego vehicle 999 is not in the data"):
            env.reset(seed=0)


def test_window_without_frames():
    with NgsimI80Env(three_car_scene(), ego_id=1, t_start_s=500.0) as env:
        with pytest.raises(SceneError, match=r"window t=\[500.0, 510.0\] s holds no frames"):
            env.reset(seed=0)


def test_ego_recording_shorter_than_the_horizon():
    with NgsimI80Env(three_car_scene(n_frames=30), ego_id=1, horizon=100) as env:
        with pytest.raises(SceneError, match=r"ego vehicle 1 is recorded at 30 of the 101 frames"):
            env.reset(seed=0)


def test_ego_starting_off_the_network():
    scene = straight_scene([{"id": 5, "x_m": 100.0, "y_m": 6.0}], 30)  # 6 m left of the road
    with NgsimI80Env(scene, ego_id=5, horizon=10) as env:
        with pytest.raises(SceneError, match=r"ego vehicle 5 starts off the network at t=0.0 s"):
            env.reset(seed=0)


def test_background_vehicle_off_the_network_is_named_with_its_time():
    scene = straight_scene([{"id": 1, "x_m": 100.0, "y_m": LANE[3]},
                            {"id": 7, "x_m": 200.0, "y_m": -40.0, "first": 4, "frames": 10}], 30)
    with NgsimI80Env(scene, ego_id=1, horizon=10) as env:
        with pytest.raises(SceneError, match=r"vehicle 7 is .* m off the network at t=0.4 s"):
            env.reset(seed=0)


def test_parquet_without_the_needed_columns(tmp_path):
    path = tmp_path / "broken.parquet"
    three_car_scene().drop(columns=["heading_rad", "width_m"]).to_parquet(path)
    with pytest.raises(SceneError, match=r"broken.parquet: missing column\(s\) \['heading_rad', 'width_m'\]"):
        NgsimI80Env(path)
    not_parquet = tmp_path / "notes.parquet"
    not_parquet.write_text("vehicle_id,frame\n1,2\n")
    with pytest.raises(SceneError, match="notes.parquet: not a readable Parquet file"):
        NgsimI80Env(not_parquet)
    with pytest.raises(SceneError, match="no such trajectory file"):
        NgsimI80Env(tmp_path / "absent.parquet")


def test_missing_values_and_sizes_in_the_data():
    df = three_car_scene()
    df.loc[(df["vehicle_id"] == 2) & (df["frame"] == 3), "x_m"] = np.nan
    with pytest.raises(SceneError, match=r"vehicle 2 at t=0.3.* s, column\(s\) \['x_m'\]"):
        NgsimI80Env(df)
    df = three_car_scene()
    df.loc[df["vehicle_id"] == 3, "length_m"] = 0.0
    with pytest.raises(SceneError, match="vehicle 3 has length_m = 0.0"):
        NgsimI80Env(df)


@pytest.mark.parametrize("action, message", [
    ([np.nan, 0.0], "is not finite"),
    ([0.0, np.inf], "is not finite"),
    ([6.0, 0.0], "outside the bounds"),
    ([0.0, -0.7], "outside the bounds"),
    ([1.0, 0.0, 0.0], "must have shape"),
])
def test_bad_actions_are_refused_and_lose_nothing(action, message):
    with NgsimI80Env(three_car_scene(), ego_id=1, horizon=20) as env:
        env.reset(seed=0)
        env.step(ZERO)
        with pytest.raises(ValueError, match=rf"scene .*ego 1.* at t=0.1 s .*{message}|{message}"):
            env.step(np.array(action))
        obs, _, term, trunc, info = env.step(ZERO)  # the episode goes on from where it was
        assert info["step"] == 2 and not (term or trunc)


def test_sumo_failing_to_start_is_reported_and_released():
    with NgsimI80Env(three_car_scene(), ego_id=1, horizon=5, sumo_options=["--no-such-option", "1"]) as env:
        with pytest.raises(SumoStartError, match="no-such-option"):
            env.reset(seed=0)
        assert sumo_session._owner is None
    with NgsimI80Env(three_car_scene(), ego_id=1, horizon=5) as env:  # SUMO starts again afterwards
        env.reset(seed=0)
        env.step(ZERO)


def test_sumo_failing_to_place_a_vehicle_names_it(traffic, tmp_path):
    # an extra route file already holds a vehicle "2": SUMO refuses to add the recorded one
    routes = tmp_path / "clash.rou.xml"
    routes.write_text('<routes><route id="r" edges="i80_up i80_merge i80_main i80_down"/>'
                      '<vehicle id="2" route="r" depart="0"/></routes>')
    with NgsimI80Env(three_car_scene(), ego_id=1, horizon=10, sumo_options=["--route-files", str(routes)]) as env:
        with pytest.raises(SimulationError, match=r"scene .*ego 1 t0=0.0s: SUMO failed on vehicle 2 at t=0.0 s"):
            env.reset(seed=0)
        env.sumo_options = []  # fixed: the same env resets fine
        env.reset(seed=0)
        env.step(ZERO)


def test_vanished_vehicle_is_an_error_and_reset_works_afterwards(traffic):
    with NgsimI80Env(traffic, horizon=20, driver="expert") as env:
        env.reset(seed=0)
        env.step(ZERO)
        victim = env.scene.bg.ids[env.scene.bg.step_rows[2]][0]
        libsumo.vehicle.remove(victim)  # as if SUMO had dropped it
        with pytest.raises(SimulationError, match=rf"SUMO failed on vehicle {victim} at t=0.2 s"):
            env.step(ZERO)
        with pytest.raises(RuntimeError, match="call reset"):
            env.step(ZERO)
        env.reset(seed=0)
        for _ in range(20):
            _, _, term, trunc, _ = env.step(ZERO)
        assert trunc or term


def test_close_always_releases_sumo():
    env = NgsimI80Env(three_car_scene(), ego_id=1, horizon=5)
    env.reset(seed=0)
    env.close()
    env.close()  # idempotent
    assert sumo_session._owner is None
    with pytest.raises(libsumo.FatalTraCIError if hasattr(libsumo, "FatalTraCIError") else Exception):
        libsumo.simulation.getTime()
    env.reset(seed=0)  # a closed env can start again
    env.close()


def test_a_second_env_in_the_same_process_takes_sumo_over_loudly():
    a = NgsimI80Env(three_car_scene(), ego_id=1, horizon=5)
    b = NgsimI80Env(three_car_scene(), ego_id=1, horizon=5)
    try:
        a.reset(seed=0)
        b.reset(seed=0)
        with pytest.raises(RuntimeError, match="took over libsumo"):
            a.step(ZERO)
        b.step(ZERO)
    finally:
        a.close()
        b.close()
    assert sumo_session._owner is None


def test_duplicate_rows_and_gaps_in_a_recording():
    df = three_car_scene()
    with pytest.raises(SceneError, match="vehicle 2 has two rows at t=0.5 s"):
        NgsimI80Env(pd.concat([df, df[(df["vehicle_id"] == 2) & (df["frame"] == 5)]]))
    gap = df[~((df["vehicle_id"] == 3) & df["frame"].between(4, 6))]
    with NgsimI80Env(gap, ego_id=1, horizon=10) as env:
        with pytest.raises(SceneError, match=r"vehicle 3 is missing between t=0.3 s and t=0.7 s"):
            env.reset(seed=0)


def test_a_sumo_teleport_is_an_error_not_silent():
    # with SUMO's jam teleport switched back on (1 s), the stopped ego gets teleported by SUMO
    scene = straight_scene([{"id": 1, "x_m": 150.0, "y_m": LANE[6], "speed_mps": 0.0},
                            {"id": 2, "x_m": 130.0, "y_m": LANE[6], "speed_mps": 5.0}], 40)
    with NgsimI80Env(scene, ego_id=1, horizon=30, background="reactive",
                     sumo_options=["--time-to-teleport", "1"]) as env:
        env.reset(seed=0)
        with pytest.raises(SimulationError, match=r"SUMO teleported \['ego'\] at t=1.1 s"):
            for _ in range(30):
                env.step(ZERO)


def test_action_bounds_are_configurable_and_checked():
    with NgsimI80Env(three_car_scene(), ego_id=1, horizon=5, accel_bounds_mps2=(-3.0, 2.0),
                     turn_rate_bounds_radps=(-0.1, 0.1)) as env:
        assert env.action_space.low.tolist() == pytest.approx([-3.0, -0.1])
        env.reset(seed=0)
        with pytest.raises(ValueError, match=r"accel_mps2 in \[-3.0, 2.0\]"):
            env.step(np.array([2.5, 0.0]))
    with pytest.raises(ValueError, match="low < high"):
        NgsimI80Env(three_car_scene(), accel_bounds_mps2=(1.0, -1.0))
