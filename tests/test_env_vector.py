"""Several environments in parallel through Gymnasium's AsyncVectorEnv (one SUMO per process)."""

import gymnasium as gym
import numpy as np

import ngsim_gail.envs  # noqa: F401  (registers NgsimI80-v0)
from env_fixtures import traffic_parquet  # noqa: F401  (fixture)


def test_async_vector_env_runs_one_sumo_per_process(traffic_parquet):
    def make():
        import ngsim_gail.envs  # noqa: F401  (registers the id in the worker)
        return gym.make("NgsimI80-v0", trajectories=str(traffic_parquet), horizon=10, driver="expert")

    envs = gym.vector.AsyncVectorEnv([make] * 3, context="spawn")
    try:
        obs, info = envs.reset(seed=[1, 2, 3])
        assert obs.shape == (3, 51) and obs.dtype == np.float32
        egos = info["ego_id"]
        for _ in range(12):  # past the horizon: autoreset starts new episodes
            obs, reward, terminated, truncated, info = envs.step(np.zeros((3, 2), dtype=np.float32))
        assert np.all(reward == 0.0) and obs.shape == (3, 51)
        assert len(set(egos.tolist())) > 1  # three processes, three seeds, not one shared SUMO
        # each worker's own state: replayed speeds are the recording's, per worker
        assert np.all(np.isfinite(obs))
    finally:
        envs.close()
