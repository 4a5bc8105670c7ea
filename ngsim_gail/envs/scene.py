"""Scenes: a time window of cleaned trajectories around one ego vehicle, checked and laid out
step by step for replay.

:class:`Trajectories` loads a cleaned-trajectory table (Parquet path or DataFrame in the schema of
:mod:`ngsim_gail.base.schema`) once, checks it and sorts it by ``(frame, vehicle_id)`` so that any
window is a contiguous slice. :func:`make_scene` cuts a window of ``horizon + 1`` frames, picks or
checks the ego and returns a :class:`Scene` whose per-step lists feed libsumo directly.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

import sumo_networks as net
from ngsim_gail.base.errors import BadInputError
from ngsim_gail.base.schema import FRAME_S

from .geometry import box_centres
from .kinematics import realised_actions
from .lanes import LaneMap

REQUIRED_COLUMNS = ("vehicle_id", "frame", "time_s", "x_m", "y_m", "heading_rad", "speed_mps",
                    "lane", "length_m", "width_m")
"""Columns of the cleaned schema the simulation reads."""

MAX_OFFROAD_M = 2.0
"""Recorded positions farther than this from every drivable lane (m) are rejected as bad input."""


class SceneError(BadInputError):
    """Bad input for a scene: names the data source, scene, vehicle and time concerned."""


class Trajectories:
    """A cleaned-trajectory table, checked and sorted by ``(frame, vehicle_id)``.

    Parameters
    ----------
    source:
        Path of a Parquet file in the cleaned schema, or a DataFrame with (at least) the columns
        :data:`REQUIRED_COLUMNS`.
    """

    def __init__(self, source: str | Path | pd.DataFrame):
        if isinstance(source, pd.DataFrame):
            self.name = "<DataFrame>"
            frame = source
        else:
            self.name = str(source)
            path = Path(source)
            if not path.is_file():
                raise SceneError(f"{self.name}: no such trajectory file")
            try:
                columns = pq.read_schema(path).names
            except Exception as exc:  # pyarrow raises several types for non-Parquet input
                raise SceneError(f"{self.name}: not a readable Parquet file ({exc})") from exc
            # read only what the simulation needs: a period holds over a million rows
            frame = pd.read_parquet(path, columns=[c for c in REQUIRED_COLUMNS if c in columns])
        missing = [c for c in REQUIRED_COLUMNS if c not in frame.columns]
        if missing:
            raise SceneError(f"{self.name}: missing column(s) {missing}; the cleaned schema "
                             f"(ngsim_gail/base/schema.py) needs {list(REQUIRED_COLUMNS)}")
        frame = frame[list(REQUIRED_COLUMNS)]
        for col in REQUIRED_COLUMNS:
            if not pd.api.types.is_numeric_dtype(frame[col]):
                raise SceneError(f"{self.name}: column {col!r} has dtype {frame[col].dtype}, "
                                 "expected a numeric dtype")
        bad = frame.isna().any(axis=1).to_numpy()
        if bad.any():
            row = frame[bad].iloc[0]
            cols = [c for c in REQUIRED_COLUMNS if pd.isna(row[c])]
            raise SceneError(f"{self.name}: {int(bad.sum())} row(s) with missing values, first: "
                             f"vehicle {int(row['vehicle_id'])} at t={row['time_s']:.1f} s, column(s) {cols}")
        if frame.empty:
            raise SceneError(f"{self.name}: no trajectory rows")
        for col in ("length_m", "width_m"):
            bad = (frame[col] <= 0).to_numpy()
            if bad.any():
                row = frame[bad].iloc[0]
                raise SceneError(f"{self.name}: vehicle {int(row['vehicle_id'])} has {col} = {row[col]} at "
                                 f"t={row['time_s']:.1f} s, expected a positive size in metres")
        frame = frame.sort_values(["frame", "vehicle_id"], kind="stable")
        if frame.duplicated(["frame", "vehicle_id"]).any():
            dup = frame[frame.duplicated(["frame", "vehicle_id"])].iloc[0]
            raise SceneError(f"{self.name}: vehicle {int(dup['vehicle_id'])} has two rows at "
                             f"t={dup['time_s']:.1f} s")
        self.vid = frame["vehicle_id"].to_numpy(np.int64)
        self.frame = frame["frame"].to_numpy(np.int64)
        self.time_s = frame["time_s"].to_numpy(float)
        self.x = frame["x_m"].to_numpy(float)
        self.y = frame["y_m"].to_numpy(float)
        self.heading = frame["heading_rad"].to_numpy(float)
        self.speed = frame["speed_mps"].to_numpy(float)
        self.lane = frame["lane"].to_numpy(np.int64)
        self.length = frame["length_m"].to_numpy(float)
        self.width = frame["width_m"].to_numpy(float)
        ids, self._id_index = np.unique(self.vid, return_inverse=True)
        self._id_str = ids.astype(str).astype(object)  # one SUMO id string per vehicle, not per row
        per_vehicle = frame.groupby("vehicle_id")["frame"].agg(["min", "max", "size"])
        self.first_frame = per_vehicle["min"]
        self.last_frame = per_vehicle["max"]
        self.n_frames = per_vehicle["size"]
        ids, first_row = np.unique(self.vid, return_index=True)  # rows are in frame order
        self.first_row = pd.Series(first_row, index=ids)
        self._starts_on_road: pd.Series | None = None

    def sumo_ids(self, rows) -> list[str]:
        """SUMO ids (the vehicle ids as strings) of rows ``rows`` (a slice, mask or index array)."""
        return self._id_str[self._id_index[rows]].tolist()

    def starts_on_road(self, lanes: LaneMap) -> pd.Series:
        """Per vehicle id: whether its first recorded position lies on a drivable lane."""
        if self._starts_on_road is None:
            rows = self.first_row.to_numpy()
            self._starts_on_road = pd.Series(lanes.locate(self.x[rows], self.y[rows]).on_road,
                                             index=self.first_row.index)
        return self._starts_on_road

    def time_of(self, frame: int) -> float:
        """Data time (s) of ``frame``."""
        return float(self.time_s[0] + (frame - self.frame[0]) * FRAME_S)

    def frame_at(self, time_s: float) -> int:
        """Frame nearest to data time ``time_s`` (s)."""
        return int(self.frame[0] + round((time_s - self.time_s[0]) / FRAME_S))

    def rows(self, first_frame: int, last_frame: int) -> slice:
        """Rows of frames ``first_frame..last_frame`` (inclusive): a slice, as rows are sorted."""
        lo, hi = np.searchsorted(self.frame, [first_frame, last_frame + 1])
        return slice(int(lo), int(hi))

    def candidates(self, horizon: int, start_frame: int | None = None) -> np.ndarray:
        """Ids of vehicles whose recording covers ``horizon + 1`` frames from ``start_frame``
        (from their own first frame when ``start_frame`` is None)."""
        complete = self.n_frames == self.last_frame - self.first_frame + 1
        if start_frame is None:
            ok = complete & (self.n_frames >= horizon + 1)
        else:
            ok = complete & (self.first_frame <= start_frame) & (self.last_frame >= start_frame + horizon)
        return self.n_frames.index[ok.to_numpy()].to_numpy()


def eligible_egos(traj: Trajectories, lanes: LaneMap, horizon: int) -> np.ndarray:
    """Sorted ids of the vehicles that can be the ego of an episode of ``horizon`` steps from
    their own first frame: recorded at every frame (no gaps) for at least ``horizon + 1`` frames
    and starting on a drivable lane."""
    cands = traj.candidates(horizon)
    return np.sort(cands[traj.starts_on_road(lanes).loc[cands].to_numpy()])


def check_egos(traj: Trajectories, lanes: LaneMap, ego_ids, horizon: int,
               start_frame: int | None = None) -> list[int]:
    """``ego_ids`` as ints, or :class:`SceneError` naming the first id that is absent, or whose
    recording cannot give an episode of ``horizon`` steps, and why: from its own first frame
    (``start_frame`` None, see :func:`eligible_egos`), or from ``start_frame`` (recorded at every
    frame of the window)."""
    ids = [int(i) for i in ego_ids]
    if not ids:
        raise SceneError(f"{traj.name}: no ego vehicle given")
    known = traj.first_frame.index
    absent = [i for i in ids if i not in known]
    if absent:
        raise SceneError(f"{traj.name}: ego id(s) {absent[:5]} absent from the data "
                         f"(ids range {int(known.min())}..{int(known.max())})")
    if start_frame is not None:
        ok = set(traj.candidates(horizon, start_frame).tolist())
        for i in ids:
            if i not in ok:
                raise SceneError(f"{traj.name}: vehicle {i} is not recorded at every one of the {horizon + 1} "
                                 f"frames from t={traj.time_of(start_frame):.1f} s (its recording spans "
                                 f"t=[{traj.time_of(int(traj.first_frame[i])):.1f}, "
                                 f"{traj.time_of(int(traj.last_frame[i])):.1f}] s)")
        return ids
    ok = set(eligible_egos(traj, lanes, horizon).tolist())
    for i in ids:
        if i in ok:
            continue
        n, first, last = int(traj.n_frames[i]), int(traj.first_frame[i]), int(traj.last_frame[i])
        if n < horizon + 1:
            raise SceneError(f"{traj.name}: trajectory of vehicle {i} is too short for the horizon: "
                             f"{n} frames ({n * FRAME_S:.1f} s), {horizon} steps need {horizon + 1}")
        if n != last - first + 1:
            raise SceneError(f"{traj.name}: trajectory of vehicle {i} has missing frames "
                             f"({n} of {last - first + 1} between its first and last frame)")
        raise SceneError(f"{traj.name}: vehicle {i} does not start on a drivable lane")
    return ids


@dataclass
class Tracks:
    """Every vehicle of a scene but the ego, one row per (step, vehicle), sorted by step then id.

    ``step_rows[k]`` is the slice of step ``k``'s rows. ``enter[k]`` lists the rows of the
    vehicles appearing at step ``k``, ``leave[k]`` the SUMO ids of those gone since step
    ``k - 1``. Positions ``x, y`` are front bumpers (m), as recorded; ``sumo_x, sumo_y`` are the
    same positions as SUMO is given them (:meth:`~ngsim_gail.envs.lanes.LaneMap.onto_road`: a
    vehicle recorded beside the road, on the shoulder say, is moved onto the nearest lane).
    """

    ids: list
    """SUMO id (the vehicle id as a string) of each row."""
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    length: np.ndarray
    width: np.ndarray
    lane: np.ndarray
    sumo_x: np.ndarray
    sumo_y: np.ndarray
    step_rows: list
    enter: list
    leave: list

    @cached_property
    def angle_deg(self) -> list:
        """SUMO navigational angle (deg) of each row, as a list for the per-vehicle libsumo calls."""
        return net.heading_to_sumo_angle(self.heading).tolist()

    @cached_property
    def sumo_xs(self) -> list:
        """``sumo_x`` as a list for the per-vehicle libsumo calls."""
        return self.sumo_x.tolist()

    @cached_property
    def sumo_ys(self) -> list:
        """``sumo_y`` as a list for the per-vehicle libsumo calls."""
        return self.sumo_y.tolist()

    @cached_property
    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """Rectangle centres ``(cx, cy)`` (m) of each row."""
        return box_centres(self.x, self.y, self.heading, self.length)

    @cached_property
    def velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """Velocity components ``(vx, vy)`` (m/s) of each row."""
        return self.speed * np.cos(self.heading), self.speed * np.sin(self.heading)

    @property
    def n_vehicles(self) -> int:
        """Number of distinct vehicles."""
        return len(set(self.ids))


@dataclass
class Scene:
    """One episode's data: the ego's recording and every other vehicle's (:class:`Tracks`).

    Step ``k`` (0..horizon) is frame ``start_frame + k``, at data time ``t0_s + 0.1 k``; the
    ``ego_*`` arrays hold the ego's recording per step.
    """

    name: str
    ego_id: int
    start_frame: int
    horizon: int
    t0_s: float
    ego_x: np.ndarray
    ego_y: np.ndarray
    ego_heading: np.ndarray
    ego_speed: np.ndarray
    ego_lane: np.ndarray
    ego_length: float
    ego_width: float
    bg: Tracks

    @property
    def n_background(self) -> int:
        """Number of distinct background vehicles in the window."""
        return self.bg.n_vehicles

    def time_of(self, step: int) -> float:
        """Data time (s) of step ``step``."""
        return self.t0_s + step * FRAME_S

    def expert_actions(self) -> np.ndarray:
        """The recording's actions ``(accel_mps2, turn_rate_radps)`` per step, shape (horizon, 2):
        the finite differences that the ego's kinematic model integrates back to the recorded
        speed and heading."""
        return self._expert_actions.copy()

    @cached_property
    def _expert_actions(self) -> np.ndarray:
        accel, turn = realised_actions(self.ego_speed, self.ego_heading, FRAME_S)
        return np.stack([accel, turn], axis=1)

    def expert_action(self, step: int) -> np.ndarray:
        """The recording's action from step ``step`` to ``step + 1`` (NaN at the horizon)."""
        return self._expert_actions[step].copy() if step < self.horizon else np.full(2, np.nan)


def make_scene(traj: Trajectories, lanes: LaneMap, horizon: int, rng: np.random.Generator,
               ego_id: int | None = None, t_start_s: float | None = None) -> Scene:
    """Cut the scene of ``horizon`` steps around ``ego_id`` (drawn with ``rng`` from the vehicles
    that fit the window when None), starting at ``t_start_s`` (the ego's first frame when None).

    Raises :class:`SceneError` for an unknown ego, a window without frames, an ego whose
    recording does not cover the window or that starts off the network, and background
    positions farther than :data:`MAX_OFFROAD_M` from the road.
    """
    src = traj.name
    start = None if t_start_s is None else traj.frame_at(float(t_start_s))
    if start is not None:
        window = traj.rows(start, start + horizon)
        if window.stop == window.start:
            raise SceneError(f"{src}: the window t=[{t_start_s}, {t_start_s + horizon * FRAME_S:.1f}] s "
                             f"holds no frames (data covers t=[{traj.time_s[0]}, {traj.time_s[-1]}] s)")
    if ego_id is None:
        # only those starting on the road can be drawn for their own first frame
        cands = eligible_egos(traj, lanes, horizon) if start is None else traj.candidates(horizon, start)
        if cands.size == 0:
            where = "any window" if start is None else f"the window starting at t={t_start_s} s"
            raise SceneError(f"{src}: no vehicle's recording covers {horizon + 1} frames of {where}")
        ego_id = int(rng.choice(cands))
    ego_id = int(ego_id)
    if ego_id not in traj.first_frame.index:
        raise SceneError(f"{src}: ego vehicle {ego_id} is not in the data")
    if start is None:
        start = int(traj.first_frame.loc[ego_id])
    name = f"{Path(src).name} ego {ego_id} t0={traj.time_of(start):.1f}s"
    window = traj.rows(start, start + horizon)
    vid = traj.vid[window]
    is_ego = vid == ego_id
    ego_frames = traj.frame[window][is_ego]
    if ego_frames.size != horizon + 1:
        raise SceneError(
            f"scene {name}: ego vehicle {ego_id} is recorded at {ego_frames.size} of the {horizon + 1} "
            f"frames of t=[{traj.time_of(start):.1f}, {traj.time_of(start + horizon):.1f}] s "
            f"(its recording spans t=[{traj.time_of(int(traj.first_frame.loc[ego_id])):.1f}, "
            f"{traj.time_of(int(traj.last_frame.loc[ego_id])):.1f}] s)")

    def col(a):
        return a[window]

    ex, ey = col(traj.x)[is_ego], col(traj.y)[is_ego]
    if not lanes.locate(ex[0], ey[0]).on_road[0]:
        raise SceneError(f"scene {name}: ego vehicle {ego_id} starts off the network at "
                         f"t={traj.time_of(start):.1f} s, (x, y) = ({ex[0]:.2f}, {ey[0]:.2f}) m")
    background = background_tracks(traj, lanes, window, start, horizon, name, ~is_ego)
    heading = col(traj.heading)
    return Scene(
        name=name, ego_id=ego_id, start_frame=start, horizon=horizon, t0_s=traj.time_of(start),
        ego_x=ex, ego_y=ey, ego_heading=heading[is_ego], ego_speed=col(traj.speed)[is_ego],
        ego_lane=col(traj.lane)[is_ego], ego_length=float(col(traj.length)[is_ego][0]),
        ego_width=float(col(traj.width)[is_ego][0]), bg=background)


def background_tracks(traj: Trajectories, lanes: LaneMap, window: slice, start: int, horizon: int, name: str,
                      mask: np.ndarray) -> Tracks:
    """:class:`Tracks` of the rows ``mask`` of ``window`` (frames ``start..start + horizon``):
    checked to lie within :data:`MAX_OFFROAD_M` of the road and to have no gaps, laid out by step."""
    vid = traj.vid[window][mask]
    frame = traj.frame[window][mask]
    bx, by = traj.x[window][mask], traj.y[window][mask]
    near = lanes.near_road(bx, by, MAX_OFFROAD_M)
    if not near.all():
        i = int(np.flatnonzero(~near)[0])
        raise SceneError(f"scene {name}: vehicle {vid[i]} is {lanes.distance_outside(bx[i], by[i])[0]:.1f} m "
                         f"off the network at t={traj.time_of(int(frame[i])):.1f} s, "
                         f"(x, y) = ({bx[i]:.2f}, {by[i]:.2f}) m")
    steps = frame - start
    bounds = np.searchsorted(steps, np.arange(horizon + 2))
    step_rows = [slice(int(bounds[k]), int(bounds[k + 1])) for k in range(horizon + 1)]
    _check_contiguous(name, traj, vid, frame)
    enter = [[] for _ in range(horizon + 1)]
    for r in _first_rows(vid):
        enter[int(steps[r])].append(int(r))
    leave = [[] for _ in range(horizon + 1)]
    last_row = _first_rows(vid[::-1])
    for r in (len(vid) - 1 - last_row):
        k = int(steps[r]) + 1
        if k <= horizon:
            leave[k].append(str(vid[r]))
    rows = np.arange(window.start, window.stop)[mask]
    sumo_x, sumo_y = lanes.onto_road(bx, by)
    return Tracks(
        ids=traj.sumo_ids(rows), x=bx, y=by, heading=traj.heading[window][mask], speed=traj.speed[window][mask],
        length=traj.length[window][mask], width=traj.width[window][mask], lane=traj.lane[window][mask],
        sumo_x=sumo_x, sumo_y=sumo_y, step_rows=step_rows, enter=enter, leave=leave)


def _first_rows(ids: np.ndarray) -> np.ndarray:
    """Row index of each id's first occurrence."""
    _, first = np.unique(ids, return_index=True)
    return first


def _check_contiguous(name: str, traj: Trajectories, vid: np.ndarray, frame: np.ndarray) -> None:
    """Each background vehicle must be recorded at every frame between its first and last in
    the window (a gap would make SUMO drop and re-insert it)."""
    order = np.lexsort((frame, vid))
    v, f = vid[order], frame[order]
    gap = (v[1:] == v[:-1]) & (f[1:] != f[:-1] + 1)
    if gap.any():
        i = int(np.flatnonzero(gap)[0])
        raise SceneError(f"scene {name}: vehicle {v[i]} is missing between t={traj.time_of(int(f[i])):.1f} s "
                         f"and t={traj.time_of(int(f[i + 1])):.1f} s")
