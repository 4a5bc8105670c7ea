"""``NgsimI80Parallel-v0``: many vehicles of one I-80 time window driven at once in one libsumo
simulation, as a PettingZoo ``ParallelEnv``.

Episode
-------
``reset`` picks a window of ``horizon`` steps of 0.1 s (``t_start_s``, or drawn with the seed) and
its agents (:func:`~ngsim_gail.envs.multiscene.choose_agents`: ``"all"`` vehicles that can be
agents, ``K`` drawn with the seed, or a list of vehicle ids), reloads SUMO at the window's start and
inserts the vehicles recorded at its first frame. Agent names are the vehicles' ids as strings, which
are also their SUMO ids (so FCD rows name them); they are added with the SUMO vehicle type
:data:`AGENT_TYPE` (resized, each runs on SUMO's own copy ``agent@ID``, which
:func:`~ngsim_gail.envs.fcd.read_fcd` reads as ``agent``).

Each ``step(actions)`` takes one action per live agent (``(accel_mps2, turn_rate_radps)``, the
single-ego env's kinematic model; with ``driver="expert"`` the agents follow their recordings and
the actions are checked, then ignored), moves the background exactly as ``NgsimI80-v0`` does
(``"replay"`` or ``"reactive"``), inserts the agents whose recording starts at this step, steps
SUMO once for all, and computes every live agent's 52 features with the single-ego env's own code
(:func:`~ngsim_gail.envs.observation.observe`, one array operation for all agents: each sees the
background and the other agents).

An agent's episode ends:

* at its last recorded frame in the window, or at the horizon: ``truncated``;
* on a collision, off-road (leaving the network counts, as for the single ego) or reversing flag:
  ``terminated`` (unless ``terminate_on_flags=False``). ``on_event="remove"`` takes the vehicle out
  of the simulation; ``on_event="replay"`` hands it back to its recording, which it then follows
  as background until its last frame. Either way its last info says so (``ended_by``,
  ``handed_back``) and :attr:`NgsimI80ParallelEnv.event_counts` counts it.

The episode ends when no agent is live and none is still to enter (steps in which none is live
are skipped inside ``step``: the agents entering next appear in its dicts). The env gives no
reward (always 0.0): the learner supplies it.
"""

from __future__ import annotations

import functools
from abc import ABC, abstractmethod
from pathlib import Path

import libsumo
import numpy as np
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

import sumo_networks as net
from ngsim_gail.base.schema import FRAME_S

from . import geometry, kinematics
from .backgrounds import Background, make_background
from .drivers import make_strategy
from .multiscene import MultiScene, check_agents_spec, choose_agents, make_multi_scene, window_candidates
from .observation import Rectangles, brake_penalties, observe
from .replay import AGENT_TYPE, SimulationError, add_routes
from .safety import BoundInputs
from .scene import SceneError
from .setup import I80Setup

ON_EVENT = ("remove", "replay")
"""What happens to an agent whose episode ends on a collision, off-road or reversing flag."""

PENDING, LIVE, REPLAYED, GONE = range(4)
"""An agent's state: not entered yet, driven, handed back to its recording, out of the simulation."""
_NONE = np.empty(0, dtype=np.int64)


class AgentDriver(ABC):
    """How the agents' next poses are made (one object for all agents of the env). By default the env
    places each agent in SUMO at the pose :meth:`next_poses` gives (``moveToXY``, SUMO's own models
    off); a driver with ``places = False`` leaves the agents to SUMO and reads them back instead."""

    name: str = ""
    places: bool = True
    """Whether the env places the agents at :meth:`next_poses`'s poses (else SUMO drives them)."""

    @abstractmethod
    def next_poses(self, scene: MultiScene, idx: np.ndarray, k: int, pose: np.ndarray, actions: np.ndarray):
        """Poses ``(x, y, heading, speed)`` (arrays over ``idx``) at step ``k`` of agents ``idx``
        from their poses ``pose`` (4, len(idx)) at ``k - 1`` and the checked actions (len(idx), 2);
        returns ``(pose, applied actions)``."""

    def insert(self, vid: str) -> None:
        """Once the agent ``vid`` is added to SUMO: take its driving from SUMO's models."""
        v = libsumo.vehicle
        v.setSpeedMode(vid, 0)
        v.setLaneChangeMode(vid, 0)

    def read_back(self, ids: list[str], pose: np.ndarray):
        """For a driver that does not place: the agents' poses (4, n) after SUMO's step and the
        actions they amount to (n, 2), from their poses ``pose`` before it."""
        raise NotImplementedError


class PolicyAgents(AgentDriver):
    """The actions drive the agents through the kinematic model of :mod:`~ngsim_gail.envs.kinematics`."""

    name = "policy"

    def next_poses(self, scene, idx, k, pose, actions):
        x, y, h, v = kinematics.integrate(*pose, actions[:, 0], actions[:, 1], FRAME_S)
        return np.stack([x, y, h, v]), actions


class ExpertAgents(AgentDriver):
    """The agents follow their recordings; the recording's own actions are reported as applied."""

    name = "expert"

    def next_poses(self, scene, idx, k, pose, actions):
        a = scene.agents
        return (np.stack([a.x[idx, k], a.y[idx, k], a.heading[idx, k], a.speed[idx, k]]),
                a.actions[idx, k - 1])


class SumoAgents(AgentDriver):
    """SUMO's own car-following and lane-change models drive the agents from their recorded entry;
    the actions are checked, then ignored, and the realised ones (finite differences of SUMO's speed
    and heading) are reported: the "SUMO drives everyone" baseline of a multi-agent evaluation."""

    name = "sumo"
    places = False

    def next_poses(self, scene, idx, k, pose, actions):
        return pose, actions  # SUMO moves them in the simulation step; read_back reports where

    def insert(self, vid):
        pass  # its own models stay on; the env's first moveToXY puts it onto its route's lane

    def read_back(self, ids, pose):
        v = libsumo.vehicle
        out = np.empty((4, len(ids)))
        for j, vid in enumerate(ids):
            (out[0, j], out[1, j]), out[3, j] = v.getPosition(vid), v.getSpeed(vid)
            out[2, j] = net.sumo_angle_to_heading(v.getAngle(vid))
        accel, turn = kinematics.realised_actions(np.stack([pose[3], out[3]], axis=-1),
                                                  np.stack([pose[2], out[2]], axis=-1), FRAME_S)
        return out, np.concatenate([accel, turn], axis=1)


AGENT_DRIVERS: dict[str, type[AgentDriver]] = {d.name: d for d in (PolicyAgents, ExpertAgents, SumoAgents)}


def make_agent_driver(driver: str | AgentDriver) -> AgentDriver:
    """``driver`` itself, or a new instance of the class :data:`AGENT_DRIVERS` names."""
    return make_strategy(driver, AGENT_DRIVERS, AgentDriver, "driver")


class NgsimI80ParallelEnv(I80Setup, ParallelEnv):
    """PettingZoo parallel env of many policy-driven vehicles in replayed NGSIM I-80 traffic.

    Parameters
    ----------
    trajectories:
        Cleaned-trajectory Parquet path, DataFrame or :class:`~ngsim_gail.envs.scene.Trajectories`.
    agents:
        ``"all"`` (every vehicle of the window that can be an agent: recorded at two frames or
        more without gaps, first on a lane), an int K (drawn per reset with the seed) or a list of
        vehicle ids; ``reset(options={"agents": ...})`` overrides it.
    horizon:
        Steps per episode (default 100 = 10 s).
    t_start_s:
        Data time (s) of the window's first frame; ``None`` draws it per reset (with a list of
        ids: the first of their first frames); ``options["t_start_s"]`` overrides it.
    agent_pool:
        Vehicle ids that may be agents (e.g. the training vehicles); the others stay background.
        ``None``: every vehicle. ``possible_agents`` are these ids as strings.
    driver:
        ``"policy"``, ``"expert"`` (the recordings: expert data for many vehicles in one pass),
        ``"sumo"`` (SUMO's own models drive the agents from their recorded entry), or an
        :class:`AgentDriver`.
    background:
        ``"replay"`` or ``"reactive"``, as for ``NgsimI80-v0``, or a
        :class:`~ngsim_gail.envs.backgrounds.Background`.
    on_event:
        ``"remove"`` or ``"replay"``: what becomes of an agent ended by a flag (module doc).
    n_beams, max_range_m, fcd_output, render_mode, net_file, sumo_options, accel_bounds_mps2,
    turn_rate_bounds_radps, terminate_on_flags, safety:
        As for :class:`~ngsim_gail.envs.env.NgsimI80Env` (``safety`` caps every agent's acceleration).
        The FCD file holds every vehicle, the agents with vehicle type :data:`AGENT_TYPE`.
    """

    metadata = {"name": "NgsimI80Parallel-v0", "render_modes": ["rgb_array"], "render_fps": int(round(1 / FRAME_S))}

    def __init__(self, trajectories, agents="all", horizon: int = 100, t_start_s: float | None = None,
                 agent_pool=None, driver: str | AgentDriver = "policy", background: str | Background = "replay",
                 on_event: str = "remove", n_beams: int = 20, max_range_m: float = 100.0,
                 fcd_output: str | Path | None = None, render_mode: str | None = None,
                 net_file: str | Path = net.I80_NET, sumo_options: list[str] | None = None,
                 accel_bounds_mps2: tuple[float, float] = kinematics.ACCEL_BOUNDS_MPS2,
                 turn_rate_bounds_radps: tuple[float, float] = kinematics.TURN_RATE_BOUNDS_RADPS,
                 terminate_on_flags: bool = True, safety=None):
        self.driver, self.background = make_agent_driver(driver), make_background(background)
        if on_event not in ON_EVENT:
            raise ValueError(f"on_event must be one of {ON_EVENT}, got {on_event!r}")
        check_agents_spec(agents)
        self._setup(trajectories, horizon, n_beams, max_range_m, fcd_output, render_mode, net_file, sumo_options,
                    accel_bounds_mps2, turn_rate_bounds_radps, terminate_on_flags, safety)
        self.agent_spec, self.t_start_s, self.on_event = agents, t_start_s, on_event
        known = self.traj.first_frame.index.to_numpy()
        if agent_pool is None:
            self.agent_pool = None
            pool = known
        else:
            pool = np.unique(np.asarray([int(i) for i in agent_pool], dtype=np.int64))
            absent = pool[~np.isin(pool, known)]
            if absent.size:
                raise SceneError(f"{self.traj.name}: agent_pool id {int(absent[0])} is absent from the data")
            self.agent_pool = pool
        self.possible_agents = [str(int(i)) for i in pool]
        if isinstance(agents, (int, np.integer)) and int(agents) > len(pool):
            raise SceneError(f"{self.traj.name}: agents={int(agents)} is larger than the {len(pool)} vehicles "
                             "that could be agents")
        self._scene: MultiScene | None = None
        self.agents: list[str] = []
        self.event_counts: dict[str, int] = {}
        self._np_random = None
        if t_start_s is not None or not isinstance(agents, (str, int, np.integer)):
            # a fixed window or a fixed list: check now that it can be met
            self._choose({}, np.random.default_rng(0))

    # ------------------------------------------------------------------ PettingZoo API
    @functools.cache  # noqa: B019  (the API wants the same object per agent)
    def observation_space(self, agent):
        return self._obs_space

    @functools.cache  # noqa: B019
    def action_space(self, agent):
        return self._act_space

    @property
    def scene(self) -> MultiScene | None:
        """The current episode's :class:`~ngsim_gail.envs.multiscene.MultiScene`."""
        return self._scene

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None or self._np_random is None:
            self._np_random, _ = seeding.np_random(seed)
        options = options or {}
        self._ready = False
        start, ids = self._choose(options, self._np_random)
        scene = make_multi_scene(self.traj, self.lanes, start, self.horizon, ids)
        self._scene = scene
        fcd = self._next_fcd_path()
        self._sumo.load(scene.t0_s, seed=int(self._np_random.integers(2**31 - 1)), extra=self.sumo_options,
                        fcd_path=fcd, net_file=self.net_file)
        add_routes()
        n = len(scene.agents)
        self._status = np.full(n, PENDING)
        self._pose = np.full((4, n), np.nan)         # x, y, heading, speed (front bumper, m, rad, m/s)
        self._action = np.zeros((n, 2))
        self._bound_inputs = BoundInputs.empty(n)   # what the safety bound sees: the last step's observation
        self._limited = np.zeros(n, dtype=bool)  # the safety bound acted in the last step
        self._segment = np.zeros(n, dtype=np.int64)
        order = np.argsort(scene.agents.entry, kind="stable")
        steps, first = np.unique(scene.agents.entry[order], return_index=True)
        self._entries = dict(zip(steps.tolist(), np.split(order, first[1:])))  # step -> agents entering then
        self._k, self._count = 0, 0
        self._arrived: set[str] = set()
        self._to_remove: list[int] = []
        self.event_counts = {"collision": 0, "offroad": 0, "reversing": 0, "handed_back": 0, "removed": 0}
        self.background.start_many(scene)
        entered = self._advance(0)
        obs, infos = self._observe(0, entered)
        if not entered.size:
            obs, infos = self._skip_to_next_entry()
        self.agents = self._live_names()
        self._ready = bool(self.agents)
        return obs, infos

    def step(self, actions):
        self._check_steppable()
        scene = self._scene
        live = np.flatnonzero(self._status == LIVE)
        acts = self._checked_actions(actions, live)
        if self.safety is not None:
            acts, self._limited[live] = self.safety.apply(acts, self._bound_inputs.take(live), *self._action_bounds)
        self._ready = False  # until this step has fully succeeded
        k = self._k + 1
        self._pose[:, live], self._action[live] = self.driver.next_poses(scene, live, k, self._pose[:, live], acts)
        self._k = k
        entered = self._advance(k)
        obs, infos = self._observe(k, np.concatenate([live, entered]) if entered.size else live)
        rewards = {}
        terminated, truncated = {}, {}
        fi = self.feature_index["flags"]
        a = scene.agents
        for i in live.tolist():
            name = a.ids[i]
            flags = obs[name][fi]
            gone = name in self._arrived
            term = bool(flags.any()) if self.terminate_on_flags else gone
            trunc = (k >= a.exit[i] or k >= self.horizon) and not term
            rewards[name], terminated[name], truncated[name] = 0.0, term, trunc
            if term:
                self._end_on_event(i, infos[name], gone)
            elif trunc:
                self._status[i] = GONE
                self._to_remove.append(i)
                infos[name]["ended_by"] = "horizon" if k >= self.horizon else "recording_end"
        for i in entered.tolist():
            name = a.ids[i]
            rewards[name], terminated[name], truncated[name] = 0.0, False, False
        if not (self._status == LIVE).any():
            more_obs, more_infos = self._skip_to_next_entry()
            for name in more_obs:
                obs[name], infos[name] = more_obs[name], more_infos[name]
                rewards[name], terminated[name], truncated[name] = 0.0, False, False
        self.agents = self._live_names()
        self._ready = bool(self.agents)
        return obs, rewards, terminated, truncated, infos

    def close(self):
        self._ready = False
        self.agents = []
        self._sumo.close()

    def render(self):
        if self.render_mode != "rgb_array" or self._scene is None:
            return None
        from .render import draw_frame  # matplotlib only when rendering

        scene, k = self._scene, min(self._k, self.horizon)
        bg = self.background.state_many(scene, k)
        live = np.flatnonzero(self._status == LIVE)
        replayed = np.flatnonzero(self._status == REPLAYED)
        poses = self._poses_at(k, replayed)
        length, width = scene.agents.length, scene.agents.width
        cx, cy = geometry.box_centres(*self._pose[:2, live], self._pose[2, live], length[live])
        agents = geometry.box_corners(cx, cy, self._pose[2, live], length[live], width[live])
        rx, ry = geometry.box_centres(poses[0], poses[1], poses[2], length[replayed])
        others = np.concatenate([geometry.box_corners(bg.cx, bg.cy, bg.heading, bg.length, bg.width).reshape(-1, 4, 2),
                                 geometry.box_corners(rx, ry, poses[2], length[replayed],
                                                      width[replayed]).reshape(-1, 4, 2)])
        span = self.lanes.x_max - self.lanes.x_min
        return draw_frame(self.lanes, agents, others, np.zeros(2), np.empty((0, 2)), self.lanes.x_min,
                          title=f"{scene.name}  t={scene.time_of(k):.1f} s  {len(live)} live agents "
                                f"(red), driver={self.driver.name}",
                          width_px=1600, height_px=240, view_m=(0.0, span))

    # ------------------------------------------------------------------ choosing the window and agents
    def _choose(self, options: dict, rng: np.random.Generator) -> tuple[int, np.ndarray]:
        """The window's first frame and the agents' ids for a reset."""
        spec = options.get("agents", self.agent_spec)
        check_agents_spec(spec)
        t = options.get("t_start_s", self.t_start_s)
        traj = self.traj
        first, last = int(traj.frame[0]), int(traj.frame[-1])
        listed = not isinstance(spec, (str, int, np.integer))
        if t is not None:
            start = traj.frame_at(float(t))
            if not first <= start <= last:
                raise SceneError(f"{traj.name}: t_start_s={t} lies outside the data "
                                 f"(t=[{traj.time_s[0]}, {traj.time_s[-1]}] s)")
            starts = [start]
        elif listed:
            ids = [int(i) for i in spec]
            absent = [i for i in ids if i not in traj.first_frame.index]
            if absent:
                raise SceneError(f"{traj.name}: agent id {absent[0]} is absent from the data")
            starts = [int(traj.first_frame.loc[ids].min())]
        else:
            # a few tries at a window holding some (K) possible agents
            starts = rng.integers(first, max(first, last - self.horizon) + 1, size=20).tolist()
        for n_try, start in enumerate(starts):
            cands = window_candidates(traj, self.lanes, start, self.horizon, self.agent_pool)
            where = f"{traj.name}, window t=[{traj.time_of(start):.1f}, {traj.time_of(start + self.horizon):.1f}] s"
            short = cands.size == 0 or (isinstance(spec, (int, np.integer)) and int(spec) > cands.size)
            if short and n_try < len(starts) - 1:
                continue
            if self.agent_pool is not None:
                where += f" (agents drawn from the {len(self.agent_pool)} vehicles of agent_pool)"
            return start, choose_agents(cands, spec, rng, where)
        raise AssertionError("unreachable")

    # ------------------------------------------------------------------ SUMO side
    def _advance(self, k: int) -> np.ndarray:
        """Remove the vehicles due out, move the background, insert the agents entering at step
        ``k``, place every agent, step SUMO and check its vehicle count, then read back the agents
        SUMO drove; returns the entrants. A failure of SUMO is a :class:`SimulationError`."""
        try:
            return self._advance_sumo(k)
        except libsumo.TraCIException as exc:
            raise SimulationError(f"scene {self._scene.name}: SUMO failed at t={self._scene.time_of(k):.1f} s: "
                                  f"{exc}") from exc

    def _advance_sumo(self, k: int) -> np.ndarray:
        scene = self._scene
        a = scene.agents
        v = libsumo.vehicle
        removed = 0
        for i in self._to_remove:
            if a.ids[i] not in self._arrived:
                v.remove(a.ids[i])
                removed += 1
        self._to_remove = []
        # agents first, as the single ego is added before the background: SUMO draws each
        # vehicle's random parameters in insertion order
        entered = self._entries.get(k, _NONE)
        for i in entered.tolist():
            self._insert(i, k)
        expected = self._count - removed + self.background.step(scene, k)
        if entered.size:
            self._status[entered] = LIVE
            self._pose[:, entered] = self._poses_at(k, entered)
            self._action[entered] = 0.0
        replayed = np.flatnonzero(self._status == REPLAYED)
        if replayed.size:
            done = replayed[a.exit[replayed] < k]        # their recording is over
            for i in done.tolist():
                if a.ids[i] not in self._arrived:
                    v.remove(a.ids[i])
                    expected -= 1
            self._status[done] = GONE
            replayed = np.flatnonzero(self._status == REPLAYED)
        live = np.flatnonzero(self._status == LIVE) if self.driver.places else entered
        if replayed.size:
            idx = np.concatenate([live, replayed])
            pose = np.concatenate([self._pose[:, live], self._poses_at(k, replayed)], axis=1)
        else:
            idx, pose = live, self._pose[:, live]
        sumo_x, sumo_y = self.lanes.onto_road(pose[0], pose[1])
        angles = net.heading_to_sumo_angle(pose[2])
        # SUMO-driven entrants are put once onto their route's lane (keepRoute 1), the rest placed exactly
        keep = np.where(np.isin(idx, entered) & (not self.driver.places), 1, 2)
        for i, x, y, ang, kr in zip(idx.tolist(), np.atleast_1d(sumo_x).tolist(), np.atleast_1d(sumo_y).tolist(),
                                    np.atleast_1d(angles).tolist(), keep.tolist()):
            if a.ids[i] not in self._arrived:
                v.moveToXY(a.ids[i], "", -1, x, y, ang, kr)
        expected += entered.size
        t = scene.time_of(k)
        missing = self._step_sumo(scene, t, expected)
        if missing:
            raise SimulationError(f"scene {scene.name}: {missing} vehicle(s) missing from SUMO at t={t:.1f} s; "
                                  "SUMO did not insert or dropped them")
        if not self.driver.places:  # SUMO drove the agents live before this step: where are they now
            new = set(entered.tolist())
            there = [i for i in np.flatnonzero(self._status == LIVE).tolist()
                     if i not in new and a.ids[i] not in self._arrived]
            if there:
                self._pose[:, there], self._action[there] = self.driver.read_back([a.ids[i] for i in there],
                                                                                  self._pose[:, there])
        return entered

    def _insert(self, i: int, k: int) -> None:
        a = self._scene.agents
        vid = a.ids[i]
        x = float(a.x[i, k])
        v = libsumo.vehicle
        v.add(vid, f"from_{net.edge_at(x, int(a.lane[i, k]))}", typeID=AGENT_TYPE, depart="now",
              departSpeed=f"{max(float(a.speed[i, k]), 0.0):.3f}")
        v.setLength(vid, float(a.length[i]))
        v.setWidth(vid, float(a.width[i]))
        self.driver.insert(vid)

    def _poses_at(self, k: int, idx: np.ndarray) -> np.ndarray:
        """Recorded poses (4, len(idx)) of agents ``idx`` at step ``k``."""
        a = self._scene.agents
        return np.stack([a.x[idx, k], a.y[idx, k], a.heading[idx, k], a.speed[idx, k]])

    def _end_on_event(self, i: int, info: dict, gone: bool) -> None:
        a = self._scene.agents
        cause = next(c for c in ("collision", "offroad", "reversing") if info[c])  # leaving the network: offroad
        self.event_counts[cause] += 1
        info["ended_by"] = cause
        if self.on_event == "replay" and self._k < a.exit[i] and not gone:
            self._status[i] = REPLAYED
            if not self.driver.places:  # from now on placed at its recording, SUMO's models off
                libsumo.vehicle.setSpeedMode(a.ids[i], 0)
                libsumo.vehicle.setLaneChangeMode(a.ids[i], 0)
            self.event_counts["handed_back"] += 1
            info["handed_back"] = True
        else:
            self._status[i] = GONE
            self._to_remove.append(i)
            self.event_counts["removed"] += 1

    def _skip_to_next_entry(self):
        """While no agent is live and some are still to enter: step the background on to the
        next entry; returns the entrants' observations and infos (empty dicts at the end)."""
        while not (self._status == LIVE).any():
            pending = self._status == PENDING
            if not pending.any() or self._k >= self.horizon:
                return {}, {}
            self._k += 1
            entered = self._advance(self._k)
            if entered.size:
                return self._observe(self._k, entered)
        raise AssertionError("unreachable")

    # ------------------------------------------------------------------ features
    def _observe(self, k: int, idx: np.ndarray):
        """Observations and infos of agents ``idx`` at step ``k``, each seeing the background and
        every other agent in the simulation."""
        scene = self._scene
        a = scene.agents
        idx = np.asarray(idx, dtype=np.int64)
        if idx.size == 0:
            return {}, {}
        bg = self.background.state_many(scene, k)
        mask = (self._status == LIVE) | (self._status == REPLAYED)
        mask[idx] = True
        present = np.flatnonzero(mask)
        horizon = self._merge_horizon_s
        if present.size == 1:  # the one agent sees the background only (no copy of its arrays)
            others, own = Rectangles(*bg[:7]), None
        else:
            pose = self._pose[:, present]
            rep = self._status[present] == REPLAYED
            if rep.any():
                pose = pose.copy()
                pose[:, rep] = self._poses_at(k, present[rep])
            acx, acy = geometry.box_centres(pose[0], pose[1], pose[2], a.length[present])
            others = Rectangles(np.concatenate([bg.cx, acx]), np.concatenate([bg.cy, acy]),
                                np.concatenate([bg.heading, pose[2]]), np.concatenate([bg.length, a.length[present]]),
                                np.concatenate([bg.width, a.width[present]]),
                                np.concatenate([bg.vx, pose[3] * np.cos(pose[2])]),
                                np.concatenate([bg.vy, pose[3] * np.sin(pose[2])]))
            own = len(bg.cx) + np.searchsorted(present, idx)
            if self._bounded_merge_horizon_s != horizon:   # the live agents drive under the same bound
                horizon = np.concatenate([np.full(len(bg.cx), horizon), np.where(
                    self._status[present] == LIVE, self._bounded_merge_horizon_s, horizon)])
        gone = np.array([a.ids[i] in self._arrived for i in idx.tolist()], dtype=bool)
        segments = self._segment[idx]
        p = self._pose[:, idx]
        seen = observe(self.lanes, p[0], p[1], p[2], p[3], a.length[idx], a.width[idx], others, own, gone,
                       self.beam_rel, self.max_range_m, self.feature_index, segments, side=self._reads_side,
                       merge_horizon_s=horizon)
        self._segment[idx] = segments
        self._bound_inputs.put(idx, BoundInputs.of(seen, p[3], a.width[idx]))
        n_bg = len(bg.ids)
        obs, infos = {}, {}
        t = scene.time_of(k)
        rec_x, rec_y = a.x[idx, k], a.y[idx, k]
        error = np.hypot(p[0] - rec_x, p[1] - rec_y)
        hard, hard_smooth = brake_penalties(self._action[idx, 0])
        columns = zip(idx.tolist(), p[0].tolist(), p[1].tolist(), p[2].tolist(), p[3].tolist(), rec_x.tolist(),
                      rec_y.tolist(), a.heading[idx, k].tolist(), a.speed[idx, k].tolist(), error.tolist(),
                      seen.lane_id.tolist(), seen.lane_offset_m.tolist(), seen.leader_gap_m.tolist(),
                      seen.leader.tolist(), seen.collision.tolist(), seen.offroad.tolist(), seen.reversing.tolist(),
                      hard.tolist(), hard_smooth.tolist(), seen.offroad_smooth.tolist(), seen.ttc_risk.tolist(),
                      seen.headway_risk.tolist(), seen.collision_with.tolist())

        def vehicle_id(rect: int) -> int:
            """The vehicle id of rectangle ``rect`` among the background and the present agents (0 for -1)."""
            return 0 if rect < 0 else int(bg.ids[rect] if rect < n_bg else a.ids[present[rect - n_bg]])

        for j, (i, x, y, h, v, rx, ry, rh, rv, err, lane, off, gap, lead, coll, offroad, rev, hb, hbs,
                offs, risk, headway, partner) in enumerate(columns):
            name = a.ids[i]
            obs[name] = seen.obs[j]
            infos[name] = {
                "time_s": t, "step": k, "ego_id": int(a.vehicle_ids[i]),
                "ego_x_m": x, "ego_y_m": y, "ego_heading_rad": h, "ego_speed_mps": v,
                "recorded_x_m": rx, "recorded_y_m": ry, "recorded_heading_rad": rh, "recorded_speed_mps": rv,
                "position_error_m": err, "lane_id": lane, "lane_offset_m": off, "leader_gap_m": gap,
                "leader_id": vehicle_id(lead), "collision_id": vehicle_id(partner),
                "ego_action": self._action[i].copy(), "expert_action": a.actions[i, k].copy(),
                "collision": coll, "offroad": offroad, "reversing": rev, "hard_brake": hb,
                "hard_brake_smooth": hbs, "offroad_smooth": offs, "ttc_risk": risk,
                "headway_risk": headway, "safety_limited": bool(self._limited[i]),
                "left_network": bool(gone[j]), "ended_by": None, "handed_back": False,
            }
        return obs, infos

    def _live_names(self) -> list[str]:
        a = self._scene.agents
        return [a.ids[i] for i in np.flatnonzero(self._status == LIVE).tolist()]

    def _checked_actions(self, actions, live: np.ndarray) -> np.ndarray:
        """(len(live), 2) float actions in the order of ``live``; ValueError for an action
        missing for a live agent, one given for an agent that is not live, or a bad value."""
        scene = self._scene
        a = scene.agents
        if not isinstance(actions, dict):
            raise ValueError(f"scene {scene.name}: actions must be a dict {{agent: action}}, got "
                             f"{type(actions).__name__}")
        names = [a.ids[i] for i in live.tolist()]
        missing = [n for n in names if n not in actions]
        if missing:
            raise ValueError(f"scene {scene.name}: no action for live agent {missing[0]!r} at "
                             f"t={scene.time_of(self._k):.1f} s ({len(missing)} of {len(names)} live agents lack one)")
        extra = sorted(set(actions) - set(names), key=str)
        if extra:
            raise ValueError(f"scene {scene.name}: action given for agent {extra[0]!r}, which is not live at "
                             f"t={scene.time_of(self._k):.1f} s (it has ended, not entered yet, or is no agent)")
        out = np.empty((len(names), 2))
        t = scene.time_of(self._k)
        for j, n in enumerate(names):
            out[j] = kinematics.checked_action(actions[n], self._action_bounds,
                                               f"scene {scene.name}: action of agent {n} at t={t:.1f} s")
        return out
