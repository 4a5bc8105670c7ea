"""``NgsimI80-v0``: recorded I-80 traffic replayed by libsumo around one ego vehicle.

Episode
-------
``reset`` cuts a scene (:func:`~ngsim_gail.envs.scene.make_scene`) of ``horizon`` steps of 0.1 s,
reloads SUMO (``libsumo.load``, no new process) at the scene's start time and inserts every
vehicle recorded at the first frame, the ego at its recorded pose. Each ``step``:

1. the ego's next pose comes from the ``driver`` (a :class:`~ngsim_gail.envs.drivers.Driver`,
   named by a string of :data:`~ngsim_gail.envs.drivers.DRIVERS`): ``"policy"`` integrates the
   action with the kinematic model of :mod:`~ngsim_gail.envs.kinematics`; ``"expert"`` takes the
   recording's next pose (the action is checked, then ignored; ``info["expert_action"]`` is the
   recording's action); ``"sumo"`` lets SUMO's own car-following and lane-change models drive it;
2. the background moves (a :class:`~ngsim_gail.envs.backgrounds.Background`, named by a string
   of :data:`~ngsim_gail.envs.backgrounds.BACKGROUNDS`): ``"replay"`` places each vehicle
   exactly at its recorded position and heading (``moveToXY`` with ``keepRoute=2``, its own speed
   and lane-change models off), inserting it at its first frame and removing it after its last;
   ``"reactive"`` inserts each vehicle at its recorded time, position and speed and then leaves it
   to SUMO's models, so it reacts to the ego;
3. SUMO advances 0.1 s, the env checks that no vehicle teleported, vanished or failed to insert,
   and computes the 51 features of Table 4.1 and the distance to the lane's end
   (:data:`FEATURE_NAMES`, positions in :data:`~ngsim_gail.envs.features.FEATURE_INDEX`).

Any of the collision, off-road and reversing flags terminates the episode; reaching ``horizon``
steps truncates it. The env gives no reward (always 0.0): the learner supplies it.

Warm-up
-------
With ``warm_up_steps`` P > 0 the scene is P steps longer, and ``reset`` first replays the ego on its
recording for P steps (placed at its recorded pose, whatever the driver) before handing it over:
the episode's first observation is that of step P, its ``horizon`` steps follow, and
``info["warm_up_obs"]`` holds the observations of steps 0..P-1 (shape (P, features)), for a driver
with memory to read before it drives (:func:`~ngsim_gail.envs.episode.warm_up`). Flags raised during
the warm-up are the recording's and end nothing. The ego's features at the hand-over then carry
its recorded history (its last action, for one) instead of a standing start.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import gymnasium as gym
import libsumo
import numpy as np

import sumo_networks as net
from ngsim_gail.base.schema import FRAME_S

from . import geometry, kinematics
from .backgrounds import Background, make_background
from .drivers import EGO, Driver, EgoState, ExpertDriver, make_driver
from .features import FEATURE_NAMES, feature_names
from .observation import Rectangles, brake_penalties, observe
from .replay import SimulationError, add_routes
from .safety import BoundInputs
from .scene import Scene, check_egos, make_scene
from .setup import I80Setup

__all__ = ["EGO", "FEATURE_NAMES", "NgsimI80Env", "feature_names"]

_RECORDING = ExpertDriver()
"""Drives the ego in a warm-up: its recorded poses, placed exactly in SUMO."""


class NgsimI80Env(I80Setup, gym.Env):
    """Gymnasium environment of the ego vehicle in replayed NGSIM I-80 traffic.

    Parameters
    ----------
    trajectories:
        Cleaned-trajectory Parquet path or DataFrame (schema of :mod:`ngsim_gail.base.schema`),
        or an already loaded :class:`~ngsim_gail.envs.scene.Trajectories`.
    ego_id:
        Vehicle id of the ego; ``None`` draws one per episode (see ``ego_ids``).
        ``reset(options={"ego_id": ...})`` overrides it.
    ego_ids:
        Vehicle ids among which the ego is drawn at each reset (with the env's seeded
        ``np_random``) when neither ``ego_id`` nor ``options["ego_id"]`` names one. Checked at
        construction (:func:`~ngsim_gail.envs.scene.check_egos`: present, and without
        ``t_start_s`` recorded without gaps for ``horizon + 1`` frames from a start on a lane);
        ``None`` draws among all vehicles whose recording covers the window.
    t_start_s:
        Data time (s) of the window's first frame; ``None`` starts at the ego's first frame.
    horizon:
        Steps per episode (default 100 = 10 s, the thesis' episode length).
    driver:
        ``"policy"`` (the action drives the ego), ``"expert"`` (the ego follows its recording),
        ``"sumo"`` (SUMO's own models drive the ego), or a
        :class:`~ngsim_gail.envs.drivers.Driver`.
    background:
        ``"replay"`` (exact recorded positions), ``"reactive"`` (SUMO drives the others from
        their recorded entry), or a :class:`~ngsim_gail.envs.backgrounds.Background`.
    n_beams, max_range_m:
        Lidar beams over 360 degrees and their range (default 20 and 100 m).
    fcd_output:
        Path of SUMO's FCD output for each episode (ego and background); the extension selects
        XML (default), ``.csv`` or ``.parquet``. A ``{episode}`` field in the path numbers the
        files, otherwise each episode replaces the previous file. Files are moved into place once
        SUMO has finished them (at the next reset or at ``close()``).
    render_mode:
        ``None`` or ``"rgb_array"`` (headless top-down frame).
    sumo_options:
        Extra SUMO options for every load; one named like a default replaces it.
    accel_bounds_mps2, turn_rate_bounds_radps:
        The action space's bounds (default (-5, 5) m/s^2 and (-0.5, 0.5) rad/s).
    terminate_on_flags:
        Whether a collision, off-road or reversing flag terminates the episode (default, as in
        the thesis). ``False`` keeps the flags in the observation but runs to the horizon, e.g.
        to extract expert data through NGSIM's recorded tracking overlaps.
    warm_up_steps:
        Steps of 0.1 s that the ego follows its recording before the episode starts (default 0;
        see "Warm-up" above). The ego's recording must cover ``warm_up_steps + horizon + 1`` frames.
    safety:
        ``None`` (default: the action is applied as it is), ``"gipps"`` or a
        :class:`~ngsim_gail.envs.safety.GippsBound`: the acceleration is capped by Gipps' safe speed
        behind the leader of the previous step; ``"gipps-road"`` or a
        :class:`~ngsim_gail.envs.safety.RoadBound`: also by the end of an acceleration lane, and
        the yaw rate by the road's edges; ``"gipps-lanes"`` or a
        :class:`~ngsim_gail.envs.safety.LaneBound`: also by the lane's markings towards a gap
        beside it that is unsafe to change into; ``"gipps-rear"`` or a
        :class:`~ngsim_gail.envs.safety.RearBound`: the road bound, and the acceleration at least
        what keeps a fast follower in the lane from closing in; ``"gipps-merge"`` or a
        :class:`~ngsim_gail.envs.safety.MergeBound`: also a vehicle about to change into the lane
        counts as a leader or a follower; ``"gipps-merge-lanes"`` or a
        :class:`~ngsim_gail.envs.safety.MergeLaneBound`: the merge bound and the lane bound at once
        (:mod:`~ngsim_gail.envs.safety`);
        ``info["safety_limited"]`` says when a cap acted, ``info["ego_action"]`` is the action applied.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": int(round(1 / FRAME_S))}

    def __init__(self, trajectories, ego_id: int | None = None, t_start_s: float | None = None,
                 horizon: int = 100, driver: str | Driver = "policy", background: str | Background = "replay",
                 n_beams: int = 20, max_range_m: float = 100.0,
                 fcd_output: str | Path | None = None, render_mode: str | None = None,
                 net_file: str | Path = net.I80_NET, sumo_options: list[str] | None = None,
                 accel_bounds_mps2: tuple[float, float] = kinematics.ACCEL_BOUNDS_MPS2,
                 turn_rate_bounds_radps: tuple[float, float] = kinematics.TURN_RATE_BOUNDS_RADPS,
                 terminate_on_flags: bool = True, ego_ids=None, safety=None, warm_up_steps: int = 0):
        self.driver, self.background = make_driver(driver), make_background(background)
        if isinstance(warm_up_steps, bool) or not isinstance(warm_up_steps, (int, np.integer)) or warm_up_steps < 0:
            raise ValueError(f"warm_up_steps must be a whole number of steps >= 0, got {warm_up_steps!r}")
        self.warm_up_steps = int(warm_up_steps)
        self._setup(trajectories, horizon, n_beams, max_range_m, fcd_output, render_mode, net_file, sumo_options,
                    accel_bounds_mps2, turn_rate_bounds_radps, terminate_on_flags, safety)
        self.ego_id, self.t_start_s = ego_id, t_start_s
        start = None if t_start_s is None else self.traj.frame_at(float(t_start_s))
        self.ego_ids = None if ego_ids is None else np.asarray(
            check_egos(self.traj, self.lanes, ego_ids, self.horizon + self.warm_up_steps, start), dtype=np.int64)
        self.action_space, self.observation_space = self._act_space, self._obs_space
        self._scene: Scene | None = None

    @property
    def scene(self) -> Scene | None:
        """The current episode's :class:`~ngsim_gail.envs.scene.Scene` (None before the first reset)."""
        return self._scene

    # ------------------------------------------------------------------ episode
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        self._ready = False
        ego_id = options.get("ego_id", self.ego_id)
        if ego_id is None and self.ego_ids is not None:
            ego_id = int(self.np_random.choice(self.ego_ids))
        scene = make_scene(self.traj, self.lanes, self.horizon + self.warm_up_steps, self.np_random, ego_id=ego_id,
                           t_start_s=options.get("t_start_s", self.t_start_s))
        self._scene = scene
        fcd = self._next_fcd_path()
        # SUMO stamps FCD rows with the time at which a step began, so beginning at t0 labels the
        # insertion step's poses t0: FCD time equals the data's time_s.
        self._sumo.load(scene.t0_s, seed=int(self.np_random.integers(2**31 - 1)),
                        extra=self.sumo_options, fcd_path=fcd, net_file=self.net_file)
        add_routes()
        self._k = 0
        self._count = 0
        self._segment = np.zeros(1, dtype=np.int64)  # the ego's lane segment of the last step
        self._arrived: set[str] = set()
        self.ego = EgoState.recorded(scene, 0, np.zeros(2))
        try:
            self.driver.insert(scene)
            self.background.start(scene, self.max_range_m)
            self._advance(0, ego_added=True)
        except libsumo.TraCIException as exc:
            raise SimulationError(f"scene {scene.name}: SUMO failed at t={scene.t0_s:.1f} s: {exc}") from exc
        obs, info = self._observe(0, on_recording=self.warm_up_steps > 0)
        if self.warm_up_steps:
            obs, info = self._warm_up(obs)
        self._ready = True
        return obs, info

    def _warm_up(self, obs: np.ndarray) -> tuple[np.ndarray, dict]:
        """Replay the ego on its recording for ``warm_up_steps`` steps (module doc, "Warm-up");
        returns the observation and info of the hand-over step, the warm-up's in ``warm_up_obs``."""
        scene, seen = self._scene, [obs]
        for k in range(1, self.warm_up_steps + 1):
            # the recording drives, whatever the episode's driver (SUMO's own models included)
            self.ego = _RECORDING.next_pose(self.ego, scene, k, None)
            self._k = k
            try:
                self._command(_RECORDING)
                self._advance(k)
            except libsumo.TraCIException as exc:
                raise SimulationError(f"scene {scene.name}: SUMO failed in the warm-up at "
                                      f"t={scene.time_of(k):.1f} s: {exc}") from exc
            obs, info = self._observe(k, on_recording=True)
            seen.append(obs)
        info["warm_up_obs"] = np.stack(seen[:-1])
        return obs, info

    def step(self, action):
        self._check_steppable()
        scene, k = self._scene, self._k + 1
        act = self._checked_action(action, scene.time_of(self._k))
        limited = False
        if self.safety is not None:
            bounded, limits = self.safety.apply(act[None, :], self._bound_inputs, *self._action_bounds)
            act, limited = bounded[0], bool(limits[0])
        self._ready = False  # until this step has fully succeeded
        self.ego = self.driver.next_pose(self.ego, scene, k, act)
        self._k = k
        try:
            self._command(self.driver)
            self._advance(k)
        except libsumo.TraCIException as exc:
            raise SimulationError(f"scene {scene.name}: SUMO failed at t={scene.time_of(k):.1f} s: {exc}") from exc
        obs, info = self._observe(k)
        info["safety_limited"] = limited
        # the ego leaving the network ends any episode: there is nothing left to drive
        flags = obs[self.feature_index["flags"]]
        terminated = bool(flags.any()) if self.terminate_on_flags else EGO in self._arrived
        truncated = (k >= scene.horizon) and not terminated
        self._ready = not (terminated or truncated)
        return obs, 0.0, terminated, truncated, info

    def close(self):
        self._ready = False
        self._sumo.close()
        super().close()

    # ------------------------------------------------------------------ SUMO side
    def _command(self, driver: Driver) -> None:
        """``driver`` tells SUMO what to do with the ego's pose of this step. SUMO gets a pose it can
        hold: a policy may steer the ego off the road; its own state, features and events keep the
        true pose."""
        sumo_x, sumo_y = self.lanes.onto_road(self.ego.x, self.ego.y)
        driver.command(dataclasses.replace(self.ego, x=sumo_x, y=sumo_y))

    def _advance(self, k: int, ego_added: bool = False) -> None:
        """Move, insert and remove the background for step ``k``, step SUMO, then check that it
        holds every vehicle it should (the ego among them once ``ego_added`` at this step)."""
        scene = self._scene
        t = scene.time_of(k)
        expected = self._count + int(ego_added) + self.background.step(scene, k)
        missing = self._step_sumo(scene, t, expected)
        if missing:
            should = self.background.expected_ids(scene, k, self._arrived) | ({EGO} - self._arrived)
            first = sorted(should - set(libsumo.vehicle.getIDList())) or ["?"]
            raise SimulationError(f"scene {scene.name}: {missing} vehicle(s) missing from SUMO at t={t:.1f} s "
                                  f"(first: {first[0]}); SUMO did not insert or dropped them")

    # ------------------------------------------------------------------ features
    def _observe(self, k: int, on_recording: bool = False):
        """Observation and info of step ``k``; ``on_recording``: the ego is where the recording put it
        (a warm-up step), whatever its driver would read back from SUMO."""
        scene = self._scene
        gone = EGO in self._arrived
        if not on_recording:
            self.ego = self.driver.observed(self.ego, k, gone)
        ego = self.ego
        bg = self.background.state(scene, k, gone)
        seen = observe(self.lanes, [ego.x], [ego.y], [ego.heading], [ego.speed], [scene.ego_length],
                       [scene.ego_width], Rectangles(*bg[:7]), None, [gone], self.beam_rel, self.max_range_m,
                       self.feature_index, self._segment, side=self._reads_side,
                       merge_horizon_s=self._merge_horizon_s)
        obs = seen.obs[0]
        self._bound_inputs = BoundInputs.of(seen, [ego.speed], [scene.ego_width])
        self._beams = (seen.origins[0], seen.ranges[0])
        lead = int(seen.leader[0])
        rec_x, rec_y = float(scene.ego_x[k]), float(scene.ego_y[k])
        hard, hard_smooth = brake_penalties(ego.action[0])
        info = {
            "time_s": scene.time_of(k), "step": k, "ego_id": scene.ego_id,
            "ego_x_m": ego.x, "ego_y_m": ego.y, "ego_heading_rad": ego.heading, "ego_speed_mps": ego.speed,
            "recorded_x_m": rec_x, "recorded_y_m": rec_y,
            "recorded_heading_rad": float(scene.ego_heading[k]), "recorded_speed_mps": float(scene.ego_speed[k]),
            "position_error_m": math.hypot(ego.x - rec_x, ego.y - rec_y),
            "lane_id": int(seen.lane_id[0]), "lane_offset_m": float(seen.lane_offset_m[0]),
            "leader_gap_m": float(seen.leader_gap_m[0]), "leader_id": int(bg.ids[lead]) if lead >= 0 else 0,
            "ego_action": np.array(ego.action, dtype=float),
            "expert_action": scene.expert_action(k),
            "collision": bool(seen.collision[0]), "offroad": bool(seen.offroad[0]),
            "collision_id": int(bg.ids[seen.collision_with[0]]) if seen.collision_with[0] >= 0 else 0,
            "reversing": bool(seen.reversing[0]),
            "hard_brake": bool(hard), "hard_brake_smooth": float(hard_smooth),
            "offroad_smooth": float(seen.offroad_smooth[0]), "ttc_risk": float(seen.ttc_risk[0]),
            "headway_risk": float(seen.headway_risk[0]), "safety_limited": False,
        }
        return obs, info

    def _checked_action(self, action, t: float) -> np.ndarray:
        where = f"scene {self._scene.name}: action at t={t:.1f} s"
        return kinematics.checked_action(action, self._action_bounds, where)

    # ------------------------------------------------------------------ rendering
    def render(self):
        if self.render_mode != "rgb_array" or self._scene is None:
            return None
        from .render import draw_frame  # matplotlib only when rendering

        scene, ego = self._scene, self.ego
        k = min(self._k, scene.horizon)
        cx, cy, hd, ln, wd, *_ = self.background.state(scene, k, EGO in self._arrived)
        origin, ranges = self._beams
        angles = ego.heading + self.beam_rel
        ends = origin + ranges[:, None] * np.stack([np.cos(angles), np.sin(angles)], 1)
        ecx, ecy = geometry.box_centres(ego.x, ego.y, ego.heading, scene.ego_length)
        ego_box = geometry.box_corners(ecx, ecy, ego.heading, scene.ego_length, scene.ego_width)
        others = geometry.box_corners(cx, cy, hd, ln, wd) if len(cx) else np.empty((0, 4, 2))
        return draw_frame(self.lanes, np.asarray(ego_box), others, origin, ends, float(ecx),
                          title=f"{scene.name}  t={scene.time_of(k):.1f} s  driver={self.driver.name}")

