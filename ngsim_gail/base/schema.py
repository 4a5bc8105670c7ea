"""The cleaned-trajectory schema: the contract between preprocessing and the simulation.

Cleaned trajectories are written as one Parquet file per NGSIM period
(``trajectories-<period>.parquet``), one row per (vehicle, frame), sorted by
``(vehicle_id, frame)``. Positions are in the network frame of ``sumo_networks`` (SUMO's own
Cartesian frame of ``i80.net.xml``; see :mod:`sumo_networks` for the transform from NGSIM feet).

==================  =========  =====  ==========================================================
column              dtype      unit   meaning
==================  =========  =====  ==========================================================
vehicle_id          int64      -      unique trajectory id after splitting reused NGSIM ids
source_id           int64      -      the NGSIM Vehicle_ID the trajectory came from
frame               int64      0.1 s  NGSIM Frame_ID
time_s              float64    s      seconds since the period's first frame (frame * 0.1 offset)
global_time_ms      int64      ms     NGSIM Global_Time (Unix epoch, ms)
x_m                 float64    m      longitudinal position of the front-bumper centre
y_m                 float64    m      lateral position of the front-bumper centre (0 = left
                                      road edge, negative to the right)
speed_mps           float64    m/s    speed along the path, >= 0
accel_mps2          float64    m/s^2  longitudinal acceleration (d speed / dt)
jerk_mps3           float64    m/s^3  d accel / dt
heading_rad         float64    rad    heading, counter-clockwise from +x
yaw_rate_radps      float64    rad/s  d heading / dt
lane                int8       -      NGSIM lane id (1 = leftmost/HOV .. 6, 7 = on-ramp,
                                      9 = right shoulder), re-derived from y_m with hysteresis
length_m            float64    m      one length per vehicle
width_m             float64    m      one width per vehicle
v_class             int8       -      1 motorcycle, 2 auto, 3 truck
leader_id           int64      -      vehicle_id of the vehicle ahead in the same lane, 0 = none
follower_id         int64      -      vehicle_id of the vehicle behind in the same lane, 0 = none
period              string     -      NGSIM period, e.g. "0400-0415"
n_frames            int64      -      frames (rows) of this trajectory: every real vehicle is
                                      kept, and those shorter than an episode (fewer than
                                      horizon + 1 frames) are background traffic only
==================  =========  =====  ==========================================================
"""

from __future__ import annotations

FRAME_S = 0.1
"""Duration of one NGSIM frame, seconds."""

CLEAN_COLUMNS: dict[str, str] = {
    "vehicle_id": "int64",
    "source_id": "int64",
    "frame": "int64",
    "time_s": "float64",
    "global_time_ms": "int64",
    "x_m": "float64",
    "y_m": "float64",
    "speed_mps": "float64",
    "accel_mps2": "float64",
    "jerk_mps3": "float64",
    "heading_rad": "float64",
    "yaw_rate_radps": "float64",
    "lane": "int8",
    "length_m": "float64",
    "width_m": "float64",
    "v_class": "int8",
    "leader_id": "int64",
    "follower_id": "int64",
    "period": "string",
    "n_frames": "int64",
}
"""Column name -> pandas dtype of a cleaned-trajectory frame, in file order."""

# The 18 columns of the raw NGSIM TXT / official CSV layout, in order (feet, ft/s, ft/s^2, ms).
RAW_COLUMNS: tuple[str, ...] = (
    "Vehicle_ID", "Frame_ID", "Total_Frames", "Global_Time", "Local_X", "Local_Y",
    "Global_X", "Global_Y", "v_Length", "v_Width", "v_Class", "v_Vel", "v_Acc",
    "Lane_ID", "Preceding", "Following", "Space_Headway", "Time_Headway",
)


def missing_clean_columns(columns) -> list[str]:
    """Names of :data:`CLEAN_COLUMNS` absent from ``columns`` (empty when complete)."""
    present = set(columns)
    return [c for c in CLEAN_COLUMNS if c not in present]
