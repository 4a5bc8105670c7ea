"""Shared real scenes for the NGSIM-study tests: a short SUMO simulation of I-80 traffic in the
cleaned schema (simulated once per process, in a separate ``sumo`` process)."""

from __future__ import annotations

from functools import lru_cache

import pytest

from ngsim_gail.envs.scenes import simulate_traffic


@lru_cache(maxsize=1)
def _traffic():
    return simulate_traffic(duration_s=13.0, warmup_s=70.0, seed=3)


@pytest.fixture(scope="session")
def study_parquet(tmp_path_factory):
    """About 13 s of congested SUMO traffic on I-80 as a cleaned-trajectory Parquet file."""
    path = tmp_path_factory.mktemp("study") / "trajectories-synthetic.parquet"
    _traffic().to_parquet(path)
    return path


def overtaking_scene(n_frames: int = 151):
    """Hand-built real scene: vehicle 1 (15 m/s, lane 3) closes on vehicle 2 (8 m/s, 55 m ahead
    in lane 3), moves smoothly into lane 2 between t=3 and 5 s and passes it at about t=8.6 s."""
    import numpy as np
    import pandas as pd

    from ngsim_gail.envs.scenes import complete_schema

    t = np.arange(n_frames) * 0.1
    lane_y = {k: -(k - 0.5) * 3.66 for k in (2, 3)}
    s = np.clip((t - 3.0) / 2.0, 0.0, 1.0)
    y1 = lane_y[3] + (lane_y[2] - lane_y[3]) * (3 * s**2 - 2 * s**3)  # smooth step
    x1 = 100.0 + 15.0 * t
    heading1 = np.arctan2(np.gradient(y1, t), np.gradient(x1, t))
    parts = [
        pd.DataFrame({"vehicle_id": 1, "frame": np.arange(n_frames), "x_m": x1, "y_m": y1,
                      "heading_rad": heading1, "speed_mps": np.hypot(np.gradient(x1, t), np.gradient(y1, t))}),
        pd.DataFrame({"vehicle_id": 2, "frame": np.arange(n_frames), "x_m": 160.0 + 8.0 * t, "y_m": lane_y[3],
                      "heading_rad": 0.0, "speed_mps": 8.0}),
    ]
    df = pd.concat(parts, ignore_index=True).assign(length_m=4.6, width_m=1.8, v_class=2)
    return complete_schema(df, period="hand-built")


@pytest.fixture(scope="session")
def overtaking_parquet(tmp_path_factory):
    path = tmp_path_factory.mktemp("overtake") / "overtake.parquet"
    overtaking_scene().to_parquet(path)
    return path
