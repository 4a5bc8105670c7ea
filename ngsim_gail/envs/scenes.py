"""Small real scenes for tests, benchmarks and demos, in the cleaned-trajectory schema.

* :func:`simulate_traffic` runs a short real SUMO simulation of the I-80 network (mainline and
  on-ramp demand, a slow downstream section that makes traffic queue like the congested NGSIM
  periods) in a **separate** ``sumo`` process, so it never disturbs the caller's libsumo, and
  returns its trajectories.
* :func:`straight_scene` builds hand-made constant-speed vehicles for feature tests.

Both end in :func:`complete_schema`, which derives the schema's remaining columns.
"""

from __future__ import annotations

import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import sumo

from ngsim_gail.base.errors import RunFailedError
import sumo_networks as net
from ngsim_gail.base.schema import CLEAN_COLUMNS, FRAME_S
from preprocessing.grouped import Groups
from preprocessing.steps import leaders_and_followers, speed_derivatives

from .fcd import read_fcd

SUMO_BINARY = Path(sumo.SUMO_HOME) / "bin" / "sumo"

_VTYPES = {  # id: (length_m, width_m, v_class, share of demand)
    "car": (4.6, 1.8, 2, 0.85),
    "suv": (5.3, 2.0, 2, 0.10),
    "truck": (11.0, 2.5, 3, 0.05),
}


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


def _demand_xml(duration_s: float, flow_vph_per_lane: float, ramp_vph: float) -> str:
    vtypes = "\n".join(
        f'  <vType id="{k}" length="{l}" width="{w}" minGap="2.0" speedDev="0.1" sigma="0.5" '
        f'lcStrategic="1" lcCooperative="1" vClass="{"truck" if c == 3 else "passenger"}"/>'
        for k, (l, w, c, _) in _VTYPES.items())
    main = " ".join(net.ROUTE_MAINLINE)
    ramp = " ".join(net.ROUTE_RAMP)
    return f"""<routes>
{vtypes}
  <vTypeDistribution id="mix" vTypes="{" ".join(_VTYPES)}" probabilities="{" ".join(str(s) for *_, s in _VTYPES.values())}"/>
  <route id="main" edges="{main}"/>
  <route id="ramp" edges="{ramp}"/>
  <flow id="m" type="mix" route="main" begin="0" end="{duration_s}" vehsPerHour="{flow_vph_per_lane * net.MAINLINE_LANES}"
        departLane="random" departSpeed="desired" departPos="base"/>
  <flow id="r" type="mix" route="ramp" begin="0" end="{duration_s}" vehsPerHour="{ramp_vph}"
        departLane="0" departSpeed="desired"/>
</routes>
"""


def simulate_traffic(duration_s: float = 20.0, warmup_s: float = 90.0, seed: int = 0,
                     flow_vph_per_lane: float = 1600.0, ramp_vph: float = 600.0,
                     queue_speed_mps: float = 7.0) -> pd.DataFrame:
    """Trajectories of ``duration_s`` seconds of real SUMO traffic on the I-80 network.

    Demand of ``flow_vph_per_lane`` per mainline lane plus ``ramp_vph`` on the Powell Street
    ramp runs for ``warmup_s`` + ``duration_s`` seconds; the downstream edge is limited to
    ``queue_speed_mps``, so a queue builds up and the study area holds well over 150 vehicles
    (as the congested NGSIM periods do). Only the last ``duration_s`` seconds are returned,
    with frames starting at 0 and vehicle ids 1..N.
    """
    total = warmup_s + duration_s
    with tempfile.TemporaryDirectory(prefix="ngsim-scene-") as tmp:
        tmp = Path(tmp)
        (tmp / "demand.rou.xml").write_text(_demand_xml(total, flow_vph_per_lane, ramp_vph))
        lanes = " ".join(f"{net.EDGE_DOWN}_{i}" for i in range(net.MAINLINE_LANES))
        (tmp / "slow.add.xml").write_text(
            f'<additional><variableSpeedSign id="queue" lanes="{lanes}">'
            f'<step time="0" speed="{queue_speed_mps}"/></variableSpeedSign></additional>')
        fcd = tmp / "fcd.parquet"
        cmd = [str(SUMO_BINARY), "-n", str(net.I80_NET), "-r", str(tmp / "demand.rou.xml"),
               "-a", str(tmp / "slow.add.xml"), "--step-length", str(FRAME_S), "--end", str(total),
               "--begin", "0", "--seed", str(seed), "--time-to-teleport", "-1",
               "--collision.action", "warn", "--no-step-log", "true", "--no-warnings", "true",
               "--lateral-resolution", "0.8",
               "--fcd-output", str(fcd), "--device.fcd.begin", str(warmup_s)]
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode != 0:
            raise RunFailedError(f"SUMO failed ({' '.join(cmd)}):\n{res.stderr[-2000:]}")
        fcd_frame = read_fcd(fcd)
    fcd_frame = fcd_frame[fcd_frame["time_s"] >= warmup_s - 1e-9]
    frame_no = np.round((fcd_frame["time_s"].to_numpy() - warmup_s) / FRAME_S).astype(np.int64)
    ids = pd.factorize(fcd_frame["vehicle_id"], sort=True)[0] + 1
    sizes = pd.DataFrame.from_dict(_VTYPES, orient="index", columns=["length_m", "width_m", "v_class", "share"])
    sizes = sizes.reindex(fcd_frame["vehicle_type"].to_numpy())
    df = pd.DataFrame({
        "vehicle_id": ids, "frame": frame_no,
        "x_m": fcd_frame["x_m"].to_numpy(), "y_m": fcd_frame["y_m"].to_numpy(),
        "heading_rad": fcd_frame["heading_rad"].to_numpy(), "speed_mps": fcd_frame["speed_mps"].to_numpy(),
        "length_m": sizes["length_m"].to_numpy(), "width_m": sizes["width_m"].to_numpy(),
        "v_class": sizes["v_class"].to_numpy(),
    })
    return complete_schema(df)

