"""The envs' safety bounds: Gipps' safe speed on the acceleration (what it lets through, what it caps, and
that a driven vehicle that would run into its leader without it stops behind it with it), and the road
bound (``gipps-road``): the end of the acceleration lane as a standing leader and the same rule sideways
at the road's edges; the lane bound (``gipps-lanes``), the rear bound (``gipps-rear``), the merge bound
(``gipps-merge``) and the last two at once (``gipps-merge-lanes``)."""

from __future__ import annotations

import numpy as np
import pytest
from env_fixtures import LANE
from test_env_penalties import _run

from ngsim_gail.envs.env import NgsimI80Env
from ngsim_gail.envs.lanes import lane_map
from ngsim_gail.envs.parallel import NgsimI80ParallelEnv
from ngsim_gail.envs.safety import (
    BoundInputs,
    GippsBound,
    LaneBound,
    MergeBound,
    MergeLaneBound,
    RearBound,
    RoadBound,
    make_safety,
)
from ngsim_gail.envs.scenes import straight_scene


def _envs(frame, horizon, safety):
    if safety is None:
        return (NgsimI80Env(frame, horizon=horizon, driver="policy"),
                NgsimI80ParallelEnv(frame, agents=[1], horizon=horizon, t_start_s=0.0, driver="policy"))
    return (NgsimI80Env(frame, horizon=horizon, driver="policy", safety=safety),
            NgsimI80ParallelEnv(frame, agents=[1], horizon=horizon, t_start_s=0.0, driver="policy", safety=safety))


def test_the_safe_speed_is_gipps_formula_and_the_cap_never_goes_below_the_action_bound():
    bound = GippsBound(decel_mps2=4.0, leader_decel_mps2=5.0, min_gap_m=2.0, reaction_s=0.1)
    gap, vl = np.array([10.0, 2.0, 1.0, np.inf]), np.array([6.0, 0.0, 0.0, np.nan])
    room = np.maximum(gap[:3] - 2.0 + vl[:3] ** 2 / 10.0, 0.0)
    expected = -0.4 + np.sqrt(0.16 + 8.0 * room)
    np.testing.assert_allclose(bound.safe_speed(gap, vl)[:3], expected)
    assert bound.safe_speed(gap, vl)[3] == np.inf                       # no leader: no bound
    # from 10 m behind a leader at 6 m/s, v_safe = 9.24: at 9 m/s the cap is +2.4 m/s^2, so 3 is capped and
    # 1 passes; 2 m behind a stopped leader at 9 m/s the cap would be -90 m/s^2: it stays at the action bound
    gap, vl = np.r_[gap[0], gap], np.r_[vl[0], vl]
    accel, limited = bound.limit([3.0, 1.0, 1.0, 1.0, 1.0], [9.0, 9.0, 9.0, 5.0, 30.0], gap, vl, -5.0)
    np.testing.assert_allclose(accel, [(expected[0] - 9.0) / 0.1, 1.0, -5.0, -5.0, 1.0])
    assert limited.tolist() == [True, False, True, True, False]


@pytest.mark.parametrize("bad", [{"decel_mps2": 0.0}, {"leader_decel_mps2": float("nan")}, {"min_gap_m": -1.0},
                                 {"reaction_s": float("inf")}])
def test_bad_parameters_are_refused(bad):
    with pytest.raises(ValueError, match="GippsBound"):
        GippsBound(**bad)


def test_make_safety_takes_none_a_name_or_a_bound():
    bound = GippsBound(min_gap_m=3.0)
    assert make_safety(None) is None and make_safety(bound) is bound and isinstance(make_safety("gipps"), GippsBound)
    with pytest.raises(ValueError, match="safety must be"):
        make_safety("idm")


@pytest.mark.parametrize("which", [0, 1])
def test_a_vehicle_that_would_run_into_its_leader_stops_behind_it_with_the_bound(which):
    # vehicle 1 at 25 m/s accelerates behind vehicle 2 (replayed at 15 m/s) 70 m ahead in its lane
    frame = straight_scene([{"id": 1, "x_m": 60.0, "y_m": LANE[3], "speed_mps": 25.0},
                            {"id": 2, "x_m": 130.0, "y_m": LANE[3], "speed_mps": 15.0}], 80)
    free = _run(_envs(frame, 70, None)[which], [(1.0, 0.0)] * 70)
    assert free[-1]["collision"] and not any(i["safety_limited"] for i in free)
    bounded = _run(_envs(frame, 70, "gipps")[which], [(1.0, 0.0)] * 70)
    assert len(bounded) == 70 and not any(i["collision"] for i in bounded)
    gap = np.array([i["leader_gap_m"] for i in bounded])
    accel = np.array([i["ego_action"][0] for i in bounded])
    limited = np.array([i["safety_limited"] for i in bounded])
    speed = np.array([i["ego_speed_mps"] for i in bounded])
    assert gap.min() > 2.0 and speed[-1] < 20.0 and np.all(np.diff(speed[limited]) < 0)  # it slows towards the leader
    assert limited.any() and not limited[0]                       # 65 m ahead the action passes
    np.testing.assert_allclose(accel[~limited], 1.0)
    assert np.all(accel[limited] < 1.0) and accel.min() >= -5.0


@pytest.mark.parametrize("which", [0, 1])
def test_without_a_leader_the_bound_changes_nothing(which):
    frame = straight_scene([{"id": 1, "x_m": 60.0, "y_m": LANE[3], "speed_mps": 20.0},
                            {"id": 3, "x_m": 90.0, "y_m": LANE[5], "speed_mps": 5.0}], 40)
    actions = [(0.5, 0.0)] * 10 + [(-1.0, 0.0)] * 10 + [(2.0, 0.0)] * 10
    plain, bounded = (_run(_envs(frame, 30, s)[which], actions) for s in (None, "gipps"))
    assert [i["ego_x_m"] for i in plain] == [i["ego_x_m"] for i in bounded]
    assert not any(i["safety_limited"] for i in bounded)


def test_the_lane_map_knows_where_the_road_ends_sideways_and_where_the_acceleration_lane_ends():
    lanes = lane_map()
    seg = {name: int(np.flatnonzero(lanes.lane_names == name)[0])
           for name in ("i80_up_5", "i80_up_0", "i80_merge_1", "i80_merge_0", "i80_main_3")}
    width = 3.66
    # lane 1 (i80_up_5) is the leftmost lane; lane 6 beside the ramp (i80_up_0) has the gore on its right
    assert lanes.road_left_m[seg["i80_up_5"]] == 0.0
    assert lanes.road_right_m[seg["i80_up_5"]] == pytest.approx(5 * width, abs=0.15)
    assert lanes.road_right_m[seg["i80_up_0"]] == 0.0
    # past the join, lane 6 has the acceleration lane (7) on its right; lane 7 ends 53.6 m on, without a continuation
    assert lanes.road_right_m[seg["i80_merge_1"]] == pytest.approx(width, abs=0.15)
    assert lanes.road_right_m[seg["i80_merge_0"]] == 0.0
    assert lanes.lane_end_m[seg["i80_merge_0"]] == pytest.approx(53.6, abs=0.1)
    assert np.isinf(lanes.lane_end_m[seg["i80_main_3"]]) and np.isinf(lanes.lane_end_m[seg["i80_merge_1"]])
    ramp = np.flatnonzero(lanes.lane_names == "powell_ramp_0")
    assert np.all(np.isfinite(lanes.lane_end_m[ramp])) and np.all(np.diff(lanes.lane_end_m[ramp]) < 0)
    # a point 10 m into lane 7 (its centre line at y = -6.5 lane widths) has 43.6 m of lane ahead
    start = lanes.ax[seg["i80_merge_0"]]
    x, y = [start + 10.0], [-6.5 * width]
    p = lanes.locate(x, y)
    assert p.segment[0] == seg["i80_merge_0"]
    ahead = lanes.lane_end_ahead(x, y, p.segment)
    right, left = p.right_m + lanes.road_right_m[p.segment], p.left_m + lanes.road_left_m[p.segment]
    assert ahead[0] == pytest.approx(43.6, abs=0.2) and right[0] == pytest.approx(width / 2, abs=0.05)
    assert left[0] == pytest.approx(6.5 * width, abs=0.3)


def _inputs(n=1, **kw):
    base = BoundInputs.empty(n)
    base.speed_mps[:], base.width_m[:] = 20.0, 1.8
    for k, v in kw.items():
        getattr(base, k)[:] = v
    return base


LOW, HIGH = [-5.0, -0.5], [5.0, 0.5]


def test_the_road_bound_caps_the_yaw_rate_only_near_an_edge_and_towards_it():
    bound = RoadBound()
    act = np.array([[0.0, 0.1]])                                   # turning left at 0.1 rad/s
    free, limited = bound.apply(act, _inputs(road_left_m=5.0, road_right_m=5.0), LOW, HIGH)
    assert not limited[0] and free.tolist() == act.tolist()
    # 0.2 m of room beside the body on the left, heading 0.05 rad to the left: the safe heading is
    # w (-tau + sqrt(tau^2 + 2 d / (v w))) and the yaw rate is capped to reach it in one step
    near = _inputs(road_left_m=0.9 + 0.2, road_right_m=8.0, relative_heading_rad=0.05)
    capped, limited = bound.apply(act, near, LOW, HIGH)
    psi_safe = 0.25 * (-0.1 + np.sqrt(0.01 + 2 * 0.2 / (20.0 * 0.25)))
    assert limited[0] and capped[0, 1] == pytest.approx((psi_safe - 0.05) / 0.1)
    # turning right (away from that edge) passes; beyond the edge the heading may not turn further out
    away, limited = bound.apply(np.array([[0.0, -0.1]]), near, LOW, HIGH)
    assert not limited[0] and away[0, 1] == -0.1
    out, limited = bound.apply(np.array([[0.0, 0.0]]), _inputs(road_right_m=0.5, relative_heading_rad=-0.02),
                               LOW, HIGH)
    assert limited[0] and out[0, 1] == pytest.approx(0.2)          # back to parallel, 0.02 rad in 0.1 s
    # the plain Gipps bound never touches the yaw rate
    plain, limited = GippsBound().apply(act, near, LOW, HIGH)
    assert not limited[0] and plain.tolist() == act.tolist()


def test_the_road_bound_treats_the_end_of_the_lane_as_a_standing_leader():
    bound = RoadBound()
    act = np.array([[3.0, 0.0]])
    capped, limited = bound.apply(act, _inputs(lane_end_m=55.0), LOW, HIGH)   # at 20 m/s: v_safe 20.2 m/s
    v_safe = bound.safe_speed([55.0], [0.0])[0]
    assert limited[0] and capped[0, 0] == pytest.approx((v_safe - 20.0) / 0.1) and 0 < capped[0, 0] < 3.0
    late, _ = bound.apply(act, _inputs(lane_end_m=30.0), LOW, HIGH)
    assert late[0, 0] == -5.0                                      # never below the action bound
    far, limited = bound.apply(act, _inputs(lane_end_m=300.0), LOW, HIGH)
    assert not limited[0] and far[0, 0] == 3.0
    # a gentler stop planned for the lane's end starts earlier: 100 m ahead at 20 m/s, b = 4 lets 3 m/s^2
    # through, b = 2 caps it by Gipps' rule with that deceleration
    plain, limited = bound.apply(act, _inputs(lane_end_m=100.0), LOW, HIGH)
    assert not limited[0] and plain[0, 0] == 3.0
    gentle, limited = RoadBound(lane_end_decel_mps2=2.0).apply(act, _inputs(lane_end_m=100.0), LOW, HIGH)
    v_gentle = GippsBound(decel_mps2=2.0).safe_speed([100.0], [0.0])[0]
    assert limited[0] and gentle[0, 0] == pytest.approx((v_gentle - 20.0) / 0.1) and -5.0 < gentle[0, 0] < 0


def test_the_road_bound_never_lets_a_vehicle_reverse():
    bound = RoadBound()
    out, limited = bound.apply(np.array([[-5.0, 0.0], [-5.0, 0.0], [-5.0, 0.0]]),
                               _inputs(3, speed_mps=[0.0, 0.3, 20.0]), LOW, HIGH)
    np.testing.assert_allclose(out[:, 0], [0.0, -3.0, -5.0])        # to a standstill, no further
    assert limited.tolist() == [True, True, False]
    plain, limited = GippsBound().apply(np.array([[-5.0, 0.0]]), _inputs(speed_mps=0.0), LOW, HIGH)
    assert plain[0, 0] == -5.0 and not limited[0]                  # "gipps" alone does not floor the speed


def test_bad_road_bound_parameters_are_refused_and_the_name_makes_one():
    with pytest.raises(ValueError, match="turn_back_radps"):
        RoadBound(turn_back_radps=0.0)
    with pytest.raises(ValueError, match="lane_end_decel_mps2"):
        RoadBound(lane_end_decel_mps2=float("inf"))
    assert isinstance(make_safety("gipps-road"), RoadBound)


@pytest.mark.parametrize("which", [0, 1])
def test_a_vehicle_steering_off_the_left_edge_stays_on_the_road_with_the_road_bound(which):
    frame = straight_scene([{"id": 1, "x_m": 40.0, "y_m": LANE[1], "speed_mps": 20.0}], 60)
    actions = [(0.0, 0.05)] * 50                                   # a slow, steady turn to the left
    free = _run(_envs(frame, 50, None)[which], actions)
    assert free[-1]["offroad"]
    bounded = _run(_envs(frame, 50, "gipps-road")[which], actions)
    assert len(bounded) == 50 and not any(i["offroad"] for i in bounded)
    assert any(i["safety_limited"] for i in bounded) and not bounded[0]["safety_limited"]
    # the centre stays about half the body's width (0.9 m) inside the left edge at y = 0
    centre_y = [i["ego_y_m"] - 2.3 * np.sin(i["ego_heading_rad"]) for i in bounded]
    assert max(centre_y) < -0.8 and bounded[-1]["ego_heading_rad"] < 0.01


@pytest.mark.parametrize("which", [0, 1])
def test_a_vehicle_that_does_not_merge_stops_at_the_end_of_the_acceleration_lane_with_the_road_bound(which):
    frame = straight_scene([{"id": 1, "x_m": 190.0, "y_m": LANE[7], "speed_mps": 15.0}], 110)
    actions = [(0.0, 0.0)] * 80 + [(-5.0, 0.0)] * 20               # keeps its lane and speed, then brakes on
    free = _run(_envs(frame, 100, None)[which], actions)
    assert free[-1]["offroad"] and len(free) < 100                 # it drives off the lane's end
    bounded = _run(_envs(frame, 100, "gipps-road")[which], actions)
    assert len(bounded) == 100 and not any(i["offroad"] or i["reversing"] for i in bounded)
    assert bounded[-1]["ego_speed_mps"] == 0.0 and bounded[-1]["ego_x_m"] < 234.6  # stopped, not backing off
    assert GippsBound().safe_speed([np.inf], [np.nan])[0] == np.inf  # "gipps" alone has no lane end


def test_the_lane_bound_keeps_the_body_in_its_lane_only_towards_an_unsafe_gap():
    bound, road = LaneBound(), RoadBound()
    act = np.array([[0.0, 0.1]])                                   # turning left at 0.1 rad/s
    # 0.2 m between the body's left side and the left marking, heading 0.06 rad towards it
    lane = {"left_marking_m": 1.1, "right_marking_m": 2.56, "road_left_m": 1.1 + 3.66, "road_right_m": 2.56 + 7.32,
            "relative_heading_rad": 0.06}
    free, limited = bound.apply(act, _inputs(**lane), LOW, HIGH)   # nobody beside it: the road bound's answer
    assert not limited[0] and free.tolist() == road.apply(act, _inputs(**lane), LOW, HIGH)[0].tolist()
    as_edge = road.apply(act, _inputs(**{**lane, "road_left_m": 1.1}), LOW, HIGH)[0]
    assert as_edge[0, 1] < 0.0
    unsafe = [{"side_leader_gap_m": [[3.0, np.inf]], "side_leader_speed_mps": [[15.0, np.nan]]},  # short gap ahead
              {"side_follower_gap_m": [[2.0, np.inf]], "side_follower_speed_mps": [[25.0, np.nan]]},  # fast behind
              {"side_leader_gap_m": [[-1.0, np.inf]], "side_leader_speed_mps": [[20.0, np.nan]]}]  # alongside
    for beside in unsafe:
        inputs = _inputs(**lane)
        for k, v in beside.items():
            getattr(inputs, k)[:] = v
        capped, limited = bound.apply(act, inputs, LOW, HIGH)
        assert limited[0] and capped.tolist() == as_edge.tolist()  # the left marking is the edge
        assert not bound.lane_change_safe(inputs)[0, 0] and bound.lane_change_safe(inputs)[0, 1]
        mirrored = _inputs(**{**lane, "left_marking_m": 2.56, "right_marking_m": 1.1, "road_left_m": 2.56 + 7.32,
                              "road_right_m": 1.1 + 3.66, "relative_heading_rad": -0.06})  # the same on the right
        for k, v in beside.items():
            getattr(mirrored, k)[:] = np.asarray(v)[:, ::-1]
        right, limited = bound.apply(-act, mirrored, LOW, HIGH)
        assert limited[0] and right[0, 1] == pytest.approx(-as_edge[0, 1])
        away, limited = bound.apply(-act, inputs, LOW, HIGH)      # turning away from the unsafe side passes
        assert not limited[0] and away[0, 1] == -0.1
    # a gap that Gipps' rule finds safe: 40 m to a leader at 20 m/s, 30 m to a follower at 20 m/s
    safe = _inputs(**lane)
    safe.side_leader_gap_m[:], safe.side_leader_speed_mps[:] = [[40.0, np.inf]], [[20.0, np.nan]]
    safe.side_follower_gap_m[:], safe.side_follower_speed_mps[:] = [[30.0, np.inf]], [[20.0, np.nan]]
    assert bound.lane_change_safe(safe)[0].tolist() == [True, True]
    assert bound.apply(act, safe, LOW, HIGH)[0].tolist() == free.tolist()
    # a vehicle alongside blocks the change even where the speeds alone would pass Gipps' rule (a
    # slow vehicle beside a fast one: its room to brake would otherwise count)
    slow = _inputs(**lane, speed_mps=8.0)
    slow.side_leader_gap_m[:], slow.side_leader_speed_mps[:] = [[-1.0, np.inf]], [[25.0, np.nan]]
    assert 8.0 <= bound.safe_speed([-1.0], [25.0])[0] and not bound.lane_change_safe(slow)[0, 0]
    slow.side_leader_gap_m[:], slow.side_follower_gap_m[:] = [[np.inf, np.inf]], [[-0.5, np.inf]]
    slow.side_follower_speed_mps[:] = [[5.0, np.nan]]
    assert not bound.lane_change_safe(slow)[0, 0] and bound.lane_change_safe(slow)[0, 1]
    assert isinstance(make_safety("gipps-lanes"), LaneBound)


@pytest.mark.parametrize("which", [0, 1])
def test_a_vehicle_steering_into_one_alongside_keeps_its_lane_with_the_lane_bound(which):
    frame = straight_scene([{"id": 1, "x_m": 40.0, "y_m": LANE[3], "speed_mps": 20.0},
                            {"id": 2, "x_m": 41.0, "y_m": LANE[2], "speed_mps": 20.0}], 60)
    actions = [(0.0, 0.05)] * 10 + [(0.0, 0.0)] * 30               # steer left, into vehicle 2's lane
    road = _run(_envs(frame, 40, "gipps-road")[which], actions)
    assert road[-1]["lane_id"] == 2 and any(i["collision"] for i in road)
    lanes = _run(_envs(frame, 40, "gipps-lanes")[which], actions)
    assert len(lanes) == 40 and all(i["lane_id"] == 3 for i in lanes) and not any(i["collision"] for i in lanes)
    assert any(i["safety_limited"] for i in lanes)
    # with the lane beside it empty, the same actions change lanes under either bound
    alone = straight_scene([{"id": 1, "x_m": 40.0, "y_m": LANE[3], "speed_mps": 20.0}], 60)
    assert _run(_envs(alone, 40, "gipps-lanes")[which], actions)[-1]["lane_id"] == 2


def test_the_rear_bound_pulls_away_from_a_fast_follower_only_as_far_as_the_leader_allows():
    bound, road = RearBound(escape_accel_mps2=2.0, rear_min_gap_m=1.0), RoadBound()
    gap, vf = np.array([6.0, 30.0, 1.0, np.inf]), np.array([25.0, 25.0, 25.0, np.nan])
    expected = vf[:3] - np.sqrt(4.0 * np.maximum(gap[:3] - 1.0, 0.0))
    np.testing.assert_allclose(bound.escape_speed(gap, vf)[:3], expected)
    assert bound.escape_speed(gap, vf)[3] == -np.inf                 # no follower: no floor
    act = np.array([[-1.0, 0.0]])
    # at 20 m/s, 6 m ahead of a follower at 25 m/s: v_min = 20.53, so the floor is +5.3, held at the action bound
    pushed, limited = bound.apply(act, _inputs(follower_gap_m=6.0, follower_speed_mps=25.0), LOW, HIGH)
    assert limited[0] and pushed[0, 0] == 5.0
    # a follower at 22 m/s: v_min = 22 - sqrt(20) = 17.53, a floor of -24.7 m/s^2, below the action bound:
    # braking at 1 or 5 m/s^2 passes
    for a in (-1.0, -5.0):
        passed, limited = bound.apply(np.array([[a, 0.0]]), _inputs(follower_gap_m=6.0, follower_speed_mps=22.0),
                                      LOW, HIGH)
        assert not limited[0] and passed[0, 0] == a
    # 1.5 m ahead of a follower at 21 m/s: v_min = 21 - sqrt(2) = 19.59, a floor of -4.1 m/s^2: braking at 5
    # is raised to it
    held, limited = bound.apply(np.array([[-5.0, 0.0]]), _inputs(follower_gap_m=1.5, follower_speed_mps=21.0),
                                LOW, HIGH)
    assert limited[0] and held[0, 0] == pytest.approx((21.0 - np.sqrt(2.0) - 20.0) / 0.1)
    # with a leader 5 m ahead at 20 m/s, Gipps' cap is below the floor: the leader wins
    both = _inputs(follower_gap_m=6.0, follower_speed_mps=25.0, leader_gap_m=5.0, leader_speed_mps=20.0)
    capped, _ = bound.apply(np.array([[3.0, 0.0]]), both, LOW, HIGH)
    assert capped[0, 0] == road.apply(np.array([[3.0, 0.0]]), both, LOW, HIGH)[0][0, 0] < 0.0
    # far from its follower, or with none, it is the road bound
    for inputs in (_inputs(follower_gap_m=30.0, follower_speed_mps=25.0), _inputs()):
        out, limited = bound.apply(act, inputs, LOW, HIGH)
        assert not limited[0] and out.tolist() == road.apply(act, inputs, LOW, HIGH)[0].tolist()
    assert isinstance(make_safety("gipps-rear"), RearBound) and RearBound.reads_side_neighbours


@pytest.mark.parametrize("bad", [{"escape_accel_mps2": 0.0}, {"escape_accel_mps2": float("inf")},
                                 {"rear_min_gap_m": -0.5}, {"rear_min_gap_m": float("nan")}])
def test_bad_rear_bound_parameters_are_refused(bad):
    with pytest.raises(ValueError, match="RearBound"):
        RearBound(**bad)


@pytest.mark.parametrize("cls", [MergeBound, MergeLaneBound])
@pytest.mark.parametrize("bad", [-0.1, float("inf"), float("nan")])
def test_a_bad_merge_horizon_is_refused(cls, bad):
    for field in ("merge_horizon_s", "bounded_merge_horizon_s"):
        with pytest.raises(ValueError, match=field):
            cls(**{field: bad})


@pytest.mark.parametrize("which", [0, 1])
def test_a_vehicle_that_a_replayed_follower_would_run_into_pulls_away_with_the_rear_bound(which):
    # vehicle 1 holds 15 m/s; vehicle 2, replayed at 22 m/s, comes up 30 m behind it in the same lane
    frame = straight_scene([{"id": 1, "x_m": 60.0, "y_m": LANE[3], "speed_mps": 15.0},
                            {"id": 2, "x_m": 25.4, "y_m": LANE[3], "speed_mps": 22.0}], 80)
    actions = [(0.0, 0.0)] * 60
    road = _run(_envs(frame, 60, "gipps-road")[which], actions)
    assert any(i["collision"] for i in road)                       # the follower runs into it
    rear = _run(_envs(frame, 60, "gipps-rear")[which], actions)
    assert len(rear) == 60 and not any(i["collision"] or i["offroad"] for i in rear)
    assert any(i["safety_limited"] for i in rear) and rear[-1]["ego_speed_mps"] > 20.0


def test_the_merge_bound_treats_a_vehicle_merging_ahead_as_a_leader_and_one_behind_as_a_follower():
    bound, rear = MergeBound(), RearBound()
    act = np.array([[1.0, 0.0]])
    merging_ahead = _inputs(merging_leader_gap_m=5.0, merging_leader_speed_mps=15.0)
    capped, limited = bound.apply(act, merging_ahead, LOW, HIGH)
    as_leader = rear.apply(act, _inputs(leader_gap_m=5.0, leader_speed_mps=15.0), LOW, HIGH)[0]
    assert limited[0] and capped.tolist() == as_leader.tolist() and capped[0, 0] < 0.0
    merging_behind = _inputs(merging_follower_gap_m=6.0, merging_follower_speed_mps=25.0)
    pushed, limited = bound.apply(np.array([[-1.0, 0.0]]), merging_behind, LOW, HIGH)
    as_follower = rear.apply(np.array([[-1.0, 0.0]]), _inputs(follower_gap_m=6.0, follower_speed_mps=25.0), LOW, HIGH)
    assert limited[0] and pushed.tolist() == as_follower[0].tolist() and pushed[0, 0] == 5.0
    # both at once: the leader wins; nobody merging: the rear bound
    both = _inputs(merging_leader_gap_m=5.0, merging_leader_speed_mps=15.0, merging_follower_gap_m=6.0,
                   merging_follower_speed_mps=25.0)
    assert bound.apply(act, both, LOW, HIGH)[0][0, 0] == capped[0, 0]
    assert bound.apply(act, _inputs(), LOW, HIGH)[0].tolist() == rear.apply(act, _inputs(), LOW, HIGH)[0].tolist()
    assert isinstance(make_safety("gipps-merge"), MergeBound)


@pytest.mark.parametrize("which", [0, 1])
def test_a_vehicle_brakes_for_one_changing_lanes_in_front_of_it_with_the_merge_bound(which):
    # vehicle 2, replayed 12 m ahead in the lane to the left at 15 m/s, steers into vehicle 1's lane
    frame = straight_scene([{"id": 1, "x_m": 60.0, "y_m": LANE[3], "speed_mps": 20.0},
                            {"id": 2, "x_m": 72.0, "y_m": LANE[2], "speed_mps": 15.0, "heading_rad": -0.08}], 80)
    actions = [(0.0, 0.0)] * 60
    rear = _run(_envs(frame, 60, "gipps-rear")[which], actions)
    assert rear[-1]["collision"] and rear[-1]["collision_id"] == 2      # it becomes a leader too late
    merge = _run(_envs(frame, 60, "gipps-merge")[which], actions)
    assert len(merge) == 60 and not any(i["collision"] for i in merge)
    first_limited = next(i["step"] for i in merge if i["safety_limited"])
    assert first_limited < next(i["step"] for i in rear if i["leader_id"] == 2)   # it brakes before 2 is its leader


def test_the_merge_lanes_bound_is_the_merge_bound_ahead_and_behind_and_the_lane_bound_at_the_sides():
    bound, merge, lanes = MergeLaneBound(), MergeBound(), LaneBound()
    act = np.array([[1.0, 0.1]])                                    # speeding up, turning left
    lane = {"left_marking_m": 1.1, "right_marking_m": 2.56, "road_left_m": 1.1 + 3.66, "road_right_m": 2.56 + 7.32,
            "relative_heading_rad": 0.06}
    cases = [_inputs(**lane, merging_leader_gap_m=5.0, merging_leader_speed_mps=15.0),      # merge bound's cap
             _inputs(**lane, merging_follower_gap_m=6.0, merging_follower_speed_mps=25.0),  # merge bound's floor
             _inputs(**lane, side_leader_gap_m=[[3.0, np.inf]], side_leader_speed_mps=[[15.0, np.nan]])]  # lanes
    for inputs in cases:
        out, limited = bound.apply(act, inputs, LOW, HIGH)
        assert limited[0]
        assert out[0, 0] == merge.apply(act, inputs, LOW, HIGH)[0][0, 0]   # the acceleration: the merge bound's
        assert out[0, 1] == lanes.apply(act, inputs, LOW, HIGH)[0][0, 1]   # the yaw rate: the lane bound's
    assert bound.apply(act, cases[2], LOW, HIGH)[0][0, 1] < 0.0 < merge.apply(act, cases[2], LOW, HIGH)[0][0, 1]
    assert isinstance(make_safety("gipps-merge-lanes"), MergeLaneBound)
    # its own defaults: no merge look-ahead for the other agents it bounds, and the acceleration lane's
    # end stopped for at 2 m/s^2, so the cap begins further back: 40 m before the end at 15 m/s it
    # already acts, where 4 m/s^2 would not
    assert (bound.merge_horizon_s, bound.bounded_merge_horizon_s, bound.lane_end_decel_mps2) == (1.0, 0.0, 2.0)
    assert merge.bounded_merge_horizon_s is None
    near_end = _inputs(lane_end_m=40.0, speed_mps=15.0)
    assert bound.apply(act, near_end, LOW, HIGH)[0][0, 0] < 0.0 < merge.apply(act, near_end, LOW, HIGH)[0][0, 0]


@pytest.mark.parametrize("which", [0, 1])
def test_a_vehicle_keeps_its_lane_beside_one_and_brakes_for_one_cutting_in_with_the_merge_lanes_bound(which):
    alongside = straight_scene([{"id": 1, "x_m": 40.0, "y_m": LANE[3], "speed_mps": 20.0},
                                {"id": 2, "x_m": 41.0, "y_m": LANE[2], "speed_mps": 20.0}], 60)
    steer = [(0.0, 0.05)] * 10 + [(0.0, 0.0)] * 30
    merge = _run(_envs(alongside, 40, "gipps-merge")[which], steer)
    assert merge[-1]["lane_id"] == 2 and any(i["collision"] for i in merge)   # the merge bound lets it steer in
    both = _run(_envs(alongside, 40, "gipps-merge-lanes")[which], steer)
    assert len(both) == 40 and all(i["lane_id"] == 3 for i in both) and not any(i["collision"] for i in both)
    cut_in = straight_scene([{"id": 1, "x_m": 60.0, "y_m": LANE[3], "speed_mps": 20.0},
                             {"id": 2, "x_m": 72.0, "y_m": LANE[2], "speed_mps": 15.0, "heading_rad": -0.08}], 80)
    braked = _run(_envs(cut_in, 60, "gipps-merge-lanes")[which], [(0.0, 0.0)] * 60)
    assert len(braked) == 60 and not any(i["collision"] for i in braked) and any(i["safety_limited"] for i in braked)
