"""The SUMO I-80 driving environments: libsumo replay of cleaned NGSIM trajectories around an
ego vehicle (``NgsimI80-v0``, Gymnasium) or many driven vehicles (``NgsimI80Parallel-v0``,
PettingZoo), Table 4.1 lidar features and FCD export.

Importing the package registers ``NgsimI80-v0`` with Gymnasium and ``NgsimI80Parallel-v0`` with the
core (:func:`~ngsim_gail.core.rollout.register_parallel_env`)::

    import gymnasium as gym
    import ngsim_gail.envs
    env = gym.make("NgsimI80-v0", trajectories="trajectories-0400-0415.parquet")
"""

from gymnasium.envs.registration import register, registry

from ngsim_gail.core.rollout import register_parallel_env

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
# the core's trainer reaches the multi-agent env by its id, as it does Gymnasium's
register_parallel_env(PARALLEL_ENV_ID, "ngsim_gail.envs.parallel:NgsimI80ParallelEnv", single_agent_id=ENV_ID)

__all__ = ["AGENT_TYPE", "BACKGROUNDS", "DRIVERS", "ENV_ID", "PARALLEL_ENV_ID", "NgsimI80ParallelEnv",
           "FEATURE_INDEX", "FEATURE_NAMES", "Background", "Driver",
           "ExpertDriver", "NgsimI80Env", "PolicyDriver", "ReactiveBackground", "ReplayBackground",
           "SceneError", "SimulationError", "SumoDriver", "SumoStartError", "Trajectories", "feature_index",
           "feature_names", "read_fcd"]
