"""SUMO routes from cleaned trajectories: one ``<vehicle>`` per trajectory, one ``<vType>`` per
class and size, and a check that ``sumo`` loads them on the I-80 network.

Each vehicle departs when its trajectory starts, on the edge, lane (SUMO index, counted from the
right), position along the edge and speed where it was first seen, and its route runs from that
edge to the end of the network.
"""

from __future__ import annotations

import os
import re
import subprocess
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd

import sumo_networks as net
from ngsim_gail.base.outputs import write_text

SUMO_VCLASS = {1: "motorcycle", 2: "passenger", 3: "truck"}
GUI_SHAPE = {1: "motorcycle", 2: "passenger", 3: "truck"}
EDGE_START_X = {net.EDGE_UP: net.UPSTREAM_X_M, net.EDGE_MERGE: net.RAMP_JOIN_X_M, net.EDGE_MAIN: net.MERGE_END_X_M,
                net.EDGE_DOWN: net.STUDY_LENGTH_M}
ROUTES_FROM = {net.EDGE_RAMP: net.ROUTE_RAMP, **{e: net.ROUTE_MAINLINE[i:] for i, e in enumerate(net.ROUTE_MAINLINE)}}
SPEED_FACTOR = 1.5
"""vType speedFactor: NGSIM drivers exceed the 29 m/s limit, and SUMO refuses a departSpeed above
speedFactor x the lane's limit."""


@lru_cache(maxsize=1)
def _network():
    import sumolib
    return sumolib.net.readNet(str(net.I80_NET))


@lru_cache(maxsize=1)
def _lane_lengths() -> dict[str, float]:
    return {e.getID(): e.getLanes()[0].getLength() for e in _network().getEdges()}


@lru_cache(maxsize=1)
def _ramp_x_to_pos() -> tuple[np.ndarray, np.ndarray]:
    """The ramp lane's shape as (x, distance along the lane) pairs: its x grows monotonically."""
    shape = np.asarray(_network().getEdge(net.EDGE_RAMP).getLanes()[0].getShape(), dtype=float)
    steps = np.hypot(*np.diff(shape, axis=0).T)
    return shape[:, 0], np.concatenate([[0.0], np.cumsum(steps)])


def ramp_position(x_m) -> np.ndarray:
    """Position along the ramp lane (m from its start) of points at longitudinal ``x_m`` (m);
    beyond its ends, extended along x."""
    xs, pos = _ramp_x_to_pos()
    x_m = np.asarray(x_m, dtype=float)
    return np.interp(x_m, xs, pos) + np.minimum(x_m - xs[0], 0.0) + np.maximum(x_m - xs[-1], 0.0)


def departures(cleaned: pd.DataFrame) -> pd.DataFrame:
    """First row of each trajectory, with the SUMO edge, lane index and position it departs at."""
    first = cleaned.sort_values(["vehicle_id", "frame"]).drop_duplicates("vehicle_id")
    x = first["x_m"].to_numpy()
    lane = first["lane"].to_numpy().astype(np.int64)
    upstream = x < net.RAMP_JOIN_X_M
    edge = np.select(
        [upstream & (lane == net.RAMP_LANE_ID), upstream, x < net.MERGE_END_X_M, x < net.STUDY_LENGTH_M],
        [net.EDGE_RAMP, net.EDGE_UP, net.EDGE_MERGE, net.EDGE_MAIN], net.EDGE_DOWN)
    shoulder = lane == net.SHOULDER_LANE_ID  # no shoulder lane in the network: the rightmost lane
    idx = np.where(shoulder, 0, net.sumo_lane_index(np.where(shoulder, net.MAINLINE_LANES, lane), x))
    idx = np.where((edge == net.EDGE_RAMP) | (idx < 0), 0, idx)
    lengths = _lane_lengths()
    edge_len = np.array([lengths[e] for e in edge])
    start = np.array([EDGE_START_X.get(e, 0.0) for e in edge])
    # the ramp is curved: its position comes from its lane's shape
    pos = np.where(edge == net.EDGE_RAMP, ramp_position(x), x - start)
    pos = np.clip(pos, 0.1, edge_len - 0.1)
    return pd.DataFrame({
        "vehicle_id": first["vehicle_id"].to_numpy(), "depart_s": first["time_s"].to_numpy(),
        "edge": edge, "lane_index": idx, "pos_m": pos, "speed_mps": first["speed_mps"].to_numpy(),
        "v_class": first["v_class"].to_numpy(), "length_m": first["length_m"].to_numpy(),
        "width_m": first["width_m"].to_numpy(),
    }).sort_values(["depart_s", "vehicle_id"], kind="stable", ignore_index=True)


def routes_xml(cleaned: pd.DataFrame) -> str:
    """The ``.rou.xml`` text for a cleaned period."""
    dep = departures(cleaned)
    length = np.maximum(np.round(dep["length_m"].to_numpy(), 1), 0.5)
    width = np.maximum(np.round(dep["width_m"].to_numpy(), 1), 0.3)
    cls = dep["v_class"].to_numpy().astype(int)
    names = np.array([SUMO_VCLASS[c] for c in (1, 2, 3)])[cls - 1]
    type_ids = np.char.add(np.char.add(names, np.char.mod("_%.1f", length)), np.char.mod("x%.1f", width))
    types = sorted(set(zip(type_ids.tolist(), cls.tolist(), length.tolist(), width.tolist())))
    out = ['<?xml version="1.0" encoding="UTF-8"?>',
           "<!-- Written by ngsim-preprocess from cleaned NGSIM trajectories: one vehicle per trajectory. -->",
           "<routes>"]
    out += [f'    <vType id="{t}" vClass="{SUMO_VCLASS[c]}" guiShape="{GUI_SHAPE[c]}" length="{ln:.1f}" '
            f'width="{wd:.1f}" speedFactor="{SPEED_FACTOR}"/>' for t, c, ln, wd in types]
    used = sorted(set(dep["edge"]), key=lambda e: list(ROUTES_FROM).index(e))
    out += [f'    <route id="from_{e}" edges="{" ".join(ROUTES_FROM[e])}"/>' for e in used]
    fields = [("id", dep["vehicle_id"].astype(str).to_numpy().astype(str)), ("type", type_ids),
              ("route", np.char.add("from_", dep["edge"].to_numpy().astype(str))),
              ("depart", np.char.mod("%.1f", dep["depart_s"].to_numpy())),
              ("departLane", dep["lane_index"].to_numpy().astype(str)),
              ("departPos", np.char.mod("%.2f", dep["pos_m"].to_numpy())),
              ("departSpeed", np.char.mod("%.2f", np.maximum(dep["speed_mps"].to_numpy(), 0.0)))]
    line = np.full(len(dep), "    <vehicle", dtype=object)
    for name, values in fields:  # ids are integers: nothing to escape
        line = line + f' {name}="' + values.astype(object) + '"'
    out += (line + "/>").tolist()
    out.append("</routes>")
    return "\n".join(out) + "\n"


def write_routes(cleaned: pd.DataFrame, path: Path) -> Path:
    write_text(Path(path), routes_xml(cleaned))
    return Path(path)


def sumo_binary() -> Path:
    import sumo
    return Path(sumo.SUMO_HOME) / "bin" / "sumo"


ROUTE_WARNING = re.compile(r"route|depart|edge|lane|vType|type|vehicle '.*' (has|is)|no connection|invalid",
                           re.IGNORECASE)
DYNAMICS_WARNING = re.compile(r"collision|emergency braking|teleport|braking", re.IGNORECASE)


def check_routes(route_path: Path, end_s: float | None = None, timeout_s: float = 300.0) -> list[str]:
    """Load ``route_path`` on the I-80 network in the real ``sumo`` binary and run it to ``end_s``
    (default: just past the last departure). Returns SUMO's error lines and route warnings (an
    empty list when the routes are clean); warnings about driving (collisions, emergency
    braking) are not route problems and are left out."""
    if end_s is None:
        departs = [float(m) for m in re.findall(r'depart="([0-9.]+)"', Path(route_path).read_text())]
        end_s = (max(departs) if departs else 0.0) + 1.0
    cmd = [str(sumo_binary()), "-n", str(net.I80_NET), "-r", str(route_path), "--end", f"{end_s:.1f}",
           "--step-length", "0.1", "--no-step-log", "true", "--time-to-teleport", "-1",
           "--collision.action", "warn", "--duration-log.disable", "true", "--xml-validation", "always"]
    import sumo
    env = {**os.environ, "SUMO_HOME": sumo.SUMO_HOME}  # so sumo validates the file against its XSD
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, env=env)
    lines = [ln for ln in (res.stderr + res.stdout).splitlines() if ln.strip()]
    problems = [ln for ln in lines if ln.startswith("Error")
                or (ln.startswith("Warning") and ROUTE_WARNING.search(ln) and not DYNAMICS_WARNING.search(ln))]
    if res.returncode != 0 and not problems:
        problems.append(f"sumo exited with {res.returncode}: {' '.join(lines[-3:])}")
    return problems
