"""The envs' safety bound on the acceleration (Gipps' safe speed): what it lets through, what it caps,
and that a driven vehicle that would run into its leader without it stops behind it with it."""

from __future__ import annotations

import numpy as np
import pytest
from env_fixtures import LANE
from test_env_penalties import _run

from ngsim_gail.envs.env import NgsimI80Env
from ngsim_gail.envs.parallel import NgsimI80ParallelEnv
from ngsim_gail.envs.safety import GippsBound, make_safety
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
