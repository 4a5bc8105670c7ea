"""The infos behind RAIL's penalties, in both envs: hard braking (flag below -3 m/s^2, ramp from -2),
off-road smoothed near the road's edge, the time-to-collision risk behind a closing leader and the
headway risk behind a leader followed too closely."""

from __future__ import annotations

import numpy as np
import pytest
from env_fixtures import LANE

from ngsim_gail.envs.env import NgsimI80Env
from ngsim_gail.envs.parallel import NgsimI80ParallelEnv
from ngsim_gail.envs.scenes import straight_scene


def _envs(frame, horizon):
    single = NgsimI80Env(frame, horizon=horizon, driver="policy")
    multi = NgsimI80ParallelEnv(frame, agents=[1], horizon=horizon, t_start_s=0.0, driver="policy")
    return single, multi


def _run(env, actions):
    """Infos of the agent (vehicle 1) after each action, in either env."""
    infos = []
    if isinstance(env, NgsimI80Env):
        env.reset(seed=0, options={"ego_id": 1, "t_start_s": 0.0})
        for a in actions:
            _, _, term, trunc, info = env.step(np.asarray(a, np.float32))
            infos.append(info)
            if term or trunc:
                break
    else:
        env.reset(seed=0)
        for a in actions:
            _, _, term, trunc, info = env.step({"1": np.asarray(a)})
            infos.append(info["1"])
            if term["1"] or trunc["1"]:
                break
    env.close()
    return infos


@pytest.mark.parametrize("which", [0, 1])
def test_hard_brake_flag_and_ramp_follow_the_applied_acceleration(which):
    frame = straight_scene([{"id": 1, "x_m": 60.0, "y_m": LANE[3], "speed_mps": 25.0}], 40)
    env = _envs(frame, 30)[which]
    infos = _run(env, [(0.0, 0.0), (-2.0, 0.0), (-2.5, 0.0), (-3.0, 0.0), (-4.0, 0.0)])
    assert [i["hard_brake"] for i in infos] == [False, False, False, False, True]
    np.testing.assert_allclose([i["hard_brake_smooth"] for i in infos], [0.0, 0.0, 0.5, 1.0, 1.0])


@pytest.mark.parametrize("which", [0, 1])
def test_offroad_ramps_up_as_the_body_crosses_the_road_edge(which):
    # vehicle 1 in lane 1 (the leftmost) drifts left off the road
    frame = straight_scene([{"id": 1, "x_m": 300.0, "y_m": LANE[1], "speed_mps": 20.0}], 120)
    env = _envs(frame, 100)[which]
    infos = _run(env, [(0.0, 0.1)] * 3 + [(0.0, 0.0)] * 100)
    smooth = np.array([i["offroad_smooth"] for i in infos])
    offroad = np.array([i["offroad"] for i in infos])
    assert offroad[-1] and not offroad[0] and smooth[0] == 0.0 and smooth[-1] == 1.0
    assert np.all(np.diff(smooth) >= 0)                      # it only grows on the way out
    ramp = (smooth > 0) & (smooth < 1)
    assert ramp.any() and np.all(~offroad[ramp])             # the ramp lies before the off-road flag
    assert np.all(smooth[offroad] == 1.0)


@pytest.mark.parametrize("which", [0, 1])
def test_ttc_risk_ramps_from_3_s_to_1_s_as_the_gap_to_a_slower_leader_closes(which):
    # vehicle 1 at 25 m/s holds its speed behind vehicle 2 (replayed at 15 m/s) 40 m ahead in its lane
    frame = straight_scene([{"id": 1, "x_m": 60.0, "y_m": LANE[3], "speed_mps": 25.0},
                            {"id": 2, "x_m": 100.0, "y_m": LANE[3], "speed_mps": 15.0}], 60)
    env = _envs(frame, 50)[which]
    infos = _run(env, [(0.0, 0.0)] * 50)
    gap = np.array([i["leader_gap_m"] for i in infos])
    risk = np.array([i["ttc_risk"] for i in infos])
    assert infos[-1]["collision"] and not infos[0]["collision"]
    assert np.all(np.isfinite(gap)) and np.all(np.diff(gap) < 0)
    ttc = gap / 10.0                                          # closing at 25 - 15 m/s
    expected = np.clip((1.0 / np.maximum(ttc, 1e-4) - 1.0 / 3.0) / (1.0 - 1.0 / 3.0), 0.0, 1.0)
    np.testing.assert_allclose(risk, expected, atol=1e-9)
    assert risk[0] == 0.0 and risk[-1] == 1.0 and ((risk > 0) & (risk < 1)).sum() >= 15   # 3 s to 1 s: 20 steps


@pytest.mark.parametrize("which", [0, 1])
def test_ttc_risk_is_zero_behind_a_faster_leader_and_without_one(which):
    frame = straight_scene([{"id": 1, "x_m": 60.0, "y_m": LANE[3], "speed_mps": 15.0},
                            {"id": 2, "x_m": 70.0, "y_m": LANE[3], "speed_mps": 25.0},
                            {"id": 3, "x_m": 100.0, "y_m": LANE[5], "speed_mps": 5.0}], 40)
    infos = _run(_envs(frame, 30)[which], [(0.0, 0.0)] * 30)
    assert len(infos) == 30 and all(i["ttc_risk"] == 0.0 for i in infos)


@pytest.mark.parametrize("which", [0, 1])
def test_headway_risk_marks_a_follower_too_close_at_the_leaders_own_speed(which):
    # vehicle 1 at 15 m/s, 11.25 m (0.75 s) behind vehicle 2 at the same speed: no closing, half the ramp
    frame = straight_scene([{"id": 1, "x_m": 60.0, "y_m": LANE[3], "speed_mps": 15.0},
                            {"id": 2, "x_m": 60.0 + 4.6 + 11.25, "y_m": LANE[3], "speed_mps": 15.0}], 40)
    infos = _run(_envs(frame, 30)[which], [(0.0, 0.0)] * 10 + [(-2.0, 0.0)] * 20)
    gap = np.array([i["leader_gap_m"] for i in infos])
    risk = np.array([i["headway_risk"] for i in infos])
    np.testing.assert_allclose(gap[:10], 11.25, atol=1e-6)
    np.testing.assert_allclose(risk[:10], 0.5, atol=1e-6)
    assert all(i["ttc_risk"] == 0.0 for i in infos)
    speed = np.array([i["ego_speed_mps"] for i in infos])
    np.testing.assert_allclose(risk, np.clip((1.0 - gap / speed) / 0.5, 0.0, 1.0), atol=1e-9)
    assert risk[-1] == 0.0 and np.all(np.diff(risk[10:]) <= 0)  # braking opens the headway: the risk falls to 0


@pytest.mark.parametrize("which", [0, 1])
def test_headway_risk_is_zero_without_a_leader_and_counts_a_vehicle_at_rest_within_1_m(which):
    frame = straight_scene([{"id": 1, "x_m": 60.0, "y_m": LANE[3], "speed_mps": 15.0},
                            {"id": 3, "x_m": 100.0, "y_m": LANE[5], "speed_mps": 15.0}], 40)
    assert all(i["headway_risk"] == 0.0 for i in _run(_envs(frame, 30)[which], [(0.0, 0.0)] * 30))
    from ngsim_gail.envs.observation import headway_risk

    np.testing.assert_allclose(headway_risk(np.array([2.0, 0.75, 0.4, -0.3]), np.array([0, 0, 0, -1]),
                                            np.array([0.0, 0.2, 0.0, 0.0])), [0.0, 0.5, 1.0, 0.0])
