"""The SUMO I-80 driving environment: libsumo replay of cleaned NGSIM trajectories around an
ego vehicle, Table 4.1 lidar features and FCD export.

Importing the package registers ``NgsimI80-v0``::

    import gymnasium as gym
    import ngsim_gail.envs
    env = gym.make("NgsimI80-v0", trajectories="trajectories-0400-0415.parquet")
"""

from gymnasium.envs.registration import register, registry

from .backgrounds import BACKGROUNDS, Background, ReactiveBackground, ReplayBackground
from .drivers import DRIVERS, Driver, ExpertDriver, PolicyDriver, SumoDriver
from .env import NgsimI80Env
from .fcd import read_fcd
from .features import FEATURE_INDEX, FEATURE_NAMES, feature_index, feature_names
from .parallel import AGENT_TYPE, NgsimI80ParallelEnv
from .replay import SimulationError
from .scene import SceneError, Trajectories
from .sumo import SumoStartError

ENV_ID = "NgsimI80-v0"
PARALLEL_ENV_ID = "NgsimI80Parallel-v0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="ngsim_gail.envs.env:NgsimI80Env",
             max_episode_steps=None, disable_env_checker=False)

__all__ = ["AGENT_TYPE", "BACKGROUNDS", "DRIVERS", "ENV_ID", "PARALLEL_ENV_ID", "NgsimI80ParallelEnv",
           "FEATURE_INDEX", "FEATURE_NAMES", "Background", "Driver",
           "ExpertDriver", "NgsimI80Env", "PolicyDriver", "ReactiveBackground", "ReplayBackground",
           "SceneError", "SimulationError", "SumoDriver", "SumoStartError", "Trajectories", "feature_index",
           "feature_names", "read_fcd"]
