"""The drivable lanes of a SUMO network as straight segments, and where a point lies on them.

Read once from the ``.net.xml`` with sumolib; queries are vectorised numpy over all lane
segments, so the ego's lane features cost a few microseconds and a whole scene's positions can
be checked against the network before SUMO sees them (SUMO's ``moveToXY`` with ``keepRoute=2``
silently accepts positions far off the road).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import sumolib

import sumo_networks as net

SUMO_OFFROAD_TOLERANCE_M = 0.3
"""How far beside the road a position given to SUMO may lie (m). SUMO maps a ``moveToXY`` point onto a
lane up to about 0.85 m beyond its edge (measured on I-80 with libsumo 1.28); the check that
enforces this is a 0.5 m raster, exact to 0.35 m, so this tolerance keeps every point within 0.65 m."""
EDGE_MARGIN_M = 0.1
"""How far inside a lane's edge :meth:`LaneMap.onto_road` puts a point it moves (m)."""


@dataclass(frozen=True)
class LanePoint:
    """Where points lie relative to their nearest lane (arrays, one entry per point).

    ``offset_m`` is the signed lateral distance from the lane centre line (positive to the left of
    the lane's direction), ``left_m``/``right_m`` the distances to the lane's left and right
    markings (positive while inside the lane), ``lane_angle_rad`` the direction of the lane
    segment (CCW from +x), ``lane_id`` the NGSIM lane id, ``on_road`` whether the point lies inside
    some drivable lane.
    """

    offset_m: np.ndarray
    left_m: np.ndarray
    right_m: np.ndarray
    lane_angle_rad: np.ndarray
    lane_id: np.ndarray
    sumo_lane: np.ndarray
    on_road: np.ndarray
    segment: np.ndarray


class LaneMap:
    """All lane segments of a network (internal junction lanes included, as they are drivable)."""

    def __init__(self, net_file: str):
        network = sumolib.net.readNet(str(net_file), withInternal=True)
        ax, ay, bx, by, width, names = [], [], [], [], [], []
        for edge in network.getEdges(withInternal=True):
            for lane in edge.getLanes():
                shape = np.asarray(lane.getShape(), dtype=float)
                for (x0, y0), (x1, y1) in zip(shape[:-1], shape[1:]):
                    if np.hypot(x1 - x0, y1 - y0) < 1e-6:
                        continue
                    ax.append(x0), ay.append(y0), bx.append(x1), by.append(y1)
                    width.append(lane.getWidth()), names.append(lane.getID())
        self.ax, self.ay = np.array(ax), np.array(ay)
        dx, dy = np.array(bx) - self.ax, np.array(by) - self.ay
        self.seg_len = np.hypot(dx, dy)
        self.ux, self.uy = dx / self.seg_len, dy / self.seg_len
        self.half_width = 0.5 * np.array(width)
        self.angle = np.arctan2(dy, dx)
        self.lane_names = np.array(names)
        # NGSIM lane of each segment from its centre line's lateral position (1 at the left edge);
        # the curved on-ramp lies right of lane 7 and is lane 7.
        mid_y = self.ay + 0.5 * dy
        self.lane_id = np.clip(net.lane_from_y(mid_y), 1, net.RAMP_LANE_ID).astype(int)
        self.x_min, self.x_max = float(min(ax + bx)), float(max(ax + bx))
        self.y_min, self.y_max = float(min(ay + by)), float(max(ay + by))
        self._rasters: dict[float, np.ndarray] = {}
        self._segments = list(zip(ax, ay, self.ux.tolist(), self.uy.tolist(), self.seg_len.tolist(),
                                  self.half_width.tolist(), self.angle.tolist(), self.lane_id.tolist()))
        self._last = 0
        self.road_left_m, self.road_right_m = self._road_beyond_markings()
        self.lane_end_m = self._lane_ends(network, names)

    def _road_beyond_markings(self, step_m: float = 0.1, reach_m: float = 30.0) -> tuple[np.ndarray, np.ndarray]:
        """How far the road goes on beyond each segment's left and right lane markings (m; 0 for an
        outermost lane), probed outwards from the segment's midpoint in steps of ``step_m`` up to
        ``reach_m``: the width of the lanes beside it up to the first point off the road (a gore
        between a ramp and the mainline ends the road as the road's outer edge does)."""
        mid_x = self.ax + 0.5 * self.seg_len * self.ux
        mid_y = self.ay + 0.5 * self.seg_len * self.uy
        steps = np.arange(0.5 * step_m, reach_m, step_m)
        out = []
        for side in (1.0, -1.0):  # left, then right; the left normal is (-uy, ux)
            lateral = side * (self.half_width[:, None] + steps[None, :])
            px = mid_x[:, None] - lateral * self.uy[:, None]
            py = mid_y[:, None] + lateral * self.ux[:, None]
            off = (self.distance_outside(px.ravel(), py.ravel()) > 1e-9).reshape(px.shape)
            # the last probe on the road is half a step before the first one off it
            out.append(np.where(off.any(axis=1), steps[off.argmax(axis=1)] - 0.5 * step_m, reach_m))
        return out[0], out[1]

    def _lane_ends(self, network, names: list[str]) -> np.ndarray:
        """For each segment, the distance (m) from its start along its lane, and the lanes it
        continues into, to where that lane ends without a continuation (an acceleration lane's end);
        ``inf`` where every lane ahead leads on to the network's exit."""
        lanes = {lane.getID(): lane for edge in network.getEdges(withInternal=True) for lane in edge.getLanes()}
        after: dict[str, float] = {}  # lane id -> distance from its end to the dead end ahead

        def beyond(lane_id: str) -> float:
            if lane_id not in after:
                after[lane_id] = np.inf  # a cycle, were there one, counts as leading on
                lane = lanes[lane_id]
                nexts = []
                for c in lane.getOutgoing():
                    via, to = c.getViaLaneID(), c.getToLane()
                    via_len = lanes[via].getLength() if via in lanes else 0.0
                    nexts.append(via_len + to.getLength() + beyond(to.getID()))
                if not nexts and lane.getEdge().getFunction() == "internal":
                    after[lane_id] = np.inf
                elif not nexts:   # a dead end, unless its road leaves the network here
                    after[lane_id] = np.inf if not lane.getEdge().getToNode().getOutgoing() else 0.0
                else:
                    after[lane_id] = max(nexts)
            return after[lane_id]

        names_arr = np.asarray(names)
        ends = np.empty(len(names))
        for lane_id in dict.fromkeys(names):
            segs = np.flatnonzero(names_arr == lane_id)            # in the order of the lane's shape
            to_end = np.cumsum(self.seg_len[segs][::-1])[::-1]     # from each segment's start to the lane's end
            ends[segs] = to_end + beyond(lane_id)
        return ends

    def lane_end_ahead(self, x_m, y_m, segments) -> np.ndarray:
        """The distance (m) from points on the given segments along their lanes to where the lane
        ends without a continuation (``inf`` where it leads on to the network's exit)."""
        seg = np.asarray(segments, dtype=np.int64)
        along = ((np.asarray(x_m, dtype=float) - self.ax[seg]) * self.ux[seg]
                 + (np.asarray(y_m, dtype=float) - self.ay[seg]) * self.uy[seg])
        return self.lane_end_m[seg] - along

    def locate_point(self, x_m: float, y_m: float) -> tuple[float, float, float, float, int, bool]:
        """:meth:`locate` for one point, as ``(offset_m, left_m, right_m, lane_angle_rad,
        lane_id, on_road)``. The segment found last time is tried first: a point still inside
        its lane (the usual case from one 0.1 s step to the next) costs a few scalar operations.
        """
        ax, ay, ux, uy, length, hw, angle, lane_id = self._segments[self._last]
        rx, ry = x_m - ax, y_m - ay
        along = rx * ux + ry * uy
        lateral = ry * ux - rx * uy
        if 0.0 <= along <= length and -hw <= lateral <= hw:
            return lateral, hw - lateral, hw + lateral, angle, lane_id, True
        p = self.locate(x_m, y_m)
        self._last = int(p.segment[0])
        return (float(p.offset_m[0]), float(p.left_m[0]), float(p.right_m[0]),
                float(p.lane_angle_rad[0]), int(p.lane_id[0]), bool(p.on_road[0]))

    def locate_near(self, x_m: np.ndarray, y_m: np.ndarray, last_segments: np.ndarray):
        """:meth:`locate_point` for N points, each with its own previous segment
        ``last_segments`` (N,), updated in place: a point still inside that segment's lane costs a
        few array operations, the others go through :meth:`locate`. Returns arrays
        ``(offset_m, left_m, right_m, lane_angle_rad, lane_id, on_road)``; the same numbers as
        :meth:`locate_point` given the same previous segment (one point takes its scalar path)."""
        if x_m.shape[0] == 1:
            self._last = int(last_segments[0])
            off, left, right, angle, lane_id, on_road = self.locate_point(float(x_m[0]), float(y_m[0]))
            last_segments[0] = self._last
            return (np.array([off]), np.array([left]), np.array([right]), np.array([angle]),
                    np.array([lane_id]), np.array([on_road]))
        seg = last_segments
        rx, ry = x_m - self.ax[seg], y_m - self.ay[seg]
        ux, uy = self.ux[seg], self.uy[seg]
        along = rx * ux + ry * uy
        lateral = ry * ux - rx * uy
        hw = self.half_width[seg]
        inside = (along >= 0.0) & (along <= self.seg_len[seg]) & (lateral >= -hw) & (lateral <= hw)
        off, left, right = lateral, hw - lateral, hw + lateral
        angle, lane_id, on_road = self.angle[seg], self.lane_id[seg], np.ones(x_m.shape[0], dtype=bool)
        miss = np.flatnonzero(~inside)
        if miss.size:
            p = self.locate(x_m[miss], y_m[miss])
            off[miss], left[miss], right[miss] = p.offset_m, p.left_m, p.right_m
            angle[miss], lane_id[miss], on_road[miss] = p.lane_angle_rad, p.lane_id, p.on_road
            last_segments[miss] = p.segment
        return off, left, right, angle, lane_id, on_road

    def distance_outside(self, x_m, y_m, chunk: int = 4096) -> np.ndarray:
        """Distance (m) of each point from the drivable area: 0 inside a lane."""
        x = np.atleast_1d(np.asarray(x_m, dtype=float))
        y = np.atleast_1d(np.asarray(y_m, dtype=float))
        out = np.empty(x.shape[0])
        for i in range(0, x.shape[0], chunk):
            rx = x[i:i + chunk, None] - self.ax
            ry = y[i:i + chunk, None] - self.ay
            along = rx * self.ux + ry * self.uy
            lateral = -rx * self.uy + ry * self.ux
            beyond = np.maximum(np.maximum(-along, along - self.seg_len), 0.0)
            out[i:i + chunk] = np.hypot(beyond, np.maximum(np.abs(lateral) - self.half_width, 0.0)).min(axis=1)
        return out

    def near_road(self, x_m, y_m, tolerance_m: float) -> np.ndarray:
        """Whether points lie within ``tolerance_m`` of the drivable area, from a 0.5 m raster of
        :meth:`distance_outside` (built once per tolerance; a lookup costs ~10 ns a point)."""
        cell = 0.5
        key = float(tolerance_m)
        if key not in self._rasters:
            xs = np.arange(self.x_min - 10.0, self.x_max + 10.0, cell) + cell / 2
            ys = np.arange(self.y_min - 10.0, self.y_max + 10.0, cell) + cell / 2
            gx, gy = np.meshgrid(xs, ys, indexing="ij")
            dist = self.distance_outside(gx.ravel(), gy.ravel()).reshape(gx.shape)
            # a cell counts as near when its centre is within tolerance plus half its diagonal
            self._rasters[key] = dist <= key + cell * 0.7072
        raster = self._rasters[key]
        x = np.asarray(x_m, dtype=float)
        y = np.asarray(y_m, dtype=float)
        i = np.floor((x - (self.x_min - 10.0)) / cell).astype(np.int64)
        j = np.floor((y - (self.y_min - 10.0)) / cell).astype(np.int64)
        inside = (i >= 0) & (i < raster.shape[0]) & (j >= 0) & (j < raster.shape[1])
        result = np.zeros(x.shape, dtype=bool)
        result[inside] = raster[i[inside], j[inside]]
        return result

    def onto_road(self, x_m, y_m):
        """Positions SUMO can hold: each point beside the road by more than
        :data:`SUMO_OFFROAD_TOLERANCE_M` moved sideways onto its nearest lane (to
        :data:`EDGE_MARGIN_M` inside that lane's edge); every other point unchanged.

        ``moveToXY`` with ``keepRoute=2`` takes a point beside the road as "off every lane", and
        libsumo 1.28 then crashes (segmentation fault) in the next simulation step whenever FCD
        output is on. The features, events and recorded positions never use these positions; only
        SUMO's copy of the vehicle (and so its FCD output) does. Points beyond the ends of the
        road along it are left as they are (SUMO handles those). Scalars in, floats out; arrays
        in, arrays out.
        """
        x = np.asarray(x_m, dtype=float)
        y = np.asarray(y_m, dtype=float)
        off = ~self.near_road(x, y, SUMO_OFFROAD_TOLERANCE_M)
        if not off.any():
            return (float(x), float(y)) if x.ndim == 0 else (x, y)
        x, y = np.atleast_1d(x).copy(), np.atleast_1d(y).copy()
        idx = np.flatnonzero(np.atleast_1d(off))
        p = self.locate(x[idx], y[idx])
        seg = p.segment
        along = (x[idx] - self.ax[seg]) * self.ux[seg] + (y[idx] - self.ay[seg]) * self.uy[seg]
        beside = (along >= 0.0) & (along <= self.seg_len[seg])
        limit = self.half_width[seg] - EDGE_MARGIN_M
        shift = np.where(beside, p.offset_m - np.clip(p.offset_m, -limit, limit), 0.0)
        # the lateral offset is positive to the left of the segment, whose left normal is (-uy, ux)
        x[idx] += shift * self.uy[seg]
        y[idx] -= shift * self.ux[seg]
        return (float(x[0]), float(y[0])) if np.ndim(x_m) == 0 else (x, y)

    def locate(self, x_m, y_m) -> LanePoint:
        """Nearest lane of each point ``(x_m, y_m)`` (arrays or scalars, network frame, m)."""
        x = np.atleast_1d(np.asarray(x_m, dtype=float))[:, None]
        y = np.atleast_1d(np.asarray(y_m, dtype=float))[:, None]
        rx, ry = x - self.ax, y - self.ay
        along = rx * self.ux + ry * self.uy
        lateral = -rx * self.uy + ry * self.ux          # positive to the left of the segment
        beyond = np.maximum(np.maximum(-along, along - self.seg_len), 0.0)
        # Rank segments by the distance outside their lane polygon (0 inside), then by |lateral|.
        outside = np.hypot(beyond, np.maximum(np.abs(lateral) - self.half_width, 0.0))
        score = outside * 1e6 + np.abs(lateral) + beyond
        best = np.argmin(score, axis=1)
        rows = np.arange(x.shape[0])
        off = lateral[rows, best]
        hw = self.half_width[best]
        return LanePoint(
            offset_m=off,
            left_m=hw - off,
            right_m=hw + off,
            lane_angle_rad=self.angle[best],
            lane_id=self.lane_id[best],
            sumo_lane=self.lane_names[best],
            on_road=outside[rows, best] <= 1e-9,
            segment=best,
        )


@lru_cache(maxsize=4)
def lane_map(net_file: str = str(net.I80_NET)) -> LaneMap:
    """The :class:`LaneMap` of ``net_file``, read once per process."""
    return LaneMap(net_file)
