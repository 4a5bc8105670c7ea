"""Shared scenes for the environment tests (import the fixtures into a test module).

All scenes are real: :func:`traffic` is a short SUMO simulation of the I-80 network, the
hand-built scenes are constant-speed vehicles in the cleaned schema.
"""

from __future__ import annotations

from functools import lru_cache

import pytest

from ngsim_gail.envs.scenes import simulate_traffic, straight_scene

LANE = {k: -(k - 0.5) * 3.66 for k in range(1, 8)}
"""Centre y (m) of NGSIM lane k."""


@lru_cache(maxsize=1)
def _traffic():
    return simulate_traffic(duration_s=12.0, warmup_s=70.0, seed=1)


@pytest.fixture(scope="session")
def traffic():
    """About 12 s of congested SUMO traffic on I-80 (well over 100 vehicles at once); simulated
    once per process, copied per test module."""
    return _traffic().copy()


@pytest.fixture(scope="session")
def traffic_parquet(tmp_path_factory):
    """:func:`traffic` as a Parquet file."""
    path = tmp_path_factory.mktemp("traffic") / "trajectories-synthetic.parquet"
    _traffic().to_parquet(path)
    return path


def three_car_scene(n_frames: int = 60, leader_speed_mps: float = 12.0, leader_gap_x_m: float = 30.0):
    """Ego 1 in lane 3 at x=100 m, 10 m/s; vehicle 2 ahead in the same lane; vehicle 3 beside
    the ego in lane 2; all 4.6 x 1.8 m, heading 0."""
    return straight_scene([
        {"id": 1, "x_m": 100.0, "y_m": LANE[3], "speed_mps": 10.0},
        {"id": 2, "x_m": 100.0 + leader_gap_x_m, "y_m": LANE[3], "speed_mps": leader_speed_mps},
        {"id": 3, "x_m": 100.0, "y_m": LANE[2], "speed_mps": 10.0},
    ], n_frames)
