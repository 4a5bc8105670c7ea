"""Reading SUMO's floating-car-data (FCD) output into a pandas frame.

SUMO picks the FCD format from the file extension: XML (default), CSV (``;``-separated,
``timestep_time;vehicle_id;vehicle_x;...``) or Parquet (same column names). :func:`read_fcd`
returns the same frame for all three.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import sumolib

import sumo_networks as net
from ngsim_gail.base.errors import InputError

FCD_COLUMNS = {
    "time": "time_s", "id": "vehicle_id", "x": "x_m", "y": "y_m", "angle": "angle_deg",
    "type": "vehicle_type", "speed": "speed_mps", "acceleration": "accel_mps2", "lane": "lane_id",
}
"""SUMO FCD attribute -> column of :func:`read_fcd`'s frame."""


def fcd_format(path: str | Path) -> str:
    """``"xml"``, ``"csv"`` or ``"parquet"``: the format SUMO writes for ``path``."""
    suffix = Path(path).suffix.lower()
    return {".csv": "csv", ".parquet": "parquet"}.get(suffix, "xml")


def read_fcd(path: str | Path) -> pd.DataFrame:
    """SUMO FCD output (any format) as one row per (time, vehicle), sorted by time then id.

    Columns: ``time_s``, ``vehicle_id`` (str), ``x_m``, ``y_m`` (front-bumper centre, network
    frame), ``angle_deg`` (SUMO navigational), ``heading_rad`` (CCW from +x), ``speed_mps``,
    ``lane_id`` (SUMO lane), ``vehicle_type`` (the type the vehicle was added with: ``agent`` for
    the multi-agent env's agents; SUMO's suffix ``@ID`` of a vehicle's own copy of its type is
    dropped) and, when SUMO wrote it, ``accel_mps2``.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "an FCD file", got="no such file")
    kind = fcd_format(path)
    if kind == "xml":
        # parse_fast_nested matches attributes in SUMO's order of writing them
        wanted = ["id", "x", "y", "angle", "type", "speed", "pos", "lane", "slope", "acceleration"]
        rows = [(float(ts.time), v.id, v.x, v.y, v.angle, v.type, v.speed, v.pos, v.lane, v.slope,
                 v.acceleration)
                for ts, v in sumolib.xml.parse_fast_nested(str(path), "timestep", ["time"], "vehicle",
                                                           wanted, optional=True)]
        frame = pd.DataFrame(rows, columns=["time"] + wanted)
    else:
        frame = pd.read_csv(path, sep=";") if kind == "csv" else pd.read_parquet(path)
        frame = frame.rename(columns=lambda c: c.split("_", 1)[1] if "_" in c else c)
        frame = frame.dropna(subset=["id"])  # rows of empty time steps
    frame = frame[[c for c in FCD_COLUMNS if c in frame.columns]].rename(columns=FCD_COLUMNS)
    for col in ("time_s", "x_m", "y_m", "angle_deg", "speed_mps", "accel_mps2"):
        if col in frame.columns:
            frame[col] = pd.to_numeric(frame[col])
    if "accel_mps2" in frame.columns and frame["accel_mps2"].isna().all():
        frame = frame.drop(columns="accel_mps2")
    frame["vehicle_id"] = frame["vehicle_id"].astype(str)
    if "vehicle_type" in frame.columns:  # a vehicle resized by the env runs on SUMO's own copy "TYPE@ID"
        frame["vehicle_type"] = frame["vehicle_type"].astype(str).str.split("@").str[0]
    frame["heading_rad"] = net.sumo_angle_to_heading(frame["angle_deg"].to_numpy(float))
    frame = frame.sort_values(["time_s", "vehicle_id"], kind="stable").reset_index(drop=True)
    frame["time_s"] = np.round(frame["time_s"], 3)
    return frame
