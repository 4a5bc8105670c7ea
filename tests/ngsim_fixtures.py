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
