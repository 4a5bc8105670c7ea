"""The features (Table 4.1's 51 and the distance to the lane's end) for any number of driven
vehicles at once: one code path for the single ego of ``NgsimI80-v0`` (N = 1) and the agents of
``NgsimI80Parallel-v0``.

Every driven vehicle ("agent" here) sees all rectangles of the step (the background, and the
other agents): one distance cull over the (agent, rectangle) pairs serves the lidar
(:func:`~ngsim_gail.envs.geometry.lidar_pairs`), the collision test and the leader search, all
array operations over those pairs; no loop over agents. Pure numpy; no SUMO.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from gymnasium import spaces

from . import geometry
from .lanes import LaneMap

HARD_BRAKE_MPS2 = -3.0
"""A deceleration beyond this is a hard brake (m/s^2; RAIL's and the field's threshold)."""
BRAKE_RAMP_START_MPS2 = -2.0
"""The smoothed hard-brake penalty ramps from 0 here to 1 at :data:`HARD_BRAKE_MPS2` (m/s^2)."""
EDGE_RAMP_M = 0.5
"""The smoothed off-road penalty ramps from 0 (the body touches the road's edge) to 1 (a corner this
far beyond it, m); it is 1 once the vehicle is off-road."""
TTC_SAFE_S = 3.0
"""The time-to-collision penalty is 0 while the time to reach the leader at the present closing
speed is at least this (s); 3 s is the upper of the field's usual critical TTCs (1.5-3 s)."""
TTC_CRITICAL_S = 1.0
"""...and ramps, linear in inverse TTC, to 1 at this TTC or less (s)."""
HEADWAY_SAFE_S = 1.0
"""The headway penalty is 0 while the time headway to the leader (gap over own speed) is at least
this (s): a closing speed is not needed, so it also marks a follower that sits too close at the
leader's speed, which the TTC penalty does not see."""
HEADWAY_CRITICAL_S = 0.5
"""...and ramps, linear in the headway, to 1 at this headway or less (s)."""
HEADWAY_MIN_SPEED_MPS = 1.0
"""The headway is taken at no less than this speed (m/s), so that a vehicle nearly at rest is
still penalised within 1 m (ramping from 1 m to 0.5 m) of its leader."""


MERGE_HORIZON_S = 1.0
"""A vehicle in a lane beside an agent is merging into the agent's lane when, at its present lateral
speed towards that lane, its side reaches the lane's marking within this time (s; 0 once it reaches
over it). The default of the merge bound's ``merge_horizon_s``, which the envs pass on."""
MERGE_MIN_LATERAL_MPS = 0.2
"""...and moves towards the lane at least this fast (m/s): NGSIM's lane changes cross at about 1 m/s."""


def brake_penalties(accel_mps2):
    """``(hard_brake, hard_brake_smooth)`` of accelerations (m/s^2): the flag ``a < -3`` and the
    ramp from 0 at -2 to 1 at -3 m/s^2."""
    if np.ndim(accel_mps2) == 0:  # the single ego, every step: plain floats
        a = float(accel_mps2)
        ramp = (BRAKE_RAMP_START_MPS2 - a) / (BRAKE_RAMP_START_MPS2 - HARD_BRAKE_MPS2)
        return a < HARD_BRAKE_MPS2, min(max(ramp, 0.0), 1.0)
    a = np.asarray(accel_mps2, dtype=float)
    return a < HARD_BRAKE_MPS2, np.clip((BRAKE_RAMP_START_MPS2 - a) / (BRAKE_RAMP_START_MPS2 - HARD_BRAKE_MPS2),
                                        0.0, 1.0)


class Rectangles(NamedTuple):
    """Vehicles as rectangles: centres (m), headings (rad), lengths and widths (m) and velocity
    components (m/s), one entry per vehicle."""

    cx: np.ndarray
    cy: np.ndarray
    heading: np.ndarray
    length: np.ndarray
    width: np.ndarray
    vx: np.ndarray
    vy: np.ndarray


class SideNeighbours(NamedTuple):
    """Per agent, arrays of shape (N, 2), column 0 the lane to the left and column 1 the lane to the
    right (each as wide as the agent's own lane, beside it): the bumper gap (m) to the nearest vehicle
    whose centre lies ahead in that lane, its velocity along the agent's heading (m/s), and the same for
    the nearest vehicle behind (the gap from its front bumper to the agent's rear bumper). Gaps are
    ``inf`` and speeds NaN where no vehicle is in range; a vehicle alongside has a negative gap."""

    leader_gap_m: np.ndarray
    leader_speed_mps: np.ndarray
    follower_gap_m: np.ndarray
    follower_speed_mps: np.ndarray

    @classmethod
    def empty(cls, n: int) -> SideNeighbours:
        """No vehicle beside any of ``n`` agents."""
        inf, nan = np.full((n, 2), np.inf), np.full((n, 2), np.nan)
        return cls(inf, nan, inf.copy(), nan.copy())


class Merging(NamedTuple):
    """Per agent, arrays of N: the nearest vehicle merging into the agent's lane from a lane beside it
    (:data:`MERGE_HORIZON_S`) whose rear bumper is ahead of the agent's front bumper (the bumper gap,
    m, and its velocity along the agent's heading, m/s), and the same for the nearest whose front
    bumper is behind the agent's rear bumper. Gaps are ``inf`` and speeds NaN for none; a merging
    vehicle alongside is neither."""

    leader_gap_m: np.ndarray
    leader_speed_mps: np.ndarray
    follower_gap_m: np.ndarray
    follower_speed_mps: np.ndarray

    @classmethod
    def empty(cls, n: int) -> Merging:
        """Nobody merging in front of or behind any of ``n`` agents."""
        inf, nan = np.full(n, np.inf), np.full(n, np.nan)
        return cls(inf, nan, inf.copy(), nan.copy())


@dataclass
class Observed:
    """What :func:`observe` finds for each of N agents (arrays over agents)."""

    obs: np.ndarray
    """(N, features) float32 observations."""
    lane_id: np.ndarray
    lane_offset_m: np.ndarray
    leader_gap_m: np.ndarray
    """Front bumper to the leader's rear bumper (m), ``inf`` when no vehicle ahead in the lane is in range."""
    leader: np.ndarray
    """Index of the leader among the rectangles, -1 for none."""
    leader_speed_mps: np.ndarray
    """The leader's velocity along the agent's heading (m/s), NaN for none."""
    collision: np.ndarray
    offroad: np.ndarray
    reversing: np.ndarray
    offroad_smooth: np.ndarray
    """In [0, 1]: 0 while the whole body is on the road, ramping to 1 as a corner gets
    :data:`EDGE_RAMP_M` beyond the road's edge; 1 off-road."""
    origins: np.ndarray
    """(N, 2) beam origins (the agents' centres, m)."""
    ranges: np.ndarray
    """(N, beams) beam ranges (m)."""
    ttc_risk: np.ndarray
    """In [0, 1]: 0 without a leader, while the gap opens, or while the time to collision with the
    leader (gap over closing speed) is at least :data:`TTC_SAFE_S`; ramping, linear in inverse TTC,
    to 1 at :data:`TTC_CRITICAL_S` or less (:func:`ttc_risk`)."""
    road_left_m: np.ndarray
    """Lateral distance from the centre to the road's left edge (m; negative beyond it): the lane's
    left marking plus the lanes beside it (:attr:`~ngsim_gail.envs.lanes.LaneMap.road_left_m`)."""
    road_right_m: np.ndarray
    """The same to the road's right edge (m)."""
    lane_end_m: np.ndarray
    """From the front bumper along the lane to where the lane ends without a continuation (m; an
    acceleration lane's end; ``inf`` where the lane leads on to the network's exit)."""
    relative_heading_rad: np.ndarray
    """Heading relative to the lane (rad, in (-pi, pi], positive to the left)."""
    headway_risk: np.ndarray
    """In [0, 1]: 0 without a leader or while the time headway (gap over speed, the speed at least
    :data:`HEADWAY_MIN_SPEED_MPS`) is at least :data:`HEADWAY_SAFE_S`; ramping, linear in the
    headway, to 1 at :data:`HEADWAY_CRITICAL_S` or less (:func:`headway_risk`)."""
    left_marking_m: np.ndarray
    """Lateral distance from the centre to the lane's left marking (m; the ``left_marking_m`` feature)."""
    right_marking_m: np.ndarray
    """The same to the lane's right marking (m)."""
    side: SideNeighbours
    """The nearest vehicles ahead and behind in the lanes to the left and right (:func:`side_neighbours`;
    empty unless :func:`observe` was asked for them)."""
    follower_gap_m: np.ndarray
    """From the follower's front bumper to the agent's rear bumper (m): the nearest vehicle whose centre
    lies behind in the agent's own lane; ``inf`` for none, and unless :func:`observe` was asked for the
    neighbours."""
    follower_speed_mps: np.ndarray
    """The follower's velocity along the agent's heading (m/s), NaN for none."""
    collision_with: np.ndarray
    """Index among the rectangles of the one the agent overlaps (of several, the nearest centre; -1 for
    none)."""
    merging: Merging
    """The nearest vehicles merging into the agent's lane ahead and behind (:func:`merging`; empty unless
    :func:`observe` was asked for the neighbours)."""


def observe(lanes: LaneMap, x, y, heading, speed, length, width, others: Rectangles, own, gone,
            beam_rel: np.ndarray, max_range_m: float, feature_index: dict[str, slice],
            last_segments: np.ndarray, side: bool = False, merge_horizon_s=MERGE_HORIZON_S) -> Observed:
    """Features of N agents (front-bumper poses ``x, y`` in m, ``heading`` in rad, ``speed`` in
    m/s, sizes in m; arrays of N) among ``others``; ``own`` (N,) is each agent's own index among
    the rectangles (-1 when it is not one of them); ``gone`` (N,): the agent has left the
    network (reported off-road). ``last_segments`` (N,) holds each agent's lane segment of the
    previous step and is updated in place (:meth:`~ngsim_gail.envs.lanes.LaneMap.locate_near`).
    ``side``: find the neighbours in the lanes beside (:attr:`Observed.side`) and the follower in the
    agent's own lane (only the lane and rear bounds read them, so they are left empty otherwise), and
    the vehicles merging into its lane within ``merge_horizon_s`` (s, one value or one per rectangle
    of ``others``: :func:`merging`).
    """
    x, y, heading, speed, length, width = (np.asarray(a, dtype=float) for a in (x, y, heading, speed, length, width))
    n = x.shape[0]
    ch, sh = np.cos(heading), np.sin(heading)
    origins = np.empty((n, 2))
    ecx, ecy = origins[:, 0], origins[:, 1]
    np.subtract(x, 0.5 * length * ch, out=ecx)
    np.subtract(y, 0.5 * length * sh, out=ecy)
    off, left, right, lane_angle, lane_id, on_road = lanes.locate_near(ecx, ecy, last_segments)
    ev = np.empty((n, 2))
    np.multiply(speed, ch, out=ev[:, 0])
    np.multiply(speed, sh, out=ev[:, 1])
    pairs = geometry.pairs_in_range(origins, others.cx, others.cy, others.length, others.width, max_range_m, own)
    ranges, rates = geometry.lidar_pairs(pairs, heading, ev, others.heading, others.length, others.width,
                                         others.vx, others.vy, beam_rel, max_range_m)
    collision, collision_with = _collisions(pairs, n, heading, length, width, others)
    lon, lat = _lane_frame(pairs, lane_angle, off)
    gap, leader = _leaders(pairs, n, lon, lat, 0.5 * (left + right), length, others.length)
    if side:
        beside = side_neighbours(pairs, n, lon, lat, left + right, heading, length, others)
        follower_gap, follower_speed = _followers(pairs, n, lon, lat, 0.5 * (left + right), heading, length, others)
        merge = merging(pairs, n, lon, lat, left + right, lane_angle, heading, length, others, merge_horizon_s)
    else:
        beside, follower_gap, follower_speed = SideNeighbours.empty(n), np.full(n, np.inf), np.full(n, np.nan)
        merge = Merging.empty(n)
    rel = heading - lane_angle
    rel = np.arctan2(np.sin(rel), np.cos(rel))
    offroad = ~on_road | np.asarray(gone, dtype=bool)
    reversing = speed < 0.0
    fi = feature_index
    obs = np.empty((n, fi["road"].stop), dtype=np.float32)
    for name, value in (("speed_mps", speed), ("length_m", length), ("width_m", width), ("lane_offset_m", off),
                        ("relative_heading_rad", rel), ("lane_angle_rad", lane_angle), ("left_marking_m", left),
                        ("right_marking_m", right), ("collision", collision), ("offroad", offroad),
                        ("reversing", reversing)):
        obs[:, fi[name].start] = value
    obs[:, fi["beam_range"]] = ranges
    obs[:, fi["beam_range_rate"]] = rates
    smooth = _offroad_ramp(lanes, ecx, ecy, heading, length, width, rel, left, right, offroad)
    leader_speed = _leader_speeds(leader, heading, others)
    # left/right are the markings of the lane segment locate_near found (last_segments, updated in place)
    road_left, road_right = left + lanes.road_left_m[last_segments], right + lanes.road_right_m[last_segments]
    lane_end = lanes.lane_end_ahead(ecx, ecy, last_segments) - 0.5 * length * np.cos(rel)
    obs[:, fi["lane_end_m"].start] = np.clip(lane_end, 0.0, max_range_m)
    return Observed(obs, lane_id, off, gap, leader, leader_speed, collision, offroad, reversing, smooth, origins,
                    ranges, ttc_risk(gap, leader_speed, speed), road_left, road_right, lane_end, rel,
                    headway_risk(gap, leader, speed), left, right, beside, follower_gap, follower_speed,
                    collision_with, merge)


def _leader_speeds(leader, heading, others: Rectangles) -> np.ndarray:
    """Each agent's leader's velocity along the agent's heading (m/s; NaN without a leader)."""
    out = np.full(np.shape(leader), np.nan)
    has = np.flatnonzero(np.asarray(leader) >= 0)
    if has.size:
        lead, h = leader[has], heading[has]
        out[has] = others.vx[lead] * np.cos(h) + others.vy[lead] * np.sin(h)
    return out


def ttc_risk(gap_m, leader_speed_mps, speed_mps) -> np.ndarray:
    """The time-to-collision penalty of each agent (:attr:`Observed.ttc_risk`) from its leader gap
    (m), its leader's speed along its heading (m/s, NaN: no leader) and its speed (m/s); the closing
    speed is the difference of the two speeds."""
    risk = np.zeros(np.shape(gap_m))
    has = np.flatnonzero(np.isfinite(leader_speed_mps))
    if has.size:
        closing = speed_mps[has] - leader_speed_mps[has]
        inverse_ttc = np.maximum(closing, 0.0) / np.maximum(gap_m[has], 1e-3)   # 1/s; an overlap counts as 1e-3 m
        risk[has] = np.clip((inverse_ttc - 1.0 / TTC_SAFE_S) / (1.0 / TTC_CRITICAL_S - 1.0 / TTC_SAFE_S), 0.0, 1.0)
    return risk


def headway_risk(gap_m, leader, speed_mps) -> np.ndarray:
    """The headway penalty of each agent (:attr:`Observed.headway_risk`) from its leader gap (m,
    negative when overlapping), leader index (-1: none) and speed (m/s)."""
    headway_s = np.asarray(gap_m, dtype=float) / np.maximum(speed_mps, HEADWAY_MIN_SPEED_MPS)
    risk = np.clip((HEADWAY_SAFE_S - headway_s) / (HEADWAY_SAFE_S - HEADWAY_CRITICAL_S), 0.0, 1.0)
    return np.where(np.asarray(leader) >= 0, risk, 0.0)


def _offroad_ramp(lanes: LaneMap, cx, cy, heading, length, width, rel, left, right, offroad) -> np.ndarray:
    """The smoothed off-road penalty (:attr:`Observed.offroad_smooth`); the corners are tested only for
    vehicles whose body reaches over a marking of their lane."""
    smooth = offroad.astype(float)
    reach = 0.5 * width * np.abs(np.cos(rel)) + 0.5 * length * np.abs(np.sin(rel))  # lateral half-extent
    idx = np.flatnonzero(~offroad & (np.minimum(left, right) < reach))
    if idx.size:
        corners = geometry.box_corners(cx[idx], cy[idx], heading[idx], length[idx], width[idx]).reshape(-1, 2)
        beyond = lanes.distance_outside(corners[:, 0], corners[:, 1]).reshape(-1, 4).max(axis=1)
        smooth[idx] = np.clip(beyond / EDGE_RAMP_M, 0.0, 1.0)
    return smooth


def _collisions(pairs: geometry.Pairs, n: int, heading, length, width,
                others: Rectangles) -> tuple[np.ndarray, np.ndarray]:
    """Whether each agent's rectangle overlaps any other (separating axes on the pairs whose
    bounding circles meet), and the index of the rectangle it overlaps (-1 for none; of several, the
    nearest centre)."""
    out = np.zeros(n, dtype=bool)
    partner = np.full(n, -1, dtype=np.int64)
    if pairs.origin.size == 0:
        return out, partner
    o, r = pairs.origin, pairs.rect
    touch = 0.5 * (np.hypot(length[o], width[o]) + np.hypot(others.length[r], others.width[r]))
    close = np.flatnonzero(pairs.d2 <= touch * touch)
    if close.size:
        o, r = o[close], r[close]
        hit = geometry.overlap_pairs(0.0, 0.0, heading[o], length[o], width[o], pairs.relx[close],
                                     pairs.rely[close], others.heading[r], others.length[r], others.width[r])
        out[o[hit]] = True
        if hit.any():
            # nearest centres last, so that they win the assignment
            order = np.argsort(-pairs.d2[close][hit], kind="stable")
            partner[o[hit][order]] = r[hit][order]
    return out, partner


def _lane_frame(pairs: geometry.Pairs, lane_angle, offset) -> tuple[np.ndarray, np.ndarray]:
    """Each pair's rectangle centre along the origin's lane (m, ahead positive) and across it from the
    lane's centre line (m, left positive)."""
    o = pairs.origin
    c, s = np.cos(lane_angle)[o], np.sin(lane_angle)[o]
    return pairs.relx * c + pairs.rely * s, pairs.rely * c - pairs.relx * s + offset[o]


def _nearest(o: np.ndarray, n: int, candidate: np.ndarray, gaps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per origin, the smallest of the ``candidate`` pairs' gaps (``inf`` for none) and that pair's
    position among the pairs (-1 for none; ties to the first)."""
    gap = np.full(n, np.inf)
    at = np.full(n, -1, dtype=np.int64)
    if not candidate.any():
        return gap, at
    gaps = np.where(candidate, gaps, np.inf)
    np.minimum.at(gap, o, gaps)
    best = candidate & (gaps == gap[o])
    first = np.full(n, o.size)
    np.minimum.at(first, o[best], np.flatnonzero(best))
    has = first < o.size
    at[has] = first[has]
    return gap, at


def _leaders(pairs: geometry.Pairs, n: int, lon, lat, half_width, length, other_length):
    """Gap (m, ``inf`` for none) and rectangle index (-1 for none) of each agent's leader: the
    nearest rectangle in range whose centre lies ahead in the agent's lane (ties to the lowest index)."""
    if pairs.origin.size == 0:
        return np.full(n, np.inf), np.full(n, -1, dtype=np.int64)
    o = pairs.origin
    ahead = (lon > 0.0) & (np.abs(lat) < half_width[o])
    gap, at = _nearest(o, n, ahead, lon - 0.5 * other_length[pairs.rect] - 0.5 * length[o])
    return gap, np.where(at >= 0, pairs.rect[np.maximum(at, 0)], -1)


def _followers(pairs: geometry.Pairs, n: int, lon, lat, half_width, heading, length,
               others: Rectangles) -> tuple[np.ndarray, np.ndarray]:
    """Gap (m, ``inf`` for none; from the follower's front bumper to the agent's rear bumper) and
    velocity along the agent's heading (m/s, NaN for none) of each agent's follower: the nearest
    rectangle in range whose centre lies behind in the agent's lane."""
    gap, speed = np.full(n, np.inf), np.full(n, np.nan)
    if pairs.origin.size == 0:
        return gap, speed
    o, r = pairs.origin, pairs.rect
    behind = (lon <= 0.0) & (np.abs(lat) < half_width[o])
    gap, at = _nearest(o, n, behind, -lon - 0.5 * (others.length[r] + length[o]))
    has = at >= 0
    pair = at[has]
    speed[has] = others.vx[r[pair]] * np.cos(heading[has]) + others.vy[r[pair]] * np.sin(heading[has])
    return gap, speed


def merging(pairs: geometry.Pairs, n: int, lon, lat, lane_width, lane_angle, heading, length,
            others: Rectangles, horizon_s=MERGE_HORIZON_S) -> Merging:
    """The :class:`Merging` vehicles of ``n`` agents from their pairs in the lane frame (``lon``, ``lat``:
    :func:`_lane_frame`), their lanes' widths (m) and directions (rad), headings (rad) and lengths (m);
    ``horizon_s`` takes the place of :data:`MERGE_HORIZON_S`, one value (s) or one per rectangle of
    ``others`` (0: only a vehicle already reaching over the marking)."""
    out = Merging.empty(n)
    if pairs.origin.size == 0:
        return out
    o, r = pairs.origin, pairs.rect
    w, side = lane_width[o], np.sign(lat)
    beside = (np.abs(lat) > 0.5 * w) & (np.abs(lat) < 1.5 * w)
    # the other's velocity across the agent's lane, positive towards it
    towards = -side * (others.vy[r] * np.cos(lane_angle[o]) - others.vx[r] * np.sin(lane_angle[o]))
    room = np.maximum(np.abs(lat) - 0.5 * w - 0.5 * others.width[r], 0.0)   # its side to the lane's marking
    with np.errstate(divide="ignore", invalid="ignore"):
        horizon = np.broadcast_to(np.asarray(horizon_s, dtype=float), others.cx.shape)[r]
        soon = (towards >= MERGE_MIN_LATERAL_MPS) & (room <= horizon * towards)
    candidate = beside & soon
    reach = 0.5 * (others.length[r] + length[o])
    along = others.vx[r] * np.cos(heading[o]) + others.vy[r] * np.sin(heading[o])
    for gaps, speeds, gap_of_pair in ((out.leader_gap_m, out.leader_speed_mps, lon - reach),
                                      (out.follower_gap_m, out.follower_speed_mps, -lon - reach)):
        gap, at = _nearest(o, n, candidate & (gap_of_pair >= 0.0), gap_of_pair)
        has = at >= 0
        gaps[:] = gap
        speeds[has] = along[at[has]]
    return out


def side_neighbours(pairs: geometry.Pairs, n: int, lon, lat, lane_width, heading, length,
                    others: Rectangles) -> SideNeighbours:
    """The :class:`SideNeighbours` of ``n`` agents from their pairs in the lane frame (``lon``, ``lat``:
    :func:`_lane_frame`), their lanes' widths (m), headings (rad) and lengths (m)."""
    out = SideNeighbours.empty(n)
    if pairs.origin.size == 0:
        return out
    o, r = pairs.origin, pairs.rect
    w = lane_width[o]
    reach = 0.5 * (others.length[r] + length[o])
    along = others.vx[r] * np.cos(heading[o]) + others.vy[r] * np.sin(heading[o])
    for col, beside in enumerate(((lat > 0.5 * w) & (lat < 1.5 * w), (lat < -0.5 * w) & (lat > -1.5 * w))):
        for gaps, speeds, candidate, gap_of_pair in (
                (out.leader_gap_m, out.leader_speed_mps, beside & (lon > 0.0), lon - reach),
                (out.follower_gap_m, out.follower_speed_mps, beside & (lon <= 0.0), -lon - reach)):
            gap, at = _nearest(o, n, candidate, gap_of_pair)
            has = at >= 0
            gaps[:, col] = gap
            speeds[has, col] = along[at[has]]
    return out


def observation_space(feature_index: dict[str, slice], max_range_m: float) -> spaces.Box:
    """The observation's Box: sizes non-negative, beam ranges within ``[0, max_range_m]``, flags
    within ``[0, 1]``, the distance to the lane's end within ``[0, max_range_m]``, the rest unbounded."""
    fi = feature_index
    n_obs = fi["road"].stop
    low = np.full(n_obs, -np.inf, dtype=np.float32)
    high = np.full(n_obs, np.inf, dtype=np.float32)
    low[fi["length_m"]] = low[fi["width_m"]] = 0.0
    low[fi["beam_range"]], high[fi["beam_range"]] = 0.0, max_range_m
    low[fi["flags"]], high[fi["flags"]] = 0.0, 1.0
    low[fi["road"]], high[fi["road"]] = 0.0, max_range_m
    return spaces.Box(low, high, dtype=np.float32)
