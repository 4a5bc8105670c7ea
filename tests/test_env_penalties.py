"""The infos behind RAIL's penalties, in both envs: hard braking (flag below -3 m/s^2, ramp from -2)
and off-road smoothed near the road's edge."""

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
