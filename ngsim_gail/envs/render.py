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
               title: str = "", width_px: int = 960, height_px: int = 320,
               view_m: tuple[float, float] = (VIEW_BEHIND_M, VIEW_AHEAD_M)) -> np.ndarray:
    """RGB frame (``height_px`` x ``width_px`` x 3, uint8) of the road from ``view_m[0]`` behind
    to ``view_m[1]`` ahead of ``centre_x_m``: lane markings, other vehicles (grey), the driven
    ones (red; ``ego_corners`` (4, 2) for one, (K, 4, 2) for several) and lidar beams (green, to
    the hit point or full range; none when ``beam_ends`` is empty)."""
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
    if len(beam_ends):
        ax.add_collection(LineCollection(np.stack([np.broadcast_to(beam_origin, beam_ends.shape), beam_ends], 1),
                                         colors="#4caf50", linewidths=1.0))
    if len(other_corners):
        ax.add_collection(PolyCollection(other_corners, facecolors="#b0bec5", edgecolors="black"))
    ego_corners = np.asarray(ego_corners).reshape(-1, 4, 2)
    if len(ego_corners):
        ax.add_collection(PolyCollection(ego_corners, facecolors="#e53935", edgecolors="black"))
    ax.set_xlim(centre_x_m - view_m[0], centre_x_m + view_m[1])
    span_y = (view_m[0] + view_m[1]) * frac * height_px / width_px  # equal aspect, no margins
    mid_y = 0.5 * (lanes.y_min + lanes.y_max) if lanes.y_max - lanes.y_min < span_y else float(beam_origin[1])
    ax.set_ylim(mid_y - span_y / 2, mid_y + span_y / 2)
    ax.set_aspect("equal")
    ax.set_xticks([]), ax.set_yticks([])
    if title:
        fig.suptitle(title, fontsize=10, y=0.99)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()
