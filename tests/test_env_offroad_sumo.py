"""SUMO is only ever given positions it can hold.

libsumo 1.28 crashes (a segmentation fault in ``simulationStep``) when FCD output is on and a
vehicle was moved with ``moveToXY(keepRoute=2)`` to a point beside the road. The real scene
``tests/data/crash-scene-ego242.parquet`` holds such a vehicle (254, on the right shoulder), and a
policy can steer the ego off the road. Each episode runs in a subprocess here, so that a
regression shows as a failed test and not as a crashed test run.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np

from ngsim_gail.envs.fcd import read_fcd
from ngsim_gail.envs.lanes import EDGE_MARGIN_M, SUMO_OFFROAD_TOLERANCE_M, lane_map

REPO = Path(__file__).resolve().parents[1]
CRASH_SCENE = REPO / "tests" / "data" / "crash-scene-ego242.parquet"


def _run_episode(tmp_path: Path, trajectories: Path, ego_id: int, driver: str, turn_rate: float) -> Path:
    fcd = tmp_path / "fcd.xml"
    script = textwrap.dedent(f"""
        import numpy as np
        from ngsim_gail.envs import NgsimI80Env
        env = NgsimI80Env({str(trajectories)!r}, ego_id={ego_id}, driver={driver!r}, horizon=100,
                          terminate_on_flags=False, fcd_output={str(fcd)!r})
        env.reset(seed=0)
        offroad = 0
        for k in range(100):
            obs, _, terminated, truncated, info = env.step(np.array([0.0, {turn_rate}], np.float32))
            offroad += bool(info["offroad"])
            if terminated or truncated:
                break
        env.close()
        print("steps", k + 1, "offroad", offroad)
    """)
    res = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300,
                         env={**os.environ, "PYTHONPATH": str(REPO)})
    assert res.returncode == 0, f"exit {res.returncode}: {res.stderr[-2000:]}"
    assert "steps 100" in res.stdout, res.stdout
    return fcd


def test_the_shared_crash_scene_runs_with_fcd_output(tmp_path):
    fcd = read_fcd(_run_episode(tmp_path, CRASH_SCENE, 242, "expert", 0.0))
    shoulder = fcd[fcd["vehicle_id"] == "254"]
    assert len(shoulder) > 0  # the shoulder vehicle is in SUMO, moved onto the rightmost lane
    assert lane_map().distance_outside(shoulder["x_m"], shoulder["y_m"]).max() <= SUMO_OFFROAD_TOLERANCE_M + 0.4


def test_a_policy_steering_off_the_road_with_fcd_output_does_not_crash_sumo(tmp_path, traffic_parquet, traffic):
    first = traffic.sort_values("frame").groupby("vehicle_id").head(1)
    ego = int(first[(first["lane"] == 6) & (first["x_m"] > 100) & (first["x_m"] < 300)]["vehicle_id"].iloc[0])
    _run_episode(tmp_path, traffic_parquet, ego, "policy", -0.3)  # hard right: off the road in ~2 s


def test_onto_road_moves_only_points_beside_the_road():
    lanes = lane_map()
    x = np.array([400.0, 400.0, 400.0, 100.0, 700.0])
    y = np.array([-10.0, -22.2, -23.8, 3.0, -10.0])  # in lane, just outside, shoulder, left of the road, beyond the end
    sx, sy = lanes.onto_road(x, y)
    assert np.array_equal(sx, x)
    assert sy[0] == y[0] and sy[1] == y[1] and sy[4] == y[4]
    assert np.isclose(sy[2], -6 * 3.66 + EDGE_MARGIN_M) and np.isclose(sy[3], -EDGE_MARGIN_M)
    assert lanes.distance_outside(sx[:4], sy[:4]).max() <= SUMO_OFFROAD_TOLERANCE_M
    assert lanes.onto_road(400.0, -23.8) == (400.0, float(sy[2]))
