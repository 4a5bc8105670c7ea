"""``NgsimI80-v0``: recorded I-80 traffic replayed by libsumo around one ego vehicle.

Episode
-------
``reset`` cuts a scene (:func:`~ngsim_gail.envs.scene.make_scene`) of ``horizon`` steps of 0.1 s,
reloads SUMO (``libsumo.load``, no new process) at the scene's start time and inserts every
vehicle recorded at the first frame, the ego at its recorded pose. Each ``step``:

1. the ego's next pose comes from the ``driver``: ``"policy"`` integrates the action with the
   kinematic model of :mod:`~ngsim_gail.envs.kinematics`; ``"expert"`` takes the recording's next
   pose (the action is checked, then ignored; ``info["expert_action"]`` is the recording's action);
   ``"sumo"`` lets SUMO's own car-following and lane-change models drive it;
2. the background moves: ``"replay"`` places each vehicle exactly at its recorded position and
   heading (``moveToXY`` with ``keepRoute=2``, its own speed and lane-change models off),
   inserting it at its first frame and removing it after its last; ``"reactive"`` inserts each
   vehicle at its recorded time, position and speed and then leaves it to SUMO's models, so it
   reacts to the ego;
3. SUMO advances 0.1 s, the env checks that no vehicle teleported, vanished or failed to insert,
   and computes the 51 features of Table 4.1 (:data:`FEATURE_NAMES`).

Any of the collision, off-road and reversing flags terminates the episode; reaching ``horizon``
steps truncates it. The env gives no reward (always 0.0): the learner supplies it.
"""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import libsumo
import numpy as np
from gymnasium import spaces

import sumo_networks as net
from ngsim_gail.base.schema import FRAME_S

from . import geometry, kinematics
from .lanes import lane_map
from .replay import SimulationError, add_routes, reactive_step, replay_step
from .scene import MAX_OFFROAD_M, Scene, Trajectories, make_scene
from .sumo import SumoSession

EGO = "ego"
"""SUMO id of the ego vehicle."""

CORE_FEATURES = ("speed_mps", "length_m", "width_m", "lane_offset_m", "relative_heading_rad",
                 "lane_angle_rad", "left_marking_m", "right_marking_m")
FLAG_FEATURES = ("collision", "offroad", "reversing")


def feature_names(n_beams: int = 20) -> list[str]:
    """Names of the observation's entries, in order (see docs/env.md for units and signs)."""
    return (list(CORE_FEATURES) + [f"beam{k}_range_m" for k in range(n_beams)]
            + [f"beam{k}_range_rate_mps" for k in range(n_beams)] + list(FLAG_FEATURES))


FEATURE_NAMES = tuple(feature_names())
"""The 51 features of the thesis' Table 4.1 with 20 beams."""

DRIVERS = ("policy", "expert", "sumo")
BACKGROUNDS = ("replay", "reactive")


class NgsimI80Env(gym.Env):
    """Gymnasium environment of the ego vehicle in replayed NGSIM I-80 traffic.

    Parameters
    ----------
    trajectories:
        Cleaned-trajectory Parquet path or DataFrame (schema of :mod:`ngsim_gail.base.schema`),
        or an already loaded :class:`~ngsim_gail.envs.scene.Trajectories`.
    ego_id:
        Vehicle id of the ego; ``None`` draws one per episode (with the env's seed) among those
        whose recording covers the window. ``reset(options={"ego_id": ...})`` overrides it.
    t_start_s:
        Data time (s) of the window's first frame; ``None`` starts at the ego's first frame.
    horizon:
        Steps per episode (default 100 = 10 s, the thesis' episode length).
    driver:
        ``"policy"`` (the action drives the ego), ``"expert"`` (the ego follows its recording) or
        ``"sumo"`` (SUMO's own models drive the ego).
    background:
        ``"replay"`` (exact recorded positions) or ``"reactive"`` (SUMO drives the others from
        their recorded entry).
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
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": int(round(1 / FRAME_S))}

    def __init__(self, trajectories, ego_id: int | None = None, t_start_s: float | None = None,
                 horizon: int = 100, driver: str = "policy", background: str = "replay",
                 n_beams: int = 20, max_range_m: float = 100.0,
                 fcd_output: str | Path | None = None, render_mode: str | None = None,
                 net_file: str | Path = net.I80_NET, sumo_options: list[str] | None = None,
                 accel_bounds_mps2: tuple[float, float] = kinematics.ACCEL_BOUNDS_MPS2,
                 turn_rate_bounds_radps: tuple[float, float] = kinematics.TURN_RATE_BOUNDS_RADPS,
                 terminate_on_flags: bool = True):
        if driver not in DRIVERS:
            raise ValueError(f"driver must be one of {DRIVERS}, got {driver!r}")
        if background not in BACKGROUNDS:
            raise ValueError(f"background must be one of {BACKGROUNDS}, got {background!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if int(horizon) < 1:
            raise ValueError(f"horizon must be at least 1 step, got {horizon}")
        self.traj = trajectories if isinstance(trajectories, Trajectories) else Trajectories(trajectories)
        self.ego_id, self.t_start_s, self.horizon = ego_id, t_start_s, int(horizon)
        self.driver, self.background = driver, background
        self.n_beams, self.max_range_m = int(n_beams), float(max_range_m)
        self.fcd_output = None if fcd_output is None else str(fcd_output)
        self.render_mode = render_mode
        self.net_file = str(net_file)
        self.sumo_options = list(sumo_options or [])
        self.terminate_on_flags = bool(terminate_on_flags)
        self.lanes = lane_map(self.net_file)
        self.lanes.near_road(0.0, 0.0, MAX_OFFROAD_M)  # builds the off-road raster now, not in a reset
        self.beam_rel = geometry.beam_angles(self.n_beams)
        self.action_space = kinematics.action_space(accel_bounds_mps2, turn_rate_bounds_radps)
        self._action_bounds = (self.action_space.low.tolist(), self.action_space.high.tolist())
        n_obs = len(CORE_FEATURES) + 2 * self.n_beams + len(FLAG_FEATURES)
        low = np.full(n_obs, -np.inf, dtype=np.float32)
        high = np.full(n_obs, np.inf, dtype=np.float32)
        low[1:3] = 0.0
        beams = slice(len(CORE_FEATURES), len(CORE_FEATURES) + self.n_beams)
        low[beams], high[beams] = 0.0, self.max_range_m
        low[-3:], high[-3:] = 0.0, 1.0
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._sumo = SumoSession()
        self._scene: Scene | None = None
        self._ready = False   # an episode is running and may be stepped
        self._episode = -1

    # ------------------------------------------------------------------ episode
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        self._ready = False
        scene = make_scene(self.traj, self.lanes, self.horizon, self.np_random,
                           ego_id=options.get("ego_id", self.ego_id),
                           t_start_s=options.get("t_start_s", self.t_start_s))
        self._scene = scene
        self._episode += 1
        fcd = None
        if self.fcd_output is not None:
            fcd = self.fcd_output.format(episode=self._episode) if "{episode}" in self.fcd_output else self.fcd_output
        # SUMO stamps FCD rows with the time at which a step began, so beginning at t0 labels the
        # insertion step's poses t0: FCD time equals the data's time_s.
        self._sumo.load(scene.t0_s, seed=int(self.np_random.integers(2**31 - 1)),
                        extra=self.sumo_options, fcd_path=fcd, net_file=self.net_file)
        add_routes()
        self._expert = scene.expert_actions()
        # centre distance within which the ego can touch the largest vehicle of the scene
        largest = float(np.hypot(scene.bg_length, scene.bg_width).max()) if len(scene.bg_ids) else 0.0
        self._touch_radius2 = (0.5 * (np.hypot(scene.ego_length, scene.ego_width) + largest)) ** 2
        self._reach2 = (self.max_range_m + 0.5 * largest) ** 2
        self._k = 0
        self._count = 0
        self._arrived: set[str] = set()
        self.ego_x, self.ego_y = float(scene.ego_x[0]), float(scene.ego_y[0])
        self.ego_heading, self.ego_speed = float(scene.ego_heading[0]), float(scene.ego_speed[0])
        self._last_action = np.zeros(2)
        try:
            self._insert_ego(scene)
            self._advance(0)
        except libsumo.TraCIException as exc:
            raise SimulationError(f"scene {scene.name}: SUMO failed at t={scene.t0_s:.1f} s: {exc}") from exc
        obs, info = self._observe(0)
        self._ready = True
        return obs, info

    def step(self, action):
        if not self._ready:
            raise RuntimeError("call reset() before step() (after an episode ended or an error)")
        if not self._sumo.running:
            self._ready = False
            raise RuntimeError("another env in this process took over libsumo (one simulation per "
                               "process); call reset() to take it back, or run envs in separate "
                               "processes (gymnasium AsyncVectorEnv)")
        scene, k = self._scene, self._k + 1
        act = self._checked_action(action, scene.time_of(self._k))
        if self.driver == "policy":
            self.ego_x, self.ego_y, self.ego_heading, self.ego_speed = kinematics.integrate(
                self.ego_x, self.ego_y, self.ego_heading, self.ego_speed, act[0], act[1], FRAME_S)
            self._last_action = act
        elif self.driver == "expert":
            self._last_action = self._expert[k - 1]
            self.ego_x, self.ego_y = float(scene.ego_x[k]), float(scene.ego_y[k])
            self.ego_heading, self.ego_speed = float(scene.ego_heading[k]), float(scene.ego_speed[k])
        self._ready = False  # until this step has fully succeeded
        self._k = k
        try:
            if self.driver != "sumo":
                angle_deg = (90.0 - math.degrees(self.ego_heading)) % 360.0  # SUMO's navigational angle
                libsumo.vehicle.moveToXY(EGO, "", -1, self.ego_x, self.ego_y, angle_deg, 2)
            self._advance(k)
        except libsumo.TraCIException as exc:
            raise SimulationError(f"scene {scene.name}: SUMO failed at t={scene.time_of(k):.1f} s: {exc}") from exc
        obs, info = self._observe(k)
        # the ego leaving the network ends any episode: there is nothing left to drive
        terminated = bool(obs[-3:].any()) if self.terminate_on_flags else EGO in self._arrived
        truncated = (k >= self.horizon) and not terminated
        self._ready = not (terminated or truncated)
        return obs, 0.0, terminated, truncated, info

    def close(self):
        self._ready = False
        self._sumo.close()
        super().close()

    # ------------------------------------------------------------------ SUMO side
    def _insert_ego(self, scene: Scene) -> None:
        v = libsumo.vehicle
        x, y = float(scene.ego_x[0]), float(scene.ego_y[0])
        angle = float(net.heading_to_sumo_angle(scene.ego_heading[0]))
        route = f"from_{net.edge_at(x, int(scene.ego_lane[0]))}"
        v.add(EGO, route, depart="now", departSpeed=f"{max(scene.ego_speed[0], 0.0):.3f}")
        v.setLength(EGO, scene.ego_length)
        v.setWidth(EGO, scene.ego_width)
        v.setColor(EGO, (230, 57, 53, 255))
        if self.driver == "sumo":
            v.moveToXY(EGO, "", -1, x, y, angle, 1)
        else:
            v.setSpeedMode(EGO, 0)
            v.setLaneChangeMode(EGO, 0)
            v.moveToXY(EGO, "", -1, x, y, angle, 2)
        self._count_expected_delta = 1
        if self.background == "reactive" or self.driver == "sumo":
            tc = libsumo.constants
            self._ctx_vars = (tc.VAR_POSITION, tc.VAR_ANGLE, tc.VAR_SPEED, tc.VAR_LENGTH, tc.VAR_WIDTH)
            if self.background == "reactive":
                v.subscribeContext(EGO, tc.CMD_GET_VEHICLE_VARIABLE, self.max_range_m + 20.0, self._ctx_vars)

    def _advance(self, k: int) -> None:
        """Move, insert and remove the background for step ``k``, step SUMO, then check it."""
        scene = self._scene
        t = scene.time_of(k)
        expected = self._count + self._count_expected_delta
        self._count_expected_delta = 0
        if self.background == "replay":
            expected += replay_step(scene, k)
        else:
            expected += reactive_step(scene, k)
        try:
            libsumo.simulationStep()
        except libsumo.TraCIException as exc:
            raise SimulationError(f"scene {scene.name}: SUMO failed in the step to t={t:.1f} s: {exc}") from exc
        v, ids = libsumo.vehicle, scene.bg_ids
        sim = libsumo.simulation
        if sim.getStartingTeleportNumber():
            raise SimulationError(f"scene {scene.name}: SUMO teleported {list(sim.getStartingTeleportIDList())} "
                                  f"at t={t:.1f} s")
        arrived = sim.getArrivedNumber()
        if arrived:
            self._arrived.update(sim.getArrivedIDList())
        expected -= arrived
        self._count = v.getIDCount()
        if self._count != expected:
            present = set(v.getIDList())
            if self.background == "replay":
                should = set(ids[scene.bg_step_rows[k]])
            else:
                should = {ids[r] for step in scene.enter[:k + 1] for r in step} - self._arrived
            should |= {EGO} - self._arrived
            missing = sorted(should - present) or ["?"]
            raise SimulationError(f"scene {scene.name}: {expected - self._count} vehicle(s) missing from SUMO "
                                  f"at t={t:.1f} s (first: {missing[0]}); SUMO did not insert or dropped them")

    # ------------------------------------------------------------------ features
    def _background_state(self, k: int):
        """The other vehicles at step ``k`` as rectangles: centres (m), headings (rad), lengths and
        widths (m), velocity components (m/s) and SUMO ids; from the recording (replay) or from
        SUMO's context subscription around the ego (reactive)."""
        scene = self._scene
        if self.background == "replay":
            r = scene.bg_step_rows[k]
            return (scene.bg_cx[r], scene.bg_cy[r], scene.bg_heading[r], scene.bg_length[r],
                    scene.bg_width[r], scene.bg_vx[r], scene.bg_vy[r], scene.bg_ids[r])
        res = libsumo.vehicle.getContextSubscriptionResults(EGO) if EGO not in self._arrived else {}
        ids = [i for i in res if i != EGO]
        if not ids:
            e = np.empty(0)
            return e, e, e, e, e, e, e, []
        pos_k, ang_k, spd_k, len_k, wid_k = self._ctx_vars
        xy = np.array([res[i][pos_k] for i in ids], dtype=float)
        heading = net.sumo_angle_to_heading(np.array([res[i][ang_k] for i in ids], dtype=float))
        speed = np.array([res[i][spd_k] for i in ids], dtype=float)
        length = np.array([res[i][len_k] for i in ids], dtype=float)
        width = np.array([res[i][wid_k] for i in ids], dtype=float)
        cx, cy = geometry.box_centres(xy[:, 0], xy[:, 1], heading, length)
        return cx, cy, heading, length, width, speed * np.cos(heading), speed * np.sin(heading), ids

    def _observe(self, k: int):
        scene = self._scene
        if self.driver == "sumo":
            self._read_sumo_ego()
        h, spd = self.ego_heading, self.ego_speed
        ch, sh = math.cos(h), math.sin(h)
        ecx, ecy = self.ego_x - 0.5 * scene.ego_length * ch, self.ego_y - 0.5 * scene.ego_length * sh
        cx, cy, hd, ln, wd, vx, vy, ids = self._background_state(k)
        # one distance cull (lidar reach plus the longest vehicle's half-length) serves the
        # lidar, the collision test and the leader search; positions relative to the ego centre
        rx, ry = cx - ecx, cy - ecy
        d2 = rx * rx + ry * ry
        near = np.flatnonzero(d2 <= self._reach2)
        rx, ry, hd, ln, wd, vx, vy, d2 = (a[near] for a in (rx, ry, hd, ln, wd, vx, vy, d2))
        ranges, rates = geometry.lidar_scan_relative(h, rx, ry, hd, ln, wd, vx, vy, (spd * ch, spd * sh),
                                                     self.beam_rel, self.max_range_m)
        off, left, right, lane_angle, lane_id, on_road = self.lanes.locate_point(ecx, ecy)
        rel = h - lane_angle
        rel = math.atan2(math.sin(rel), math.cos(rel))
        close = np.flatnonzero(d2 <= self._touch_radius2)  # only these can touch the ego
        collision = bool(close.size) and bool(geometry.boxes_overlap(
            0.0, 0.0, h, scene.ego_length, scene.ego_width, rx[close], ry[close], hd[close],
            ln[close], wd[close]).any())
        offroad = (not on_road) or EGO in self._arrived
        reversing = spd < 0.0
        obs = np.empty(self.observation_space.shape[0], dtype=np.float32)
        obs[:8] = (spd, scene.ego_length, scene.ego_width, off, rel, lane_angle, left, right)
        nb = self.n_beams
        obs[8:8 + nb] = ranges
        obs[8 + nb:8 + 2 * nb] = rates
        obs[-3:] = (collision, offroad, reversing)
        self._beams = (np.array([ecx, ecy]), ranges)
        gap, lead = _leader(lane_angle, off, 0.5 * (left + right), scene.ego_length, rx, ry, ln)
        leader = int(ids[near[lead]]) if lead >= 0 else 0
        info = {
            "time_s": scene.time_of(k), "step": k, "ego_id": scene.ego_id,
            "ego_x_m": self.ego_x, "ego_y_m": self.ego_y, "ego_heading_rad": h, "ego_speed_mps": spd,
            "recorded_x_m": float(scene.ego_x[k]), "recorded_y_m": float(scene.ego_y[k]),
            "recorded_heading_rad": float(scene.ego_heading[k]), "recorded_speed_mps": float(scene.ego_speed[k]),
            "lane_id": lane_id, "lane_offset_m": off,
            "leader_gap_m": gap, "leader_id": leader,
            "ego_action": self._last_action.copy(),
            "expert_action": self._expert[k] if k < self.horizon else np.full(2, np.nan),
            "collision": collision, "offroad": offroad, "reversing": reversing,
        }
        return obs, info

    def _read_sumo_ego(self) -> None:
        if EGO in self._arrived:
            return  # it left the network: keep its last pose (reported as off-road)
        v = libsumo.vehicle
        x, y = v.getPosition(EGO)
        heading = float(net.sumo_angle_to_heading(v.getAngle(EGO)))
        speed = v.getSpeed(EGO)
        if self._k > 0:
            dh = heading - self.ego_heading
            self._last_action = np.array([(speed - self.ego_speed) / FRAME_S,
                                          np.arctan2(np.sin(dh), np.cos(dh)) / FRAME_S])
        self.ego_x, self.ego_y, self.ego_heading, self.ego_speed = x, y, heading, speed

    def _checked_action(self, action, t: float) -> np.ndarray:
        a = np.asarray(action, dtype=float)
        name = self._scene.name
        if a.shape != (2,):
            raise ValueError(f"scene {name}: action at t={t:.1f} s must have shape (2,) "
                             f"(accel_mps2, turn_rate_radps), got shape {a.shape}")
        accel, turn = a.tolist()
        if not (math.isfinite(accel) and math.isfinite(turn)):
            raise ValueError(f"scene {name}: action {[accel, turn]} at t={t:.1f} s is not finite")
        (a_lo, w_lo), (a_hi, w_hi) = self._action_bounds
        if not (a_lo - 1e-6 <= accel <= a_hi + 1e-6 and w_lo - 1e-6 <= turn <= w_hi + 1e-6):
            raise ValueError(f"scene {name}: action {[accel, turn]} at t={t:.1f} s is outside the bounds "
                             f"accel_mps2 in [{a_lo}, {a_hi}], turn_rate_radps in [{w_lo}, {w_hi}]")
        return a

    # ------------------------------------------------------------------ rendering
    def render(self):
        if self.render_mode != "rgb_array" or self._scene is None:
            return None
        from .render import draw_frame  # noqa: PLC0415  (matplotlib only when rendering)

        scene = self._scene
        k = min(self._k, self.horizon)
        cx, cy, hd, ln, wd, *_ = self._background_state(k)
        origin, ranges = self._beams
        angles = self.ego_heading + self.beam_rel
        ends = origin + ranges[:, None] * np.stack([np.cos(angles), np.sin(angles)], 1)
        ecx, ecy = geometry.box_centres(self.ego_x, self.ego_y, self.ego_heading, scene.ego_length)
        ego = geometry.box_corners(ecx, ecy, self.ego_heading, scene.ego_length, scene.ego_width)
        others = geometry.box_corners(cx, cy, hd, ln, wd) if len(cx) else np.empty((0, 4, 2))
        return draw_frame(self.lanes, np.asarray(ego), others, origin, ends, float(ecx),
                          title=f"{scene.name}  t={scene.time_of(k):.1f} s  driver={self.driver}")


def _leader(lane_angle, ego_offset, half_width, ego_length, rx, ry, length):
    """Gap (m, front bumper to the leader's rear bumper; inf when none in range) and index (-1
    when none) of the nearest vehicle ahead whose centre lies in the ego's lane; ``rx, ry`` are
    the other centres relative to the ego's centre."""
    if len(rx) == 0:
        return float("inf"), -1
    c, s = math.cos(lane_angle), math.sin(lane_angle)
    lon = rx * c + ry * s
    lat = ry * c - rx * s + ego_offset   # relative to the ego lane's centre line
    ahead = (lon > 0.0) & (np.abs(lat) < half_width)
    if not ahead.any():
        return float("inf"), -1
    gaps = np.where(ahead, lon - 0.5 * length - 0.5 * ego_length, np.inf)
    i = int(np.argmin(gaps))
    return float(gaps[i]), i
