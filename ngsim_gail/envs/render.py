"""Headless top-down frames of a scene (matplotlib's Agg canvas, no display needed)."""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.figure import Figure

from .lanes import LaneMap

VIEW_BEHIND_M = 40.0
VIEW_AHEAD_M = 80.0


def draw_frame(lanes: LaneMap, ego_corners: np.ndarray, other_corners: np.ndarray,
               beam_origin: np.ndarray, beam_ends: np.ndarray, centre_x_m: float,
               title: str = "", width_px: int = 960, height_px: int = 320) -> np.ndarray:
    """RGB frame (``height_px`` x ``width_px`` x 3, uint8) of the road around ``centre_x_m``:
    lane markings, other vehicles (grey), the ego (red) and its lidar beams (green, to the hit
    point or full range)."""
    dpi = 80
    fig = Figure(figsize=(width_px / dpi, height_px / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    frac = 0.92 if title else 1.0
    ax = fig.add_axes((0.0, 0.0, 1.0, frac))
    ax.set_facecolor("#3a3a3a")
    hw = lanes.half_width
    nx, ny = -lanes.uy, lanes.ux  # left normal of each segment
    edges = []
    for side in (1.0, -1.0):
        x0, y0 = lanes.ax + side * hw * nx, lanes.ay + side * hw * ny
        x1, y1 = x0 + lanes.ux * lanes.seg_len, y0 + lanes.uy * lanes.seg_len
        edges.append(np.stack([np.stack([x0, y0], -1), np.stack([x1, y1], -1)], axis=1))
    ax.add_collection(LineCollection(np.concatenate(edges), colors="white", linewidths=0.8,
                                     linestyles="dashed"))
    ax.add_collection(LineCollection(np.stack([np.broadcast_to(beam_origin, beam_ends.shape), beam_ends], 1),
                                     colors="#4caf50", linewidths=1.0))
    if len(other_corners):
        ax.add_collection(PolyCollection(other_corners, facecolors="#b0bec5", edgecolors="black"))
    ax.add_collection(PolyCollection(ego_corners[None], facecolors="#e53935", edgecolors="black"))
    ax.set_xlim(centre_x_m - VIEW_BEHIND_M, centre_x_m + VIEW_AHEAD_M)
    span_y = (VIEW_BEHIND_M + VIEW_AHEAD_M) * frac * height_px / width_px  # equal aspect, no margins
    mid_y = 0.5 * (lanes.y_min + lanes.y_max) if lanes.y_max - lanes.y_min < span_y else float(beam_origin[1])
    ax.set_ylim(mid_y - span_y / 2, mid_y + span_y / 2)
    ax.set_aspect("equal")
    ax.set_xticks([]), ax.set_yticks([])
    if title:
        fig.suptitle(title, fontsize=10, y=0.99)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()
