"""One episode of the env (single ego or many agents) driven by a function ``obs -> action``, summarised."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .env import NgsimI80Env
from .parallel import NgsimI80ParallelEnv

Driver = Callable[[np.ndarray], np.ndarray]
"""Maps an observation to an action (accel_mps2, turn_rate_radps); any callable can drive. A driver
with memory (a recurrent policy's :class:`~ngsim_gail.core.policies.Actor`) also has ``reset()``,
called at each episode's start, and takes ``keys``: the agents whose observations a batch holds."""


def has_memory(driver: Driver | None) -> bool:
    """Whether ``driver`` is a driver with memory (it has ``reset()``; see :data:`Driver`)."""
    return callable(getattr(driver, "reset", None))


def start_episode(driver: Driver | None) -> None:
    """Call ``driver.reset()`` where the driver has one (a driver with memory starts an episode)."""
    if has_memory(driver):
        driver.reset()


def warm_up(driver: Driver | None, observations: np.ndarray | None) -> None:
    """Give a driver with memory the observations of an env's warm-up (``info["warm_up_obs"]`` of
    its reset, in time order), as if it had driven them; their actions are discarded. A driver
    without memory, or no warm-up, gets nothing. Call it after :func:`start_episode`."""
    if observations is None or not has_memory(driver):
        return
    for obs in observations:
        driver(obs)


def _act(driver: Driver, obs: np.ndarray, keys: list[str]) -> np.ndarray:
    return driver(obs, keys=keys) if has_memory(driver) else driver(obs)


def drive_episode(env: NgsimI80Env, driver: Driver | None, seed: int, ego_id: int | None = None,
                  t_start_s: float | None = None) -> dict:
    """Run one episode; ``driver`` maps observations to actions (None for the expert and SUMO
    drivers, whose actions the env ignores; actions are clipped to the action space). Returns the
    episode's summary: ego, start time (s), steps, how it ended, background vehicles and the final
    and mean position error against the recording (m)."""
    obs, info = env.reset(seed=seed, options={"ego_id": ego_id, "t_start_s": t_start_s})
    start_episode(driver)
    warm_up(driver, info.get("warm_up_obs"))
    zero = np.zeros(2, dtype=np.float32)
    low, high = env.action_space.low, env.action_space.high
    steps, terminated, truncated = 0, False, False
    position_error = []
    while not (terminated or truncated):
        action = zero if driver is None else np.clip(np.asarray(driver(obs), dtype=np.float32), low, high)
        obs, _, terminated, truncated, info = env.step(action)
        steps += 1
        position_error.append(info["position_error_m"])
    reason = "horizon" if truncated else next(f for f in ("collision", "offroad", "reversing") if info[f])
    return {"ego_id": int(info["ego_id"]), "t0_s": round(env.scene.t0_s, 3), "steps": steps, "end": reason,
            "background_vehicles": env.scene.n_background,
            "final_position_error_m": float(position_error[-1]),
            "mean_position_error_m": float(np.mean(position_error))}


def drive_parallel_episode(env: NgsimI80ParallelEnv, driver: Driver | None, seed: int,
                           t_start_s: float | None = None,
                           on_infos: Callable[[dict], None] | None = None) -> dict:
    """Run one episode of the multi-agent env; ``driver`` maps a batch of observations (agents,
    features) to a batch of actions (None for the expert and SUMO drivers, whose actions the env
    ignores; actions are clipped to the action space); ``on_infos`` gets the infos of the reset and
    of every step. Returns the summary: agents, start time (s), steps, agent steps, how the agents'
    episodes ended, the env's event counts, background vehicles and the agents' mean final and mean
    position error against their recordings (m)."""
    obs, infos = env.reset(seed=seed, options={"t_start_s": t_start_s} if t_start_s is not None else None)
    if on_infos is not None:
        on_infos(infos)
    start_episode(driver)
    space = env.action_space(env.agents[0]) if env.agents else None
    steps = agent_steps = 0
    ended: dict[str, int] = {}
    errors: dict[str, list[float]] = {}
    while env.agents:
        names = list(env.agents)
        if driver is None:
            actions = np.zeros((len(names), 2), dtype=np.float32)
        else:
            actions = np.clip(np.asarray(_act(driver, np.stack([obs[n] for n in names]), names), dtype=np.float32),
                              space.low, space.high)
        obs, _, terminated, truncated, infos = env.step(dict(zip(names, actions)))
        if on_infos is not None:
            on_infos(infos)
        steps += 1
        agent_steps += len(names)
        for n in names:
            errors.setdefault(n, []).append(infos[n]["position_error_m"])
            if terminated[n] or truncated[n]:
                ended[infos[n]["ended_by"]] = ended.get(infos[n]["ended_by"], 0) + 1
    scene = env.scene
    return {"agents": len(scene.agents), "t0_s": round(scene.t0_s, 3), "steps": steps, "agent_steps": agent_steps,
            "ended_by": ended, "events": dict(env.event_counts), "background_vehicles": scene.n_background,
            "final_position_error_m": float(np.mean([e[-1] for e in errors.values()])) if errors else float("nan"),
            "mean_position_error_m": float(np.mean([np.mean(e) for e in errors.values()])) if errors else float("nan")}
