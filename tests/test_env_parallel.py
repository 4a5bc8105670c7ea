"""``NgsimI80Parallel-v0``: many agents of one I-80 window in one real SUMO simulation (PettingZoo API,
equality with the single-ego env, agent choice, bad input, life cycle, collisions, lidar between
agents, expert replay, FCD, rendering, seeding), and the many-origin lidar it is built on."""

import warnings
from contextlib import closing

import libsumo
import numpy as np
import pytest
from env_fixtures import LANE
from pettingzoo.test import parallel_api_test

from ngsim_gail.envs import AGENT_TYPE, FEATURE_INDEX, NgsimI80ParallelEnv, SceneError, Trajectories, geometry, read_fcd
from ngsim_gail.envs.env import NgsimI80Env
from ngsim_gail.envs.lanes import lane_map
from ngsim_gail.envs.multiscene import window_candidates
from ngsim_gail.envs.scene import eligible_egos
from ngsim_gail.envs.scenes import straight_scene

ZERO = np.zeros(2, dtype=np.float32)
FULL_THROTTLE = np.array([5.0, 0.0], dtype=np.float32)
FULL_BRAKE = np.array([-5.0, 0.0], dtype=np.float32)
BEAM_AHEAD, BEAM_BEHIND = FEATURE_INDEX["beam0_range_m"].start, FEATURE_INDEX["beam10_range_m"].start


def zeros(env):
    return {a: ZERO for a in env.agents}


def run_episode(env, policy=zeros, **reset_kw):
    """Reset and step ``env`` to its end; returns the reset's (obs, infos) and every step's tuple."""
    first = env.reset(**reset_kw)
    steps = []
    while env.agents:
        steps.append(env.step(policy(env)))
    return first, steps


# ---------------------------------------------------------------------------------------------- PettingZoo API
@pytest.mark.parametrize("agents", [5, "all"])
def test_parallel_api_test_passes(traffic, agents):
    env = NgsimI80ParallelEnv(traffic, agents=agents, horizon=15)
    with closing(env), warnings.catch_warnings():
        # any API complaint but the last (possible_agents are every vehicle of the data, most of
        # which are never agents of one window) fails the test
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message="No agents present but not all possible_agents")
        parallel_api_test(env, num_cycles=20)
        assert env.scene.horizon == 15 and len(env.scene.agents) >= 5


# ---------------------------------------------------------------------------------------------- one agent = NgsimI80Env
@pytest.mark.parametrize("background", ["replay", "reactive"])
@pytest.mark.parametrize("driver", ["policy", "expert"])
def test_one_agent_sees_exactly_what_the_single_ego_env_sees(traffic, driver, background):
    horizon = 40
    traj = Trajectories(traffic)
    egos = eligible_egos(traj, lane_map(), horizon)
    ego = int(egos[len(egos) // 3])
    t0 = traj.time_of(int(traj.first_frame[ego]))
    rng = np.random.default_rng(3)
    actions = np.stack([rng.uniform(-1.0, 1.0, horizon), rng.uniform(-0.02, 0.02, horizon)], 1).astype(np.float32)

    with NgsimI80Env(traj, horizon=horizon, driver=driver, background=background) as env:
        obs, info = env.reset(seed=11, options={"ego_id": ego, "t_start_s": t0})
        single = [(obs, info, False, False)]
        for k in range(horizon):
            obs, _, term, trunc, info = env.step(actions[k])
            single.append((obs, info, term, trunc))
            if term or trunc:
                break
    name = str(ego)
    env = NgsimI80ParallelEnv(traj, agents=[ego], horizon=horizon, t_start_s=t0, driver=driver, background=background)
    with closing(env):
        obs, infos = env.reset(seed=11)
        assert env.agents == [name] and set(obs) == {name}
        multi = [(obs[name], infos[name], False, False)]
        while env.agents:
            obs, rew, term, trunc, infos = env.step({name: actions[len(multi) - 1]})
            multi.append((obs[name], infos[name], term[name], trunc[name]))
            assert rew == {name: 0.0}
        assert env.agents == []
    assert len(multi) == len(single) == horizon + 1
    for k, ((o1, i1, te1, tr1), (o2, i2, te2, tr2)) in enumerate(zip(single, multi)):
        np.testing.assert_allclose(o2, o1, atol=1e-6, err_msg=f"step {k}")
        assert (i2["lane_id"], i2["leader_id"], i2["collision_id"]) == \
            (i1["lane_id"], i1["leader_id"], i1["collision_id"]), f"step {k}"
        assert i2["position_error_m"] == pytest.approx(i1["position_error_m"], abs=1e-9), f"step {k}"
        assert i2["ego_x_m"] == pytest.approx(i1["ego_x_m"], abs=1e-9) and i2["step"] == i1["step"] == k
        assert i2["time_s"] == pytest.approx(i1["time_s"]) and i2["ego_id"] == i1["ego_id"] == ego
        np.testing.assert_allclose(i2["ego_action"], i1["ego_action"], atol=1e-9)
        np.testing.assert_allclose(i2["expert_action"], i1["expert_action"], atol=1e-9)  # NaN at the horizon
        assert (te2, tr2) == (te1, tr1), f"step {k}"
    assert single[-1][3] and multi[-1][1]["ended_by"] == "horizon"
    assert any(s[1]["leader_id"] != 0 for s in single)  # the leader comparison means something
    if driver == "policy":
        assert single[-1][1]["position_error_m"] > 0.1  # the actions did move it off its recording


# ---------------------------------------------------------------------------------------------- choosing agents
def test_all_k_and_listed_agents_are_chosen_as_asked(traffic):
    traj = Trajectories(traffic)
    lanes = lane_map()
    with closing(NgsimI80ParallelEnv(traj, agents="all", horizon=20, t_start_s=1.0)) as env:
        obs, _ = env.reset(seed=0)
        scene = env.scene
        cands = window_candidates(traj, lanes, scene.start_frame, 20)
        assert scene.start_frame == traj.frame_at(1.0) and len(cands) > 100
        assert scene.agents.ids == [str(i) for i in cands]
        at_start = [a for a, e in zip(scene.agents.ids, scene.agents.entry) if e == 0]
        assert set(obs) == set(at_start) and sorted(env.agents) == sorted(at_start)
        assert scene.n_background == 0 or not set(scene.bg.ids) & set(scene.agents.ids)
        assert env.possible_agents == [str(i) for i in sorted(traffic["vehicle_id"].unique())]

    def drawn(seed):
        with closing(NgsimI80ParallelEnv(traj, agents=6, horizon=20)) as env:
            env.reset(seed=seed)
            s = env.scene
            assert len(s.agents) == 6
            assert set(s.agents.vehicle_ids) <= set(window_candidates(traj, lanes, s.start_frame, 20))
            return s.start_frame, s.agents.ids

    assert drawn(3) == drawn(3)
    assert drawn(3) != drawn(4)
    listed = [int(cands[5]), int(cands[40]), int(cands[2])]
    with closing(NgsimI80ParallelEnv(traj, agents=listed, horizon=20, t_start_s=1.0)) as env:
        env.reset(seed=0)
        assert env.scene.agents.ids == [str(i) for i in sorted(listed)]
        env.reset(seed=1, options={"agents": [int(cands[7])]})  # options override
        assert env.scene.agents.ids == [str(int(cands[7]))]


def test_agent_pool_restricts_who_can_be_an_agent(traffic):
    traj = Trajectories(traffic)
    cands = window_candidates(traj, lane_map(), traj.frame_at(1.0), 20)
    pool = [int(i) for i in cands[::10]][::-1] + [int(cands[0])]  # unsorted, one twice
    with closing(NgsimI80ParallelEnv(traj, agents="all", horizon=20, t_start_s=1.0, agent_pool=pool)) as env:
        assert env.possible_agents == [str(i) for i in sorted(set(pool))]
        env.reset(seed=0)
        assert env.scene.agents.ids == env.possible_agents
        # the rest are background
        assert set(str(i) for i in cands) - set(env.possible_agents) <= set(env.scene.bg.ids)
    with closing(NgsimI80ParallelEnv(traj, agents=3, horizon=20, agent_pool=pool)) as env:
        for seed in range(3):
            env.reset(seed=seed)
            assert set(env.scene.agents.ids) <= set(env.possible_agents) and len(env.scene.agents) == 3
    n = len(set(pool))
    with pytest.raises(SceneError, match=rf"agents={n + 1} is larger than the {n} vehicles that could be agents"):
        NgsimI80ParallelEnv(traj, agents=n + 1, horizon=20, agent_pool=pool)
    with pytest.raises(SceneError, match=r"agent_pool id 99999 is absent from the data"):
        NgsimI80ParallelEnv(traj, horizon=20, agent_pool=[int(cands[0]), 99999])


# ---------------------------------------------------------------------------------------------- bad input
def _scene_for_bad_input():
    return straight_scene([{"id": 1, "x_m": 100.0, "y_m": LANE[3]},
                           {"id": 2, "x_m": 150.0, "y_m": LANE[2], "frames": 4},
                           {"id": 3, "x_m": 200.0, "y_m": LANE[4], "first": 25, "frames": 10}], 40)


def test_agents_that_cannot_be_met_are_refused_with_the_value():
    df = _scene_for_bad_input()
    with pytest.raises(SceneError, match=r"agent id 3 is absent from the window"):
        NgsimI80ParallelEnv(df, agents=[1, 3], horizon=10, t_start_s=0.0)
    with pytest.raises(SceneError, match=r"agent id 77 is absent from the data"):
        NgsimI80ParallelEnv(df, agents=[1, 77], horizon=10)
    with pytest.raises(SceneError, match=r"agents=3 is larger than the 2 vehicles that can be agents there"):
        NgsimI80ParallelEnv(df, agents=3, horizon=10, t_start_s=0.0)
    with pytest.raises(SceneError, match=r"agents=4 is larger than the 3 vehicles that could be agents"):
        NgsimI80ParallelEnv(df, agents=4, horizon=10)
    with pytest.raises(SceneError, match=r"vehicle ids \[1, 1\] hold duplicates"):
        NgsimI80ParallelEnv(df, agents=[1, 1], horizon=10, t_start_s=0.0)
    with closing(NgsimI80ParallelEnv(df, agents="all", horizon=10)) as env:
        with pytest.raises(SceneError, match=r"agent id 3 is absent from the window"):
            env.reset(seed=0, options={"agents": [3], "t_start_s": 0.0})
        with pytest.raises(SceneError, match=r"t_start_s=99.0 lies outside the data"):
            env.reset(seed=0, options={"t_start_s": 99.0})


@pytest.mark.parametrize("kw, error, message", [
    ({"on_event": "explode"}, ValueError, r"on_event must be one of \('remove', 'replay'\), got 'explode'"),
    ({"driver": "bus"}, ValueError,
     r"driver must be one of \('policy', 'expert', 'sumo'\) or an AgentDriver, got 'bus'"),
    ({"driver": 3}, ValueError, r"driver must be one of .*, got 3"),
    ({"background": "frozen"}, ValueError, r"background must be one of .*, got 'frozen'"),
    ({"agents": "some"}, SceneError, r"agents must be 'all', a number of agents or a list of vehicle ids, got 'some'"),
    ({"agents": 2.5}, SceneError, r"got 2.5"),
    ({"agents": True}, SceneError, r"got True"),
    ({"agents": 0}, SceneError, r"agents must be at least 1, got 0"),
    ({"agents": []}, SceneError, r"the list of vehicle ids is empty"),
    ({"render_mode": "human"}, ValueError, r"render_mode must be None or 'rgb_array', got 'human'"),
    ({"horizon": 0}, ValueError, r"horizon must be at least 1 step, got 0"),
])
def test_arguments_of_the_wrong_kind_are_refused(kw, error, message):
    with pytest.raises(error, match=message):
        NgsimI80ParallelEnv(_scene_for_bad_input(), **{"horizon": 10, "t_start_s": 0.0, **kw})


def test_bad_actions_are_refused_naming_the_agent_and_lose_nothing():
    with closing(NgsimI80ParallelEnv(_scene_for_bad_input(), agents=[1, 2], horizon=10, t_start_s=0.0)) as env:
        env.reset(seed=0)
        with pytest.raises(ValueError, match=r"no action for live agent '2' at t=0.0 s \(1 of 2 live agents"):
            env.step({"1": ZERO})
        with pytest.raises(ValueError, match=r"action given for agent '3', which is not live"):
            env.step({"1": ZERO, "2": ZERO, "3": ZERO})
        with pytest.raises(ValueError, match=r"action of agent 1 at t=0.0 s: \[nan, 0.0\] is not finite"):
            env.step({"1": [np.nan, 0.0], "2": ZERO})
        with pytest.raises(ValueError, match=r"action of agent 2 at t=0.0 s: \[0.0, 0.7\] is outside the bounds"):
            env.step({"1": ZERO, "2": [0.0, 0.7]})
        with pytest.raises(ValueError, match=r"agent 1 at t=0.0 s must have shape \(2,\)"):
            env.step({"1": [1.0, 0.0, 0.0], "2": ZERO})
        with pytest.raises(ValueError, match=r"actions must be a dict \{agent: action\}, got list"):
            env.step([ZERO, ZERO])
        # none of the refusals moved the episode on
        _, _, _, _, infos = env.step({"1": ZERO, "2": ZERO})
        assert infos["1"]["step"] == 1 and infos["1"]["position_error_m"] == pytest.approx(0.0, abs=1e-9)
        for _ in range(2):
            _, _, _, trunc, infos = env.step({"1": ZERO, "2": ZERO})
        assert trunc["2"] and infos["2"]["ended_by"] == "recording_end" and env.agents == ["1"]
        with pytest.raises(ValueError, match=r"action given for agent '2', which is not live at t=0.3 s"):
            env.step({"1": ZERO, "2": ZERO})
        assert env.step({"1": ZERO})[4]["1"]["step"] == 4


# ---------------------------------------------------------------------------------------------- life cycle
def _life_cycle_scene():
    """1 over the whole window; 2 enters at frame 5; 3 ends at frame 7; 4 enters at frame 12."""
    return straight_scene([{"id": 1, "x_m": 100.0, "y_m": LANE[3]},
                           {"id": 2, "x_m": 150.0, "y_m": LANE[5], "first": 5},
                           {"id": 3, "x_m": 200.0, "y_m": LANE[1], "frames": 8},
                           {"id": 4, "x_m": 250.0, "y_m": LANE[4], "first": 12, "frames": 20}], 40)


def test_agents_enter_at_their_first_frame_and_leave_at_their_last_or_the_horizon():
    env = NgsimI80ParallelEnv(_life_cycle_scene(), agents="all", horizon=20, t_start_s=0.0)
    with closing(env):
        obs, infos = env.reset(seed=0)
        assert env.scene.agents.ids == ["1", "2", "3", "4"]
        assert sorted(obs) == sorted(infos) == sorted(env.agents) == ["1", "3"]
        in_sumo = []
        for k in range(1, 21):
            actions = zeros(env)
            obs, rew, term, trunc, infos = env.step(actions)
            in_sumo.append(set(libsumo.vehicle.getIDList()))
            assert set(obs) == set(infos) == set(rew) == set(term) == set(trunc)
            assert not any(term.values())
            assert set(obs) == set(actions) | ({"2"} if k == 5 else set()) | ({"4"} if k == 12 else set())
            for info in infos.values():
                assert info["step"] == k and info["time_s"] == pytest.approx(0.1 * k)
                assert info["position_error_m"] == pytest.approx(0.0, abs=1e-9)
            if k in (5, 12):
                new = "2" if k == 5 else "4"
                assert new in env.agents and not trunc[new] and obs[new][FEATURE_INDEX["speed_mps"]] == 10.0
                assert infos[new]["ego_x_m"] == pytest.approx(infos[new]["recorded_x_m"])
            if k == 7:
                assert trunc["3"] and infos["3"]["ended_by"] == "recording_end" and "3" not in env.agents
            elif k < 20:
                assert not any(trunc.values()) and all(i["ended_by"] is None for i in infos.values())
        assert trunc == {"1": True, "2": True, "4": True}
        assert all(infos[a]["ended_by"] == "horizon" for a in trunc)
        assert env.agents == []
        assert "2" not in in_sumo[3] and "2" in in_sumo[4]            # inserted at step 5
        assert "3" in in_sumo[6] and all("3" not in s for s in in_sumo[7:])  # gone once it has ended
        with pytest.raises(RuntimeError, match="reset"):
            env.step({})


def test_a_window_without_a_live_agent_skips_to_the_next_entrant():
    env = NgsimI80ParallelEnv(_life_cycle_scene(), agents=[3, 4], horizon=20, t_start_s=0.0)
    with closing(env):
        obs, infos = env.reset(seed=0)
        assert list(obs) == ["3"] and infos["3"]["step"] == 0
        for _ in range(7):
            obs, _, _, trunc, infos = env.step(zeros(env))
        # 3's last step; nobody is live until 4 enters at step 12, which this step's dicts hand over
        assert trunc == {"3": True, "4": False} and infos["3"]["step"] == 7 and infos["4"]["step"] == 12
        assert env.agents == ["4"] and set(libsumo.vehicle.getIDList()) >= {"1", "2", "4"}
        _, infos = env.reset(seed=0, options={"agents": [2]})
        assert list(infos) == ["2"] and infos["2"]["step"] == 5 and infos["2"]["time_s"] == pytest.approx(0.5)


# ---------------------------------------------------------------------------------------------- collisions
def _rear_end_scene():
    """Agent 1 in lane 4 at 10 m/s, 7.4 m behind vehicle 2 at 8 m/s; 3 far ahead in lane 1;
    1's recording ends at frame 25."""
    return straight_scene([{"id": 1, "x_m": 100.0, "y_m": LANE[4], "frames": 26},
                           {"id": 2, "x_m": 112.0, "y_m": LANE[4], "speed_mps": 8.0},
                           {"id": 3, "x_m": 300.0, "y_m": LANE[1]}], 40)


def _drive_into_the_car_ahead(env):
    env.reset(seed=0)
    for k in range(1, 31):
        obs, _, term, trunc, infos = env.step({"1": FULL_THROTTLE, "3": ZERO})
        if term["1"]:
            return k, obs, term, trunc, infos
        assert infos["1"]["leader_id"] == 2 and infos["1"]["leader_gap_m"] > 0.0
    raise AssertionError("no collision")


def test_a_collision_terminates_the_agent_and_removes_it():
    env = NgsimI80ParallelEnv(_rear_end_scene(), agents=[1, 3], horizon=30, t_start_s=0.0, on_event="remove")
    with closing(env):
        k, obs, term, trunc, infos = _drive_into_the_car_ahead(env)
        assert 10 <= k <= 16 and not trunc["1"] and not term["3"]
        assert obs["1"][FEATURE_INDEX["collision"]] == 1.0 and infos["1"]["collision"]
        assert infos["1"]["ended_by"] == "collision" and not infos["1"]["handed_back"]
        assert env.event_counts == {"collision": 1, "offroad": 0, "reversing": 0, "handed_back": 0, "removed": 1}
        assert env.agents == ["3"] and "1" in libsumo.vehicle.getIDList()
        env.step({"3": ZERO})
        assert "1" not in libsumo.vehicle.getIDList() and "2" in libsumo.vehicle.getIDList()
        with pytest.raises(ValueError, match=r"agent '1', which is not live"):
            env.step({"1": ZERO, "3": ZERO})


def test_without_terminate_on_flags_an_agent_drives_on_through_its_collision():
    env = NgsimI80ParallelEnv(_rear_end_scene(), agents=[1, 3], horizon=30, t_start_s=0.0, terminate_on_flags=False)
    with closing(env):
        env.reset(seed=0)
        flagged = []
        for k in range(1, 26):  # to 1's last recorded frame
            obs, _, term, trunc, infos = env.step({"1": FULL_THROTTLE, "3": ZERO})
            flagged.append(infos["1"]["collision"])
            assert not term["1"] and env.event_counts["collision"] == 0
            assert infos["1"]["ended_by"] == (None if k < 25 else "recording_end")
            assert (obs["1"][FEATURE_INDEX["collision"]] == 1.0) == infos["1"]["collision"]
        first = flagged.index(True)
        after = flagged[first:] + [False]
        assert 9 <= first <= 15 and after.index(False) >= 5  # on into 2 (and through it): in collision for steps
        assert trunc["1"] and "1" not in env.agents


def test_a_collision_with_on_event_replay_hands_the_vehicle_back_to_its_recording():
    env = NgsimI80ParallelEnv(_rear_end_scene(), agents=[1, 3], horizon=30, t_start_s=0.0, on_event="replay")
    with closing(env):
        k, obs, term, _, infos = _drive_into_the_car_ahead(env)
        assert infos["1"]["collision"] and infos["1"]["ended_by"] == "collision" and infos["1"]["handed_back"]
        assert env.event_counts == {"collision": 1, "offroad": 0, "reversing": 0, "handed_back": 1, "removed": 0}
        assert env.agents == ["3"]
        driven_x = infos["1"]["ego_x_m"]
        for j in range(k + 1, 31):
            obs, _, _, _, infos = env.step({"3": ZERO})
            assert set(obs) == {"3"}
            if j <= 25:  # its recording: front bumper at 100 + 10 t, lane 4's centre
                x, y = libsumo.vehicle.getPosition("1")
                assert x == pytest.approx(100.0 + j, abs=0.5) and y == pytest.approx(LANE[4], abs=0.5)
                if j <= k + 2:
                    assert x < driven_x - 2.0  # back from where the collision left it
            else:
                assert "1" not in libsumo.vehicle.getIDList()  # out after its last recorded frame
        assert env.event_counts["handed_back"] == 1 and infos["3"]["ended_by"] == "horizon"


def test_two_agents_driven_into_each_other_both_collide_and_see_each_other():
    scene = straight_scene([{"id": 1, "x_m": 100.0, "y_m": LANE[4]},
                            {"id": 2, "x_m": 112.0, "y_m": LANE[4], "speed_mps": 8.0}], 40)
    with closing(NgsimI80ParallelEnv(scene, agents="all", horizon=30, t_start_s=0.0)) as env:
        obs, infos = env.reset(seed=0)
        assert env.scene.n_background == 0  # all that either can see is the other agent
        for _ in range(30):
            x1, x2 = infos["1"]["ego_x_m"], infos["2"]["ego_x_m"]
            # agent 1's front beam ends at 2's rear bumper, 2's rear beam at 1's front bumper
            assert obs["1"][BEAM_AHEAD] == pytest.approx((x2 - 4.6) - (x1 - 2.3), abs=1e-3)
            assert obs["2"][BEAM_BEHIND] == pytest.approx((x2 - 2.3) - x1, abs=1e-3)
            assert infos["1"]["leader_id"] == 2 and infos["1"]["leader_gap_m"] == pytest.approx(x2 - 4.6 - x1)
            assert infos["2"]["leader_id"] == 0 and obs["2"][BEAM_AHEAD] == 100.0
            obs, _, term, _, infos = env.step({"1": FULL_THROTTLE, "2": FULL_BRAKE})
            if any(term.values()):
                break
        assert term == {"1": True, "2": True} and 5 <= infos["1"]["step"] <= 12
        assert infos["1"]["collision"] and infos["2"]["collision"]
        assert (infos["1"]["collision_id"], infos["2"]["collision_id"]) == (2, 1)   # each names the other
        assert infos["1"]["ended_by"] == infos["2"]["ended_by"] == "collision"
        assert env.event_counts["collision"] == 2 and env.agents == []


@pytest.mark.parametrize("cause, y, speed, action, on_event", [
    ("offroad", LANE[1], 15.0, [0.0, 0.5], "replay"),     # steered off the left edge: handed back
    ("reversing", LANE[2], 1.0, [-5.0, 0.0], "remove"),   # braked through 0 m/s: removed
])
def test_offroad_and_reversing_end_an_agent_and_are_counted(cause, y, speed, action, on_event):
    scene = straight_scene([{"id": 1, "x_m": 300.0, "y_m": y, "speed_mps": speed},
                            {"id": 2, "x_m": 150.0, "y_m": LANE[4]}], 60)
    with closing(NgsimI80ParallelEnv(scene, agents="all", horizon=50, t_start_s=0.0, on_event=on_event)) as env:
        env.reset(seed=0)
        for _ in range(50):
            _, _, term, _, infos = env.step({"1": np.array(action, np.float32), "2": ZERO})
            if term["1"]:
                break
        info = infos["1"]
        assert info[cause] and not info["collision"] and info["ended_by"] == cause and env.agents == ["2"]
        replayed = on_event == "replay"
        assert info["handed_back"] == replayed
        assert env.event_counts == {"collision": 0, "offroad": int(cause == "offroad"),
                                    "reversing": int(cause == "reversing"), "handed_back": int(replayed),
                                    "removed": int(not replayed)}
        env.step({"2": ZERO})
        assert ("1" in libsumo.vehicle.getIDList()) == replayed


# ---------------------------------------------------------------------------------------------- expert replay
def test_expert_agents_reproduce_every_recording(traffic):
    traj = Trajectories(traffic)
    rec = traffic.set_index(["vehicle_id", "frame"])[["speed_mps", "heading_rad"]]
    rec = {key: row for key, row in zip(rec.index, rec.to_numpy())}
    with closing(NgsimI80ParallelEnv(traj, agents="all", horizon=20, driver="expert")) as env:
        (_, infos), steps = run_episode(env, seed=5)
        scene = env.scene
        assert len(scene.agents) > 100 and len(steps) == 20
        assert all(np.array_equal(i["ego_action"], [0.0, 0.0]) for i in infos.values())
        ended, checked = {}, 0
        last = infos
        for _, _, term, trunc, infos in steps:
            for name, info in infos.items():
                assert info["position_error_m"] == 0.0, (name, info["step"])
                if name in last:  # stepped, not just entered: the recording's finite differences
                    f = scene.start_frame + info["step"]
                    (v1, h1), (v0, h0) = rec[(int(name), f)], rec[(int(name), f - 1)]
                    expected = [(v1 - v0) / 0.1, np.arctan2(np.sin(h1 - h0), np.cos(h1 - h0)) / 0.1]
                    np.testing.assert_allclose(info["ego_action"], expected, atol=1e-9)
                    np.testing.assert_allclose(last[name]["expert_action"], info["ego_action"], atol=1e-12)
                    checked += 1
                assert not term[name]
                if trunc[name]:
                    ended[name] = (info["ended_by"], info["step"])
            last = infos
        assert checked > 2000
        a = scene.agents
        assert ended == {n: ("horizon" if x == 20 else "recording_end", x) for n, x in zip(a.ids, a.exit.tolist())}
        assert sum(env.event_counts.values()) == 0


# ---------------------------------------------------------------------------------------------- FCD
def _fcd_episodes(traffic, tmp_path):
    path = tmp_path / "ep{episode}.xml"
    env = NgsimI80ParallelEnv(traffic, agents=5, horizon=10, driver="expert", fcd_output=path)
    with closing(env):
        run_episode(env, seed=2)
        scene = env.scene
        env.reset(seed=3)
        env.step(zeros(env))
    assert (tmp_path / "ep1.xml").is_file()
    return read_fcd(tmp_path / "ep0.xml"), scene


def test_fcd_holds_every_agent_and_background_vehicle_with_the_agents_typed_agent(traffic, tmp_path):
    fcd, scene = _fcd_episodes(traffic, tmp_path)
    agents, bg = set(scene.agents.ids), set(scene.bg.ids)
    assert set(fcd["vehicle_id"]) == agents | bg and len(agents) == 5 and len(bg) > 100
    is_agent = fcd["vehicle_id"].isin(agents)
    assert (fcd.loc[is_agent, "vehicle_type"] == AGENT_TYPE).all()
    assert (fcd.loc[~is_agent, "vehicle_type"] == "DEFAULT_VEHTYPE").all()
    assert fcd["time_s"].min() == pytest.approx(scene.t0_s) and fcd["time_s"].max() == pytest.approx(scene.t0_s + 1.0)
    # the agents (expert-driven) sit at their recorded front bumpers, at every step they are in the window
    a = scene.agents
    rows = fcd[is_agent]
    i = np.array([a.ids.index(v) for v in rows["vehicle_id"]])
    k = np.rint((rows["time_s"].to_numpy() - scene.t0_s) / 0.1).astype(int)
    np.testing.assert_allclose(rows["x_m"], a.x[i, k], atol=0.01)
    np.testing.assert_allclose(rows["y_m"], a.y[i, k], atol=0.01)
    assert len(rows) == int((a.exit - a.entry + 1).sum())


# ---------------------------------------------------------------------------------------------- rendering
def _red(img):
    return int(((img[..., 0] > 200) & (img[..., 1] < 100) & (img[..., 2] < 100)).sum())


def test_rgb_array_frames_show_the_agents_in_red(traffic):
    with closing(NgsimI80ParallelEnv(traffic, agents=5, horizon=3, render_mode="rgb_array")) as env:
        assert env.render() is None  # nothing to draw before the first reset
        env.reset(seed=0)
        img = env.render()
        assert img.shape == (240, 1600, 3) and img.dtype == np.uint8
        assert _red(img) > 20
        few = _red(img)
        env.reset(seed=0, options={"agents": "all"})
        assert _red(env.render()) > 5 * few  # about 30 times as many agents
        while env.agents:
            env.step(zeros(env))
        assert _red(env.render()) == 0  # none live: no red
    with closing(NgsimI80ParallelEnv(traffic, agents=5, horizon=3)) as env:
        env.reset(seed=0)
        assert env.render() is None


# ---------------------------------------------------------------------------------------------- seeding
def test_the_same_seed_gives_the_same_episode_and_a_seedless_reset_continues_the_stream(traffic):
    traj = Trajectories(traffic)

    def episodes():
        with closing(NgsimI80ParallelEnv(traj, agents=4, horizon=8, background="reactive")) as env:
            (obs, _), steps = run_episode(env, lambda e: {a: np.array([1.0, 0.01], np.float32) for a in e.agents},
                                          seed=7)
            first = (env.scene.start_frame, env.scene.agents.ids, obs, [s[0] for s in steps])
            env.reset()
            return first, (env.scene.start_frame, env.scene.agents.ids)

    (start_a, ids_a, obs_a, steps_a), second_a = episodes()
    (start_b, ids_b, obs_b, steps_b), second_b = episodes()
    assert (start_a, ids_a) == (start_b, ids_b) and second_a == second_b
    assert second_a != (start_a, ids_a)  # the seedless reset drew on from the stream
    assert obs_a.keys() == obs_b.keys() and len(steps_a) == len(steps_b) >= 3
    for a, b in zip([obs_a] + steps_a, [obs_b] + steps_b):
        assert a.keys() == b.keys()
        for name in a:
            np.testing.assert_array_equal(a[name], b[name])
    with closing(NgsimI80ParallelEnv(traj, agents=4, horizon=8)) as env:
        env.reset()  # never seeded
        assert len(env.scene.agents) == 4


# ---------------------------------------------------------------------------------------------- lidar_scan_many
def _rectangles(rng, n, spread=(120.0, 30.0)):
    cx, cy = rng.uniform(-spread[0], spread[0], n), rng.uniform(-spread[1], spread[1], n)
    return (cx, cy, rng.uniform(-np.pi, np.pi, n), rng.uniform(3.0, 14.0, n), rng.uniform(1.5, 2.6, n),
            rng.normal(15, 5, n), rng.normal(0, 2, n))


def _single_scans(origins, headings, ego_v, rects, own, rel, max_range=100.0):
    cx, cy, h, ln, wd, vx, vy = rects
    out = []
    for i in range(len(origins)):
        keep = np.arange(cx.size) != own[i]
        out.append(geometry.lidar_scan(origins[i], headings[i], cx[keep], cy[keep], h[keep], ln[keep], wd[keep],
                                       vx[keep], vy[keep], ego_v[i], rel, max_range))
    return np.array([r for r, _ in out]), np.array([q for _, q in out])


def test_lidar_many_from_inside_another_rectangle_is_zero_on_every_beam():
    rng = np.random.default_rng(0)
    rects = _rectangles(rng, 40)
    cx, cy, h = rects[:3]
    # vehicle 3 is moved onto vehicle 7; origin 0 lies inside 7 (its own vehicle 3 left out), origin 1
    # is 3's centre as no vehicle's origin, origin 2 is vehicle 9's (outside every other rectangle)
    cx[3], cy[3] = cx[7] + 0.4, cy[7] - 0.2
    origins = np.array([[cx[7] + 0.3 * np.cos(h[7]), cy[7] + 0.3 * np.sin(h[7])], [cx[3], cy[3]], [cx[9], cy[9]]])
    own = np.array([3, -1, 9])
    headings, ego_v = rng.uniform(-np.pi, np.pi, 3), rng.normal(0, 5, (3, 2))
    rel = geometry.beam_angles(20)
    ranges, rates = geometry.lidar_scan_many(origins, headings, ego_v, *rects, rel, 100.0, own=own)
    r1, q1 = _single_scans(origins, headings, ego_v, rects, own, rel)
    assert np.all(ranges[0] == 0.0) and np.all(ranges[1] == 0.0)  # inside 7; inside 3 (not its own)
    assert np.any(ranges[2] > 0.0)
    np.testing.assert_array_equal(ranges, r1)
    np.testing.assert_array_equal(rates, q1)


def test_lidar_many_with_uneven_beams_tests_every_beam_and_equals_single_scans():
    rng = np.random.default_rng(1)
    rects = _rectangles(rng, 120)
    rel = np.array([0.0, 0.05, 0.4, 1.3, 2.9, 3.1416, 4.2, 5.0, 6.1])    # not 2 pi k / n
    odd = np.array([0.01, 2.0 * np.pi / 3, 4.0 * np.pi / 3])              # evenly spaced, but shifted
    n = 60
    own = rng.choice(120, n, replace=False)
    origins = np.stack([rects[0][own], rects[1][own]], 1) + rng.normal(0, 0.3, (n, 2))
    headings, ego_v = rects[2][own], rng.normal(0, 5, (n, 2))
    for beams in (rel, odd):
        ranges, rates = geometry.lidar_scan_many(origins, headings, ego_v, *rects, beams, 100.0, own=own)
        r1, q1 = _single_scans(origins, headings, ego_v, rects, own, beams)
        assert ranges.shape == (n, beams.size)
        np.testing.assert_array_equal(ranges, r1)
        np.testing.assert_array_equal(rates, q1)
        assert (ranges < 100.0).mean() > 0.1


def test_lidar_many_in_a_dense_random_scene_equals_single_scans_bit_for_bit():
    rng = np.random.default_rng(2)
    rects = _rectangles(rng, 300, spread=(150.0, 12.0))
    n = 100
    own = np.where(rng.random(n) < 0.8, rng.choice(300, n, replace=False), -1)  # a fifth are no vehicle
    base = np.where(own[:, None] >= 0, np.stack([rects[0][own], rects[1][own]], 1),
                    rng.uniform([-150, -12], [150, 12], (n, 2)))
    origins = base + rng.normal(0, 0.2, (n, 2))
    headings, ego_v = rng.uniform(-np.pi, np.pi, n), rng.normal(10, 5, (n, 2))
    rel = geometry.beam_angles(20)
    ranges, rates = geometry.lidar_scan_many(origins, headings, ego_v, *rects, rel, 100.0, own=own)
    r1, q1 = _single_scans(origins, headings, ego_v, rects, own, rel)
    np.testing.assert_array_equal(ranges, r1)
    np.testing.assert_array_equal(rates, q1)
    assert (ranges < 100.0).mean() > 0.5 and (ranges == 0.0).any() and (own < 0).sum() >= 10


def test_sumo_drives_the_agents_when_asked_and_they_are_read_back(traffic):
    """driver="sumo": SUMO's models drive every agent; the env's poses are SUMO's, the actions the realised ones."""
    env = NgsimI80ParallelEnv(traffic, agents=20, horizon=30, driver="sumo", terminate_on_flags=False)
    obs, _ = env.reset(seed=2)
    moved = 0
    try:
        prev = {}
        while env.agents:
            names = list(env.agents)
            obs, _, term, trunc, infos = env.step({n: np.zeros(2) for n in names})
            in_sumo = set(libsumo.vehicle.getIDList())
            for n in names:
                i = infos[n]
                if n in in_sumo and not i["left_network"]:
                    x, y = libsumo.vehicle.getPosition(n)
                    assert (i["ego_x_m"], i["ego_y_m"]) == pytest.approx((x, y), abs=1e-9)
                    assert i["ego_speed_mps"] == pytest.approx(libsumo.vehicle.getSpeed(n), abs=1e-9)
                if n in prev:
                    accel = (i["ego_speed_mps"] - prev[n]) / 0.1
                    assert i["ego_action"][0] == pytest.approx(accel, abs=1e-6)   # the realised acceleration
                prev[n] = i["ego_speed_mps"]
                moved += i["position_error_m"] > 0.01
    finally:
        env.close()
    assert moved > 0  # SUMO's drivers do not follow the recordings exactly
