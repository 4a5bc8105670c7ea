"""Several environments in parallel through Gymnasium's AsyncVectorEnv (one SUMO per process)."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import ngsim_gail.envs  # noqa: F401  (registers NgsimI80-v0)
from ngsim_gail.envs.env import NgsimI80Env


def _make(path):
    def make():
        # module:Id: the spawned worker imports the module that registers the id
        return gym.make("ngsim_gail.envs:NgsimI80-v0", trajectories=str(path), horizon=10, driver="expert")
    return make


def test_async_vector_env_runs_one_sumo_per_process(traffic_parquet):
    envs = gym.vector.AsyncVectorEnv([_make(traffic_parquet)] * 3, context="spawn")
    try:
        obs, info = envs.reset(seed=[1, 2, 3])
        assert obs.shape == (3, 52) and obs.dtype == np.float32
        egos = info["ego_id"]
        assert len(set(egos.tolist())) > 1  # three processes, three seeds, not one shared SUMO
        for _ in range(12):  # past the horizon: autoreset starts new episodes
            obs, reward, terminated, truncated, info = envs.step(np.zeros((3, 2), dtype=np.float32))
        assert np.all(reward == 0.0) and np.all(np.isfinite(obs))
    finally:
        envs.close()


def test_forked_workers_leave_the_parents_simulation_alone(traffic, traffic_parquet):
    """The core's sampler forks workers (SAME_STEP autoreset) while the parent may hold an env."""
    with NgsimI80Env(traffic, horizon=20, driver="expert") as parent:
        parent.reset(seed=5)
        parent.step(np.zeros(2, dtype=np.float32))
        envs = gym.vector.AsyncVectorEnv([_make(traffic_parquet)] * 2, context="fork",
                                         autoreset_mode=AutoresetMode.SAME_STEP)
        try:
            envs.reset(seed=[1, 2])
            for _ in range(10):  # the horizon: SAME_STEP resets and reports the final observation
                _, _, terminated, truncated, info = envs.step(np.zeros((2, 2), dtype=np.float32))
            assert truncated.all() and info["final_obs"].shape == (2,)
        finally:
            envs.close()
        # the parent's episode goes on where it was, with its own vehicles
        _, _, _, _, info = parent.step(np.zeros(2, dtype=np.float32))
        assert info["step"] == 2 and info["ego_x_m"] == pytest.approx(info["recorded_x_m"])
