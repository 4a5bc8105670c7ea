"""Multi-agent scenes: a time window of cleaned trajectories in which several vehicles are driven
(the agents) and the others are background.

:func:`window_candidates` lists the vehicles of a window that can be agents, :func:`choose_agents`
picks them (``"all"``, a count drawn with the seed, or a list of ids) and :func:`make_multi_scene`
lays the window out: the agents' recordings per step (:class:`AgentTracks`) and every other
vehicle as :class:`~ngsim_gail.envs.scene.Tracks`, as for the single ego.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from ngsim_gail.base.schema import FRAME_S

from .kinematics import realised_actions
from .lanes import LaneMap
from .scene import SceneError, Tracks, Trajectories, background_tracks


@dataclass
class AgentTracks:
    """The agents' recordings: arrays (agents, steps) with NaN where an agent is not recorded,
    and per agent its SUMO id, first and last step in the window and size (m)."""

    ids: list[str]
    vehicle_ids: np.ndarray
    entry: np.ndarray
    """Step at which each agent enters (its first recorded frame in the window)."""
    exit: np.ndarray
    """Last step of each agent (its last recorded frame in the window, at most the horizon)."""
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    lane: np.ndarray
    length: np.ndarray
    width: np.ndarray

    def __len__(self) -> int:
        return len(self.ids)

    @cached_property
    def actions(self) -> np.ndarray:
        """(agents, steps, 2): the recording's action ``(accel_mps2, turn_rate_radps)`` from each
        step to the next (NaN where the agent is not recorded at both)."""
        out = np.full((*self.x.shape, 2), np.nan)
        out[:, :-1, 0], out[:, :-1, 1] = realised_actions(self.speed, self.heading, FRAME_S)
        return out


@dataclass
class MultiScene:
    """One multi-agent episode's data. Step ``k`` (0..horizon) is frame ``start_frame + k`` at data
    time ``t0_s + 0.1 k``."""

    name: str
    start_frame: int
    horizon: int
    t0_s: float
    agents: AgentTracks
    bg: Tracks

    def time_of(self, step: int) -> float:
        """Data time (s) of step ``step``."""
        return self.t0_s + step * FRAME_S

    @property
    def n_background(self) -> int:
        return self.bg.n_vehicles


def window_candidates(traj: Trajectories, lanes: LaneMap, start: int, horizon: int, pool=None) -> np.ndarray:
    """Sorted ids of the vehicles that can be agents of the window of frames ``start..start +
    horizon``: recorded at two frames or more of it, without gaps, first on a drivable lane, and
    in ``pool`` (ids) when given."""
    window = traj.rows(start, start + horizon)
    vid, frame = traj.vid[window], traj.frame[window]
    if vid.size == 0:
        return np.empty(0, np.int64)
    ids, first, counts = np.unique(vid, return_index=True, return_counts=True)
    last = _last_frames(vid, frame, ids)
    first_frame = frame[first]
    ok = (counts >= 2) & (counts == last - first_frame + 1)
    rows = np.arange(window.start, window.stop)[first]
    ok &= lanes.locate(traj.x[rows], traj.y[rows]).on_road
    if pool is not None:
        ok &= np.isin(ids, np.asarray(list(pool), dtype=np.int64))
    return ids[ok]


def _last_frames(vid: np.ndarray, frame: np.ndarray, ids: np.ndarray) -> np.ndarray:
    order = np.lexsort((frame, vid))
    v, f = vid[order], frame[order]
    ends = np.r_[np.flatnonzero(v[1:] != v[:-1]), v.size - 1]
    return f[ends][np.searchsorted(v[ends], ids)]


def check_agents_spec(agents) -> None:
    """:class:`SceneError` (a ValueError) unless ``agents`` is ``"all"``, a positive int or a list of
    vehicle ids."""
    if isinstance(agents, str):
        if agents != "all":
            raise SceneError(f"agents must be 'all', a number of agents or a list of vehicle ids, got {agents!r}")
    elif isinstance(agents, bool) or not isinstance(agents, (int, np.integer, list, tuple, np.ndarray)):
        raise SceneError(f"agents must be 'all', a number of agents or a list of vehicle ids, got {agents!r}")
    elif isinstance(agents, (int, np.integer)) and agents < 1:
        raise SceneError(f"agents must be at least 1, got {agents}")


def choose_agents(candidates: np.ndarray, agents, rng: np.random.Generator, where: str) -> np.ndarray:
    """The agents' vehicle ids: every candidate (``"all"``), ``K`` of them drawn with ``rng`` (an
    int), or the given ids (each must be a candidate). :class:`SceneError` names the value that
    cannot be met; ``where`` names the window in it."""
    check_agents_spec(agents)
    if isinstance(agents, str):
        if candidates.size == 0:
            raise SceneError(f"{where}: no vehicle can be an agent (none is recorded without gaps from a "
                             "position on the road)")
        return candidates
    if isinstance(agents, (int, np.integer)):
        k = int(agents)
        if k > candidates.size:
            raise SceneError(f"{where}: agents={k} is larger than the {candidates.size} vehicles that can be "
                             f"agents there")
        return np.sort(rng.choice(candidates, size=k, replace=False))
    ids = np.asarray([int(i) for i in agents], dtype=np.int64)
    if ids.size == 0:
        raise SceneError("agents: the list of vehicle ids is empty")
    if np.unique(ids).size != ids.size:
        raise SceneError(f"agents: vehicle ids {sorted(ids.tolist())} hold duplicates")
    can = set(candidates.tolist())
    absent = [int(i) for i in ids if i not in can]
    if absent:
        raise SceneError(f"{where}: agent id {absent[0]} is absent from the window (or is not recorded there "
                         f"without gaps from a position on the road); {candidates.size} vehicles can be agents")
    return np.sort(ids)


def make_multi_scene(traj: Trajectories, lanes: LaneMap, start: int, horizon: int, agent_ids: np.ndarray
                     ) -> MultiScene:
    """The window of frames ``start..start + horizon`` with ``agent_ids`` (from
    :func:`window_candidates`) as agents and every other vehicle as background."""
    name = f"{Path(traj.name).name} {len(agent_ids)} agents t0={traj.time_of(start):.1f}s"
    window = traj.rows(start, start + horizon)
    vid = traj.vid[window]
    is_agent = np.isin(vid, agent_ids)
    bg = background_tracks(traj, lanes, window, start, horizon, name, ~is_agent)
    n = len(agent_ids)
    shape = (n, horizon + 1)
    cols = {c: np.full(shape, np.nan) for c in ("x", "y", "heading", "speed")}
    lane = np.zeros(shape, dtype=np.int64)
    a_rows = np.flatnonzero(is_agent)
    agent = np.searchsorted(agent_ids, vid[a_rows])
    step = traj.frame[window][a_rows] - start
    for c, src in (("x", traj.x), ("y", traj.y), ("heading", traj.heading), ("speed", traj.speed)):
        cols[c][agent, step] = src[window][a_rows]
    lane[agent, step] = traj.lane[window][a_rows]
    recorded = np.isfinite(cols["x"])
    entry = recorded.argmax(axis=1)
    exit_ = horizon - recorded[:, ::-1].argmax(axis=1)
    first = a_rows[np.unique(agent, return_index=True)[1]]  # each agent's first row (rows are in frame order)
    length, width = traj.length[window][first], traj.width[window][first]
    agents = AgentTracks(ids=[str(int(i)) for i in agent_ids], vehicle_ids=np.asarray(agent_ids, np.int64),
                         entry=entry, exit=exit_, lane=lane, length=length, width=width, **cols)
    return MultiScene(name=name, start_frame=int(start), horizon=int(horizon), t0_s=traj.time_of(start),
                      agents=agents, bg=bg)
