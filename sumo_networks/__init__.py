"""SUMO networks shipped with ngsim-gail, and the fixed geometry of the I-80 study area.

Frames
------
All project code works in the **network frame**, which is SUMO's own Cartesian frame for
``i80/i80.net.xml`` (built with ``--offset.disable-normalization``, so no offset applies):

* ``x_m`` = NGSIM ``Local_Y`` converted to metres: longitudinal, 0 at the study area's entry edge,
  increasing in the direction of travel (eastbound I-80 points along +x).
* ``y_m`` = minus NGSIM ``Local_X`` in metres: lateral, 0 at the left (median) road edge,
  negative to the right. Lane centres lie at ``y = -(lane_id - 0.5) * 3.66``.
* Headings are radians, counter-clockwise from +x (0 = driving straight along the road).
  SUMO's navigational angle in degrees is ``90 - degrees(heading)``.

Both NGSIM and SUMO positions refer to the centre of the front bumper.

Lanes
-----
NGSIM counts lanes from the left (1 = HOV lane, 6 = rightmost, 7 = Powell Street on-ramp /
acceleration lane, 9 = shoulder). SUMO counts from the right (index 0). On the six-lane edges
``sumo_index = 6 - lane_id``; on ``i80_merge`` (seven lanes, x in [180.9, 236.5] m) it is
``7 - lane_id``, so NGSIM lane 7 is index 0 there. Upstream of x = 180.9 m the ramp is its own
one-lane edge (``powell_ramp``), beside lane 6 with a gore between them, as the CAD lane lines
have it; NGSIM lane 7 is its index 0.

Geometry
--------
Checked against the CAD lane lines of the real road (:mod:`sumo_networks.cad`,
``benchmarks/check_network_geometry.py``, docs/env.md "The network against the CAD lane lines"):
the six mainline lanes agree within 0.16 m in the road-following frame the NGSIM data uses (the
real road bends about 2 degrees left from x = 240 m on; NGSIM's Local_X does not follow the bend,
so neither does the network); the ramp and the end of its acceleration lane follow the CAD.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

NETWORKS_DIR = Path(__file__).resolve().parent
I80_DIR = NETWORKS_DIR / "i80"
I80_NET = I80_DIR / "i80.net.xml"
I80_SUMOCFG = I80_DIR / "i80.sumocfg"

FT_TO_M = 0.3048
"""Metres per international foot (NGSIM's unit)."""

LANE_WIDTH_M = 3.66
MAINLINE_LANES = 6
RAMP_LANE_ID = 7
SHOULDER_LANE_ID = 9
STUDY_LENGTH_M = 503.0
"""Length of the study area along x, metres (about 1,650 ft)."""
RAMP_JOIN_X_M = 180.9
"""x where the Powell Street ramp joins the mainline, metres: the end of the CAD's lane line
between the ramp and lane 6 (``BOUNDARY 1``/``BOUNDARY 2`` of sisl/NGSIM.jl's boundaries80.txt)."""
MERGE_END_X_M = 236.5
"""x where the Powell Street acceleration lane (NGSIM lane 7) ends, metres: where the CAD's merge
taper, beyond lane 6's right line, is down to half a lane width (it is gone, < 0.3 m, by x = 308 m)."""
UPSTREAM_X_M = -150.0
DOWNSTREAM_X_M = 653.0

# Edge ids of the network, upstream to downstream.
EDGE_UP = "i80_up"          # x in [-150, 180.9], 6 lanes
EDGE_MERGE = "i80_merge"    # x in [180.9, 236.5], 7 lanes (index 0 = acceleration lane)
EDGE_MAIN = "i80_main"      # x in [236.5, 503], 6 lanes
EDGE_DOWN = "i80_down"      # x in [503, 653], 6 lanes
EDGE_RAMP = "powell_ramp"   # on-ramp beside lane 6 (x up to 180.9), joining i80_merge from the right

ROUTE_MAINLINE = (EDGE_UP, EDGE_MERGE, EDGE_MAIN, EDGE_DOWN)
ROUTE_RAMP = (EDGE_RAMP, EDGE_MERGE, EDGE_MAIN, EDGE_DOWN)


def ngsim_to_network(local_x_ft, local_y_ft):
    """Convert NGSIM ``Local_X``/``Local_Y`` (feet) to network-frame ``(x_m, y_m)``."""
    local_x_ft = np.asarray(local_x_ft, dtype=float)
    local_y_ft = np.asarray(local_y_ft, dtype=float)
    return local_y_ft * FT_TO_M, -local_x_ft * FT_TO_M


def network_to_ngsim(x_m, y_m):
    """Inverse of :func:`ngsim_to_network`: returns ``(local_x_ft, local_y_ft)``."""
    x_m = np.asarray(x_m, dtype=float)
    y_m = np.asarray(y_m, dtype=float)
    return -y_m / FT_TO_M, x_m / FT_TO_M


def lane_center_y(lane_id):
    """Lateral network coordinate (m) of the centre of NGSIM lane ``lane_id`` (1..7)."""
    return -(np.asarray(lane_id, dtype=float) - 0.5) * LANE_WIDTH_M


def lane_from_y(y_m):
    """Lane count from the left road edge holding lateral position ``y_m`` (m): NGSIM lane id
    ``k`` holds ``-k * LANE_WIDTH_M < y <= -(k - 1) * LANE_WIDTH_M``.

    A point exactly on a lane line belongs to the lane on its right (the larger id): ``y = 0``
    is lane 1, ``y = -LANE_WIDTH_M`` lane 2. Not clipped: left of the road gives 0 or less,
    right of lane 6 gives 7, 8, ... (callers map those to the ramp or shoulder lane).
    """
    return np.floor(-np.asarray(y_m, dtype=float) / LANE_WIDTH_M).astype(np.int64) + 1


def heading_to_sumo_angle(heading_rad):
    """Network heading (rad, CCW from +x) to SUMO's navigational angle (deg, 0 = north, CW)."""
    return (90.0 - np.degrees(heading_rad)) % 360.0


def sumo_angle_to_heading(angle_deg):
    """SUMO navigational angle (deg) to network heading (rad, CCW from +x, in (-pi, pi])."""
    h = np.radians(90.0 - np.asarray(angle_deg, dtype=float))
    return np.arctan2(np.sin(h), np.cos(h))


def sumo_lane_index(lane_id, x_m):
    """SUMO lane index of NGSIM lane ``lane_id`` at longitudinal position ``x_m`` (m), on the edge
    :func:`edge_at` gives: lane 7 is index 0 of ``powell_ramp`` upstream of the join and of
    ``i80_merge`` on the merge section.

    Returns -1 where the lane does not exist there (lane 7 downstream of the merge section).
    """
    lane_id = np.asarray(lane_id)
    x_m = np.asarray(x_m, dtype=float)
    on_merge = (x_m >= RAMP_JOIN_X_M) & (x_m < MERGE_END_X_M)
    idx = np.where(lane_id == RAMP_LANE_ID, 0, np.where(on_merge, 7 - lane_id, 6 - lane_id))
    valid = (lane_id >= 1) & (lane_id <= 6) | ((x_m < MERGE_END_X_M) & (lane_id == RAMP_LANE_ID))
    return np.where(valid, idx, -1)


def edge_at(x_m, lane_id=None):
    """Name of the network edge holding longitudinal position ``x_m`` (scalar, m).

    A vehicle upstream of the ramp join in NGSIM lane 7 is on the ramp.
    """
    if x_m < RAMP_JOIN_X_M:
        return EDGE_RAMP if lane_id == RAMP_LANE_ID else EDGE_UP
    if x_m < MERGE_END_X_M:
        return EDGE_MERGE
    if x_m < STUDY_LENGTH_M:
        return EDGE_MAIN
    return EDGE_DOWN
