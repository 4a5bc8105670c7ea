"""Small real scenes for tests, benchmarks and demos, in the cleaned-trajectory schema.

* :func:`simulate_traffic` runs a short real SUMO simulation of the I-80 network (mainline and
  on-ramp demand, a slow downstream section that makes traffic queue like the congested NGSIM
  periods) with the synthetic-data generator of :mod:`preprocessing.synth` (in a child process
  when this one already runs libsumo, so it never disturbs the caller's simulation) and returns
  its trajectories.
* :func:`straight_scene` builds hand-made constant-speed vehicles for feature tests.

Both end in :func:`complete_schema`, which derives the schema's remaining columns.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

import sumo_networks as net
from ngsim_gail.base.schema import CLEAN_COLUMNS, FRAME_S
from preprocessing.grouped import Groups
from preprocessing.steps import leaders_and_followers, speed_derivatives
from preprocessing.synth import SynthConfig, simulate


def complete_schema(frame: pd.DataFrame, period: str = "synthetic") -> pd.DataFrame:
    """Derive the cleaned schema's remaining columns from ``vehicle_id, frame, x_m, y_m,
    heading_rad, speed_mps, length_m, width_m, v_class`` and return it in schema order."""
    df = frame.sort_values(["vehicle_id", "frame"]).reset_index(drop=True).copy()
    df["source_id"] = df["vehicle_id"]
    df["time_s"] = df["frame"] * FRAME_S
    df["global_time_ms"] = 1113433200000 + df["frame"] * 100  # 13 April 2005, 16:00 PDT
    derived = speed_derivatives(df["speed_mps"].to_numpy(), df["heading_rad"].to_numpy(),
                                df["time_s"].to_numpy(), Groups.from_ids(df["vehicle_id"].to_numpy()))
    df = df.assign(**derived)
    df["lane"] = np.clip(net.lane_from_y(df["y_m"].to_numpy()), 1, net.RAMP_LANE_ID).astype("int8")
    df["leader_id"], df["follower_id"], _ = leaders_and_followers(
        df["frame"].to_numpy(), df["lane"].to_numpy(), df["x_m"].to_numpy(), df["vehicle_id"].to_numpy())
    df["period"] = period
    df["n_frames"] = df.groupby("vehicle_id")["frame"].transform("size")
    return df[list(CLEAN_COLUMNS)].astype(CLEAN_COLUMNS)


def straight_scene(vehicles: list[dict], n_frames: int, first_frame: int = 0) -> pd.DataFrame:
    """Hand-built scene: each vehicle drives at constant speed and heading.

    Each dict holds ``id``, ``x_m``, ``y_m`` (front bumper at ``first_frame``) and optionally
    ``speed_mps`` (default 10), ``heading_rad`` (0), ``length_m`` (4.6), ``width_m`` (1.8),
    ``first`` / ``frames`` (frame offset and count; defaults 0 and ``n_frames``).
    """
    parts = []
    for v in vehicles:
        k0, n = v.get("first", 0), v.get("frames", n_frames)
        t = np.arange(k0, k0 + n) * FRAME_S
        speed, heading = float(v.get("speed_mps", 10.0)), float(v.get("heading_rad", 0.0))
        parts.append(pd.DataFrame({
            "vehicle_id": v["id"], "frame": first_frame + np.arange(k0, k0 + n),
            "x_m": v["x_m"] + speed * np.cos(heading) * t,
            "y_m": v["y_m"] + speed * np.sin(heading) * t,
            "heading_rad": heading, "speed_mps": speed,
            "length_m": v.get("length_m", 4.6), "width_m": v.get("width_m", 1.8), "v_class": 2,
        }))
    return complete_schema(pd.concat(parts, ignore_index=True), period="hand-built")


def simulate_traffic(duration_s: float = 20.0, warmup_s: float = 90.0, seed: int = 0,
                     flow_vph_per_lane: float = 1600.0, ramp_vph: float = 600.0,
                     queue_speed_mps: float = 7.0) -> pd.DataFrame:
    """Trajectories of ``duration_s`` seconds of real SUMO traffic on the whole I-80 network.

    The synthetic-data generator's simulation (:func:`preprocessing.synth.simulate`, with its
    vehicle types) runs demand of ``flow_vph_per_lane`` per mainline lane plus ``ramp_vph`` on the
    Powell Street ramp for ``warmup_s`` + ``duration_s`` seconds; the downstream edge is limited
    to ``queue_speed_mps`` from the start, so a queue builds up in the study area (as in the
    congested NGSIM periods). Only the last ``duration_s`` seconds are returned, with frames
    starting at 0 and vehicle ids 1..N in order of first appearance.
    """
    cfg = SynthConfig(duration_s=duration_s, warmup_s=warmup_s, seed=seed, first_frame=0,
                      mainline_veh_per_h=flow_vph_per_lane * net.MAINLINE_LANES, ramp_veh_per_h=ramp_vph,
                      bottleneck_speed_mps=queue_speed_mps, bottleneck_from_s=0.0,
                      record_x_m=(net.UPSTREAM_X_M, net.DOWNSTREAM_X_M))
    truth = simulate(cfg, progress=False)
    df = truth.rename(columns={"true_id": "vehicle_id"})[
        ["vehicle_id", "frame", "x_m", "y_m", "heading_rad", "speed_mps", "length_m", "width_m", "v_class"]]
    return complete_schema(df)
