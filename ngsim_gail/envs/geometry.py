"""Oriented-rectangle geometry of vehicles: boxes from poses, lidar scans and collisions.

Pure, vectorised numpy; no SUMO. A vehicle is a rectangle of ``length_m`` x ``width_m`` whose pose
is the centre of its **front bumper** ``(x_m, y_m)`` and its heading (rad, counter-clockwise from
+x), the convention of NGSIM, SUMO and :mod:`sumo_networks`.
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np


def box_centres(x_m, y_m, heading_rad, length_m):
    """Centres ``(cx, cy)`` of the rectangles whose front-bumper centre is ``(x_m, y_m)``."""
    half = 0.5 * np.asarray(length_m, dtype=float)
    return x_m - half * np.cos(heading_rad), y_m - half * np.sin(heading_rad)


def box_corners(cx, cy, heading_rad, length_m, width_m):
    """Corners of rectangles centred on ``(cx, cy)``: array ``(..., 4, 2)`` counter-clockwise,
    starting at the front-left corner."""
    c, s = np.cos(heading_rad), np.sin(heading_rad)
    hl, hw = 0.5 * np.asarray(length_m, dtype=float), 0.5 * np.asarray(width_m, dtype=float)
    signs_l = np.array([1.0, -1.0, -1.0, 1.0])
    signs_w = np.array([1.0, 1.0, -1.0, -1.0])
    dl = np.multiply.outer(hl, signs_l)
    dw = np.multiply.outer(hw, signs_w)
    c, s = np.asarray(c)[..., None], np.asarray(s)[..., None]
    px = np.asarray(cx)[..., None] + dl * c - dw * s
    py = np.asarray(cy)[..., None] + dl * s + dw * c
    return np.stack([px, py], axis=-1)


def beam_angles(n_beams: int = 20) -> np.ndarray:
    """Beam directions relative to the ego heading, rad: ``2*pi*k/n`` for ``k = 0..n-1``
    (beam 0 straight ahead, then counter-clockwise: beam 5 of 20 points left, 10 backwards)."""
    return 2.0 * np.pi * np.arange(n_beams) / n_beams


def lidar_scan(origin_xy, ego_heading_rad, cx, cy, heading_rad, length_m, width_m,
               vx_mps, vy_mps, ego_v_xy, rel_angles_rad, max_range_m: float = 100.0):
    """Ranges and range rates of beams cast from ``origin_xy`` against oriented rectangles.

    Each beam ``k`` leaves ``origin_xy`` in direction ``ego_heading_rad + rel_angles_rad[k]`` and
    stops at the first rectangle it meets. The range (m) is the distance to that point, or
    ``max_range_m`` when nothing lies within it (0 when the origin is inside a rectangle). The
    range rate (m/s) is the hit vehicle's velocity relative to the ego projected on the beam
    (positive: the hit point moves away), 0 without a hit.

    Rectangles whose bounding circle lies beyond ``max_range_m`` are culled, then
    :func:`lidar_scan_relative` tests the rest.
    """
    relx, rely = cx - float(origin_xy[0]), cy - float(origin_xy[1])
    hl, hw = 0.5 * length_m, 0.5 * width_m
    reach = max_range_m + np.sqrt(hl * hl + hw * hw)
    idx = np.flatnonzero(relx * relx + rely * rely <= reach * reach)
    return lidar_scan_relative(ego_heading_rad, relx[idx], rely[idx], heading_rad[idx], length_m[idx],
                               width_m[idx], vx_mps[idx], vy_mps[idx], ego_v_xy, rel_angles_rad, max_range_m)


def lidar_scan_relative(ego_heading_rad, relx, rely, heading_rad, length_m, width_m, vx_mps, vy_mps,
                        ego_v_xy, rel_angles_rad, max_range_m: float = 100.0):
    """:func:`lidar_scan` without culling, for rectangle centres ``(relx, rely)`` given relative
    to the beams' origin (a caller that culls once for several features uses this).

    The slab method in each rectangle's own frame, for all (rectangle, beam) pairs at once.
    """
    angles = ego_heading_rad + rel_angles_rad
    dx, dy = np.cos(angles), np.sin(angles)
    n_beams = dx.shape[0]
    ranges = np.full(n_beams, max_range_m)
    rates = np.zeros(n_beams)
    if relx.shape[0] == 0:
        return ranges, rates
    t_hit = _slab_hits(relx[:, None], rely[:, None], np.cos(heading_rad)[:, None], np.sin(heading_rad)[:, None],
                       dx, dy, (0.5 * length_m)[:, None], (0.5 * width_m)[:, None], max_range_m)
    first = np.argmin(t_hit, axis=0)
    t_first = t_hit[first, np.arange(n_beams)]
    got = np.isfinite(t_first)
    ranges[got] = t_first[got]
    veh = first[got]
    rates[got] = ((vx_mps[veh] - ego_v_xy[0]) * dx[got] + (vy_mps[veh] - ego_v_xy[1]) * dy[got])
    return ranges, rates


def _slab_hits(relx, rely, c, s, dx, dy, half_length_m, half_width_m, max_range_m: float) -> np.ndarray:
    """Distance along each beam (direction ``dx, dy``) to where it enters each rectangle (centre
    ``relx, rely`` from the beam's origin, heading cosine/sine ``c, s``, half sizes), ``inf``
    without a hit within ``max_range_m``: the slab method in the rectangle's own frame. The
    arguments broadcast to (rectangles or pairs, beams)."""
    # Ray directions in each rectangle's frame. Each slab is entered/left at t = mid -+ half,
    # with mid = (centre offset along the axis) / d and half = h / |d|.
    du, dv = c * dx + s * dy, c * dy - s * dx
    # a beam parallel to a slab (common: a car straight ahead in the same lane) gets a tiny
    # component instead of 0, so that 0 * inf never makes NaN
    du[du == 0.0] = 1e-30
    dv[dv == 0.0] = 1e-30
    with np.errstate(over="ignore"):
        inv_u, inv_v = 1.0 / du, 1.0 / dv
        mid_u = (relx * c + rely * s) * inv_u
        mid_v = (rely * c - relx * s) * inv_v
        half_u = half_length_m * np.abs(inv_u)
        half_v = half_width_m * np.abs(inv_v)
        t_enter = np.maximum(mid_u - half_u, mid_v - half_v)
        t_exit = np.minimum(mid_u + half_u, mid_v + half_v)
    t_hit = np.maximum(t_enter, 0.0)
    t_hit[~((t_exit >= t_hit) & (t_hit <= max_range_m))] = np.inf
    return t_hit


class Pairs(NamedTuple):
    """(origin, rectangle) pairs within lidar reach, sorted by origin then rectangle:
    indices, the rectangle centre relative to the origin (m) and its squared distance (m^2)."""

    origin: np.ndarray
    rect: np.ndarray
    relx: np.ndarray
    rely: np.ndarray
    d2: np.ndarray
    n_origins: int


def pairs_in_range(origins_xy, cx, cy, length_m, width_m, max_range_m: float = 100.0, own=None) -> Pairs:
    """The (origin, rectangle) pairs whose rectangle's bounding circle comes within
    ``max_range_m`` of the origin; ``own`` (N,) is each origin's own rectangle (left out; -1 for
    none)."""
    origins_xy = np.asarray(origins_xy, dtype=float).reshape(-1, 2)
    n = origins_xy.shape[0]
    if n == 0 or np.shape(cx)[0] == 0:
        e = np.empty(0)
        return Pairs(np.empty(0, np.int64), np.empty(0, np.int64), e, e, e, n)
    hl, hw = 0.5 * length_m, 0.5 * width_m
    reach = max_range_m + np.sqrt(hl * hl + hw * hw)
    dxy_x, dxy_y = cx[None, :] - origins_xy[:, 0:1], cy[None, :] - origins_xy[:, 1:2]
    d2 = dxy_x * dxy_x + dxy_y * dxy_y
    near = d2 <= reach[None, :] * reach[None, :]
    if own is not None:
        own = np.asarray(own).reshape(-1)
        rows = np.flatnonzero(own >= 0)
        near[rows, own[rows]] = False
    oi, ri = np.nonzero(near)
    return Pairs(oi, ri, dxy_x[oi, ri], dxy_y[oi, ri], d2[oi, ri], n)


def lidar_scan_many(origins_xy, ego_headings_rad, ego_v_xy, cx, cy, heading_rad, length_m, width_m,
                    vx_mps, vy_mps, rel_angles_rad, max_range_m: float = 100.0, own=None):
    """:func:`lidar_scan` for ``N`` beam origins at once, against the same ``M`` rectangles: array
    operations over the (origin, rectangle) pairs within range, no loop over origins.

    ``origins_xy`` (N, 2), ``ego_headings_rad`` (N,), ``ego_v_xy`` (N, 2); ``own`` (N,) is the
    index among the rectangles of each origin's own vehicle (left out of its scan; -1 for none).
    Returns ranges and range rates, each (N, beams), equal to ``N`` calls of :func:`lidar_scan`
    that each leave out the origin's own rectangle (same arithmetic, same ties).
    """
    pairs = pairs_in_range(origins_xy, cx, cy, length_m, width_m, max_range_m, own)
    return lidar_pairs(pairs, ego_headings_rad, ego_v_xy, heading_rad, length_m, width_m, vx_mps, vy_mps,
                       rel_angles_rad, max_range_m)


def lidar_pairs(pairs: Pairs, ego_headings_rad, ego_v_xy, heading_rad, length_m, width_m, vx_mps, vy_mps,
                rel_angles_rad, max_range_m: float = 100.0):
    """:func:`lidar_scan_many` on the pairs of :func:`pairs_in_range` (a caller that culls once
    for several features uses this).

    With evenly spaced beams (:func:`beam_angles`) each pair is tested only on the beams that can
    meet its rectangle's bounding circle (one or two of 20 for a car more than 15 m away), which
    is what makes many origins cheap; other beam sets test every beam of every pair.
    """
    rel_angles_rad = np.asarray(rel_angles_rad, dtype=float)
    n, n_beams = pairs.n_origins, rel_angles_rad.shape[0]
    ranges = np.full((n, n_beams), max_range_m)
    rates = np.zeros((n, n_beams))
    oi, ri = pairs.origin, pairs.rect
    if oi.size == 0:
        return ranges, rates
    headings = np.asarray(ego_headings_rad, dtype=float).reshape(-1)
    angles = headings[:, None] + rel_angles_rad[None, :]
    cos_o, sin_o = np.cos(angles), np.sin(angles)                              # (origins, beams)
    relx, rely = pairs.relx, pairs.rely
    if _evenly_spaced(rel_angles_rad):
        hl, hw = 0.5 * length_m[ri], 0.5 * width_m[ri]
        pi, bi = _beams_meeting_circles(relx, rely, pairs.d2, np.sqrt(hl * hl + hw * hw), headings[oi], n_beams)
    else:
        pi, bi = np.repeat(np.arange(oi.size), n_beams), np.tile(np.arange(n_beams), oi.size)
    if pi.size == 0:
        return ranges, rates
    o, r = oi[pi], ri[pi]
    dx, dy = cos_o[o, bi], sin_o[o, bi]
    t_hit = _slab_hits(relx[pi], rely[pi], np.cos(heading_rad[r]), np.sin(heading_rad[r]), dx, dy,
                       0.5 * length_m[r], 0.5 * width_m[r], max_range_m)
    # per origin and beam: the nearest hit, and (ties to the lowest rectangle index, as the
    # candidates are in rectangle order within an origin) the candidate that made it
    key = o * n_beams + bi
    t_first = np.full(n * n_beams, np.inf)
    np.minimum.at(t_first, key, t_hit)
    hit = np.isfinite(t_hit) & (t_hit == t_first[key])
    first = np.full(n * n_beams, pi.size)
    np.minimum.at(first, key[hit], np.flatnonzero(hit))
    cells = np.flatnonzero(first < pi.size)
    c = first[cells]
    ranges.reshape(-1)[cells] = t_first[cells]
    ev = np.asarray(ego_v_xy, dtype=float).reshape(-1, 2)
    veh, oc = r[c], o[c]
    rates.reshape(-1)[cells] = (vx_mps[veh] - ev[oc, 0]) * dx[c] + (vy_mps[veh] - ev[oc, 1]) * dy[c]
    return ranges, rates


def _evenly_spaced(rel_angles_rad: np.ndarray) -> bool:
    """Whether the beams are those of :func:`beam_angles` (``2*pi*k/n``)."""
    return bool(np.array_equal(rel_angles_rad, _even_beams(rel_angles_rad.shape[0])))


@lru_cache(maxsize=8)
def _even_beams(n_beams: int) -> np.ndarray:
    return beam_angles(n_beams)


_ANGLE_MARGIN = 1e-6
"""Margin (in beam spacings) by which :func:`_beams_meeting_circles` widens each interval, so that
rounding never leaves out a beam that grazes a bounding circle."""


def _beams_meeting_circles(relx, rely, d2, radius, heading, n_beams: int):
    """(pair, beam) candidates: for each pair (rectangle centre ``relx, rely`` from its origin,
    bounding-circle ``radius``, origin heading), the beams ``2*pi*k/n_beams`` from the heading
    whose direction lies within the angle the circle subtends; every beam when the origin lies in
    the circle. Returns pair indices and beam indices, in pair order."""
    step = 2.0 * np.pi / n_beams
    d = np.sqrt(d2)
    inside = d <= radius
    half = np.arcsin(np.minimum(radius / np.where(inside, 1.0, d), 1.0))
    centre = (np.arctan2(rely, relx) - heading) / step
    lo = np.ceil(centre - half / step - _ANGLE_MARGIN).astype(np.int64)
    count = np.floor(centre + half / step + _ANGLE_MARGIN).astype(np.int64) - lo + 1
    count = np.minimum(np.maximum(count, 0), n_beams)
    lo[inside], count[inside] = 0, n_beams
    pair = np.repeat(np.arange(relx.shape[0]), count)
    starts = np.cumsum(count) - count
    beam = (lo[pair] + np.arange(pair.size) - starts[pair]) % n_beams
    return pair, beam


def boxes_overlap(cx0, cy0, h0, l0, w0, cx, cy, heading_rad, length_m, width_m) -> np.ndarray:
    """Which rectangles ``(cx, cy, heading_rad, length_m, width_m)`` overlap rectangle 0 (centre,
    heading, length, width): :func:`overlap_pairs` after culling by bounding circles (touching
    counts as overlap)."""
    cx, cy, heading_rad = np.asarray(cx, dtype=float), np.asarray(cy, dtype=float), np.asarray(heading_rad)
    length_m, width_m = np.asarray(length_m, dtype=float), np.asarray(width_m, dtype=float)
    result = np.zeros(cx.shape[0], dtype=bool)
    # only rectangles whose bounding circles meet can overlap
    reach = 0.5 * (np.hypot(l0, w0) + np.hypot(length_m, width_m))
    cand = np.flatnonzero((cx - cx0) ** 2 + (cy - cy0) ** 2 <= reach * reach)
    if cand.size:
        result[cand] = overlap_pairs(cx0, cy0, h0, l0, w0, cx[cand], cy[cand], heading_rad[cand], length_m[cand],
                                     width_m[cand])
    return result


def overlap_pairs(cx0, cy0, h0, l0, w0, cx, cy, heading_rad, length_m, width_m) -> np.ndarray:
    """Whether rectangle pairs overlap, element by element (the arguments broadcast): the
    separating-axis test on both rectangles' edge normals (touching counts as overlap)."""
    dx, dy = cx - cx0, cy - cy0
    c0, s0 = np.cos(h0), np.sin(h0)
    c, s = np.cos(heading_rad), np.sin(heading_rad)
    cd = np.abs(c * c0 + s * s0)        # |cos| and |sin| of the heading difference
    sd = np.abs(s * c0 - c * s0)
    hl, hw, hl0, hw0 = 0.5 * length_m, 0.5 * width_m, 0.5 * l0, 0.5 * w0
    # separated along an axis when the centre distance exceeds the sum of the projected half-sizes
    sep = np.abs(dx * c0 + dy * s0) > hl0 + hl * cd + hw * sd      # first rectangle's length axis
    sep |= np.abs(dy * c0 - dx * s0) > hw0 + hl * sd + hw * cd     # first rectangle's width axis
    sep |= np.abs(dx * c + dy * s) > hl + hl0 * cd + hw0 * sd      # second's length axis
    sep |= np.abs(dy * c - dx * s) > hw + hl0 * sd + hw0 * cd      # second's width axis
    return ~sep
