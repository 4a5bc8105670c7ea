"""Table 4.1 features on hand-built scenes, in real SUMO."""

import numpy as np
import pytest
import shapely
from env_fixtures import LANE, three_car_scene

from ngsim_gail.envs import FEATURE_INDEX, FEATURE_NAMES, geometry
from ngsim_gail.envs.env import NgsimI80Env
from ngsim_gail.envs.parallel import NgsimI80ParallelEnv
from ngsim_gail.envs.scenes import straight_scene

F = {name: i for i, name in enumerate(FEATURE_NAMES)}


def test_feature_vector_layout():
    assert len(FEATURE_NAMES) == 52
    assert FEATURE_NAMES[:8] == ("speed_mps", "length_m", "width_m", "lane_offset_m", "relative_heading_rad",
                                 "lane_angle_rad", "left_marking_m", "right_marking_m")
    assert FEATURE_NAMES[8] == "beam0_range_m" and FEATURE_NAMES[28] == "beam0_range_rate_mps"
    assert FEATURE_NAMES[48:51] == ("collision", "offroad", "reversing")  # the last of Table 4.1's 51
    assert FEATURE_NAMES[51:] == ("lane_end_m",)


def test_core_and_beam_features_of_a_three_car_scene():
    with NgsimI80Env(three_car_scene(), ego_id=1, horizon=20) as env:
        obs, info = env.reset(seed=0)
        assert env.observation_space.contains(obs)
        assert obs[F["speed_mps"]] == pytest.approx(10.0)
        assert obs[F["length_m"]] == pytest.approx(4.6) and obs[F["width_m"]] == pytest.approx(1.8)
        assert obs[F["lane_offset_m"]] == pytest.approx(0.0, abs=1e-5)
        assert obs[F["relative_heading_rad"]] == pytest.approx(0.0, abs=1e-6)
        assert obs[F["lane_angle_rad"]] == pytest.approx(0.0, abs=1e-6)
        assert obs[F["left_marking_m"]] == pytest.approx(1.83) and obs[F["right_marking_m"]] == pytest.approx(1.83)
        # beam 0 (ahead): from the ego's centre (97.7) to the leader's rear bumper (125.4)
        assert obs[F["beam0_range_m"]] == pytest.approx(27.7, abs=1e-4)
        assert obs[F["beam0_range_rate_mps"]] == pytest.approx(2.0, abs=1e-5)
        # beam 5 (left, 90 deg): the neighbour's right side, 3.66 - 0.9 m away
        assert obs[F["beam5_range_m"]] == pytest.approx(2.76, abs=1e-4)
        assert obs[F["beam5_range_rate_mps"]] == pytest.approx(0.0, abs=1e-6)
        assert obs[F["beam10_range_m"]] == pytest.approx(100.0)  # nothing behind
        assert obs[F["beam15_range_m"]] == pytest.approx(100.0)  # nothing to the right
        assert not obs[FEATURE_INDEX["flags"]].any()
        assert obs[F["lane_end_m"]] == pytest.approx(100.0)  # lane 3 leads on to the exit
        assert info["lane_id"] == 3 and info["leader_id"] == 2
        assert info["leader_gap_m"] == pytest.approx(25.4, abs=1e-6)
        # one policy step with +2 m/s^2 and no turn: speed 10.2, leader 1.8 m farther... minus ego gain
        obs, _, term, trunc, info = env.step(np.array([2.0, 0.0], dtype=np.float32))
        assert obs[F["speed_mps"]] == pytest.approx(10.2, abs=1e-5)
        assert info["ego_x_m"] == pytest.approx(100.0 + 10.2 * 0.1)
        assert obs[F["beam0_range_m"]] == pytest.approx(27.7 + 1.2 - 1.02, abs=1e-4)
        assert obs[F["beam0_range_rate_mps"]] == pytest.approx(12.0 - 10.2, abs=1e-4)
        assert not (term or trunc)


def test_lane_offset_and_relative_heading_signs():
    # ego 0.5 m left of the lane-3 centre, heading 0.05 rad to the left
    scene = straight_scene([{"id": 1, "x_m": 100.0, "y_m": LANE[3] + 0.5, "speed_mps": 10.0, "heading_rad": 0.05}], 30)
    with NgsimI80Env(scene, ego_id=1, horizon=10) as env:
        obs, info = env.reset(seed=0)
        centre_y = LANE[3] + 0.5 - 2.3 * np.sin(0.05)  # the box centre sits behind the front bumper
        assert obs[F["lane_offset_m"]] == pytest.approx(centre_y - LANE[3], abs=1e-5)
        assert obs[F["relative_heading_rad"]] == pytest.approx(0.05, abs=1e-6)
        assert obs[F["left_marking_m"]] == pytest.approx(1.83 - (centre_y - LANE[3]), abs=1e-5)
        assert obs[F["right_marking_m"]] == pytest.approx(1.83 + (centre_y - LANE[3]), abs=1e-5)


def test_driving_into_a_stopped_car_is_a_collision():
    scene = straight_scene([{"id": 1, "x_m": 100.0, "y_m": LANE[4], "speed_mps": 10.0},
                            {"id": 2, "x_m": 112.0, "y_m": LANE[4], "speed_mps": 0.0}], 40)
    with NgsimI80Env(scene, ego_id=1, horizon=30) as env:
        env.reset(seed=0)
        k, term = -1, False
        while not term and k < 29:
            k += 1
            obs, _, term, trunc, info = env.step(np.zeros(2, dtype=np.float32))
        assert term and obs[F["collision"]] == 1.0 and not obs[F["offroad"]]
        # 7.4 m from the ego's front to the stopped car's rear: hit during the 8th step
        assert k == 7
        centre = geometry.box_centres(info["ego_x_m"], info["ego_y_m"], 0.0, 4.6)
        ego = shapely.Polygon(geometry.box_corners(*centre, 0.0, 4.6, 1.8))
        other = shapely.Polygon(geometry.box_corners(112.0 - 2.3, LANE[4], 0.0, 4.6, 1.8))
        assert ego.intersects(other)
        assert info["leader_gap_m"] < 0.0
        with pytest.raises(RuntimeError, match="reset"):
            env.step(np.zeros(2, dtype=np.float32))


def test_flags_without_termination_run_to_the_horizon():
    scene = straight_scene([{"id": 1, "x_m": 100.0, "y_m": LANE[4], "speed_mps": 10.0},
                            {"id": 2, "x_m": 112.0, "y_m": LANE[4], "speed_mps": 0.0}], 40)
    with NgsimI80Env(scene, ego_id=1, horizon=30, terminate_on_flags=False) as env:
        env.reset(seed=0)
        flags = []
        for _ in range(30):
            obs, _, term, trunc, _ = env.step(np.zeros(2, dtype=np.float32))
            flags.append(obs[F["collision"]])
            assert not term
        assert trunc and flags[7] == 1.0 and sum(flags) > 3  # hit at the 8th step, as above


def test_steering_off_the_left_edge_is_offroad():
    scene = straight_scene([{"id": 1, "x_m": 300.0, "y_m": LANE[1], "speed_mps": 15.0}], 60)
    with NgsimI80Env(scene, ego_id=1, horizon=50) as env:
        env.reset(seed=0)
        ys = []
        for _ in range(50):
            obs, _, term, _, info = env.step(np.array([0.0, 0.5], dtype=np.float32))
            ys.append(info["ego_y_m"])
            if term:
                break
        assert term and obs[F["offroad"]] == 1.0 and obs[F["collision"]] == 0.0
        centre_y = info["ego_y_m"] - 2.3 * np.sin(info["ego_heading_rad"])
        assert centre_y > 0.0  # the box centre crossed the left road edge (y = 0)
        assert np.all(np.diff(ys) > 0)


def test_braking_to_reverse_is_flagged():
    scene = straight_scene([{"id": 1, "x_m": 300.0, "y_m": LANE[2], "speed_mps": 1.0}], 30)
    with NgsimI80Env(scene, ego_id=1, horizon=20) as env:
        env.reset(seed=0)
        flags = []
        for _ in range(5):
            obs, _, term, _, _ = env.step(np.array([-5.0, 0.0], dtype=np.float32))
            flags.append(obs[F["reversing"]])
            if term:
                break
        # 1.0 -> 0.5 -> 0.0 -> -0.5 m/s: reversing at the third step, which ends the episode
        assert flags == [0.0, 0.0, 1.0] and term


def test_lane_angle_follows_the_curved_on_ramp():
    # a segment of the Powell Street ramp beside lane 6 (from the CAD) runs from (46.37, -29.80)
    # to (70.83, -28.18)
    angle = np.arctan2(-28.18 + 29.80, 70.83 - 46.37)
    x0, y0 = 56.0, -29.80 + (56.0 - 46.37) * np.tan(angle)
    # place the front bumper so that the box centre sits on the centre line
    fx, fy = x0 + 2.3 * np.cos(angle), y0 + 2.3 * np.sin(angle)
    scene = straight_scene([{"id": 1, "x_m": fx, "y_m": fy, "speed_mps": 0.1, "heading_rad": angle}], 20)
    with NgsimI80Env(scene, ego_id=1, horizon=5, driver="expert") as env:
        obs, info = env.reset(seed=0)
    assert obs[F["lane_angle_rad"]] == pytest.approx(angle, abs=2e-3)
    assert obs[F["relative_heading_rad"]] == pytest.approx(0.0, abs=2e-3)
    assert obs[F["lane_offset_m"]] == pytest.approx(0.0, abs=0.02)
    assert info["lane_id"] == 7 and not obs[F["offroad"]]


@pytest.mark.parametrize("parallel", [False, True])
def test_the_distance_to_the_lane_end_counts_down_in_the_acceleration_lane_and_is_clipped_elsewhere(parallel):
    # lane 7 ends 53.6 m past the join, at x = 236.0 m; the vehicle's front bumper starts 46.0 m before it
    frame = straight_scene([{"id": 1, "x_m": 190.0, "y_m": LANE[7], "speed_mps": 15.0},
                            {"id": 2, "x_m": 100.0, "y_m": LANE[3], "speed_mps": 15.0}], 30)
    if parallel:
        env = NgsimI80ParallelEnv(frame, agents=[1, 2], horizon=20, t_start_s=0.0, driver="policy")
        obs, _ = env.reset(seed=0)
        ramp, main = obs["1"], obs["2"]
        nxt, *_ = env.step({"1": np.zeros(2, np.float32), "2": np.zeros(2, np.float32)})
        ramp_next = nxt["1"]
    else:
        env = NgsimI80Env(frame, ego_id=1, horizon=20, driver="policy")
        ramp, _ = env.reset(seed=0)
        ramp_next, *_ = env.step(np.zeros(2, np.float32))
        main, _ = env.reset(seed=0, options={"ego_id": 2})
    space = env.observation_space("1") if parallel else env.observation_space
    env.close()
    assert ramp[F["lane_end_m"]] == pytest.approx(46.0, abs=0.05)
    assert ramp[F["lane_end_m"]] - ramp_next[F["lane_end_m"]] == pytest.approx(1.5, abs=1e-3)  # 15 m/s x 0.1 s
    assert main[F["lane_end_m"]] == pytest.approx(100.0)  # lane 3 leads on to the exit: the clip
    assert space.contains(ramp) and space.contains(main)


@pytest.mark.parametrize("parallel", [False, True])
def test_vehicles_steering_into_the_lane_are_found_merging_ahead_and_behind(parallel):
    """What the merge bound reads: vehicle 7, 25 m ahead in the lane to the left, steers right at 1.2 m/s
    (its side at the marking in 0.78 s); vehicle 8, behind in the lane to the right, steers left at 1.6
    m/s; vehicle 9 ahead on the left holds its lane and vehicle 10, ahead on the right, steers away."""
    frame = straight_scene([{"id": 1, "x_m": 100.0, "y_m": LANE[3], "speed_mps": 15.0},
                            {"id": 7, "x_m": 130.0, "y_m": LANE[2], "speed_mps": 15.0, "heading_rad": -0.08},
                            {"id": 8, "x_m": 80.0, "y_m": LANE[4], "speed_mps": 20.0, "heading_rad": 0.08},
                            {"id": 9, "x_m": 115.0, "y_m": LANE[2], "speed_mps": 15.0},
                            {"id": 10, "x_m": 110.0, "y_m": LANE[4], "speed_mps": 15.0, "heading_rad": -0.08}], 30)
    kw = {"horizon": 20, "driver": "policy", "safety": "gipps-merge"}
    env = (NgsimI80ParallelEnv(frame, agents=[1], t_start_s=0.0, **kw) if parallel
           else NgsimI80Env(frame, ego_id=1, **kw))
    env.reset(seed=0)
    seen = env._bound_inputs
    env.close()
    # from centre to centre along the lane (the ego's at 100 - 2.3 m), less half of each length (4.6 m)
    np.testing.assert_allclose([seen.merging_leader_gap_m[0], seen.merging_leader_speed_mps[0]],
                               [(130.0 - 2.3 * np.cos(0.08)) - 97.7 - 4.6, 15.0 * np.cos(0.08)], atol=0.02)
    np.testing.assert_allclose([seen.merging_follower_gap_m[0], seen.merging_follower_speed_mps[0]],
                               [97.7 - (80.0 - 2.3 * np.cos(0.08)) - 4.6, 20.0 * np.cos(0.08)], atol=0.02)
    road = NgsimI80Env(frame, ego_id=1, horizon=20, driver="policy", safety="gipps-road")
    road.reset(seed=0)
    assert np.isinf(road._bound_inputs.merging_leader_gap_m).all()   # found only for the bounds that read them
    road.close()
    # under the merge-lanes bound a replayed vehicle is seen as early, but another agent under the same
    # bound only once its side reaches over the marking: vehicle 7, driven straight on, about a second
    # later (its rectangle's centre trails the front bumper), and then at the same gap
    kw["safety"] = "gipps-merge-lanes"
    env = (NgsimI80ParallelEnv(frame, agents=[1, 7], t_start_s=0.0, **kw) if parallel
           else NgsimI80Env(frame, ego_id=1, **kw))
    env.reset(seed=0)
    found = [env._bound_inputs.merging_leader_gap_m[0]]
    for _ in range(11):
        env.step({a: np.zeros(2) for a in env.agents} if parallel else np.zeros(2))
        found.append(env._bound_inputs.merging_leader_gap_m[0])
    env.close()
    if parallel:
        assert np.isinf(found[:8]).all() and found[-1] == pytest.approx(seen.merging_leader_gap_m[0], abs=0.2)
    else:
        assert np.allclose(found, seen.merging_leader_gap_m[0], atol=0.2)


@pytest.mark.parametrize("parallel", [False, True])
def test_the_neighbours_in_the_lanes_beside_are_found_ahead_and_behind(parallel):
    """What the lane bound reads (``BoundInputs``, from ``Observed.side``): vehicle 3 alongside in
    lane 2 is the left lane's follower with a negative gap, vehicle 4 ahead in lane 2 its leader,
    vehicle 5 behind in lane 4 the right lane's follower, vehicle 6 behind in its own lane its follower;
    nobody ahead on the right. Found only for a
    bound that reads them (``reads_side_neighbours``)."""
    frame = straight_scene([{"id": 1, "x_m": 100.0, "y_m": LANE[3], "speed_mps": 10.0},
                            {"id": 3, "x_m": 100.0, "y_m": LANE[2], "speed_mps": 10.0},
                            {"id": 4, "x_m": 140.0, "y_m": LANE[2], "speed_mps": 14.0},
                            {"id": 5, "x_m": 80.0, "y_m": LANE[4], "speed_mps": 12.0},
                            {"id": 6, "x_m": 70.0, "y_m": LANE[3], "speed_mps": 11.0}], 30)
    kw = {"horizon": 20, "driver": "policy", "safety": "gipps-lanes"}  # a bound that reads them
    env = (NgsimI80ParallelEnv(frame, agents=[1], t_start_s=0.0, **kw) if parallel
           else NgsimI80Env(frame, ego_id=1, **kw))
    env.reset(seed=0)
    seen = env._bound_inputs
    env.close()
    # left: the leader's rear bumper 140 - 4.6 m, the ego's front at 100 m; the follower alongside
    np.testing.assert_allclose(seen.side_leader_gap_m[0], [140.0 - 4.6 - 100.0, np.inf], atol=1e-6)
    np.testing.assert_allclose(seen.side_leader_speed_mps[0], [14.0, np.nan], atol=1e-6)
    # behind: from the follower's front bumper to the ego's rear bumper (100 - 4.6 m); 3 overlaps by 4.6 m
    np.testing.assert_allclose(seen.side_follower_gap_m[0], [-4.6, 100.0 - 4.6 - 80.0], atol=1e-6)
    np.testing.assert_allclose(seen.side_follower_speed_mps[0], [10.0, 12.0], atol=1e-6)
    np.testing.assert_allclose([seen.left_marking_m[0], seen.right_marking_m[0]], [1.83, 1.83], atol=1e-6)
    # vehicle 6, 70 m, is the follower in the ego's own lane (the rear bound's input)
    np.testing.assert_allclose([seen.follower_gap_m[0], seen.follower_speed_mps[0]], [100.0 - 4.6 - 70.0, 11.0],
                               atol=1e-6)
    road = NgsimI80Env(frame, ego_id=1, horizon=20, driver="policy", safety="gipps-road")
    road.reset(seed=0)
    assert np.isinf(road._bound_inputs.side_leader_gap_m).all()   # the road bound does not look beside
    assert np.isinf(road._bound_inputs.follower_gap_m).all()      # or behind
    road.close()
