"""One episode of the env driven by a function ``obs -> action``, summarised."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .env import NgsimI80Env

Driver = Callable[[np.ndarray], np.ndarray]
"""Maps an observation to an action (accel_mps2, turn_rate_radps); any callable can drive."""


def drive_episode(env: NgsimI80Env, driver: Driver | None, seed: int, ego_id: int | None = None,
                  t_start_s: float | None = None) -> dict:
    """Run one episode; ``driver`` maps observations to actions (None for the expert and SUMO
    drivers, whose actions the env ignores; actions are clipped to the action space). Returns the
    episode's summary: ego, start time (s), steps, how it ended, background vehicles and the final
    and mean position error against the recording (m)."""
    obs, info = env.reset(seed=seed, options={"ego_id": ego_id, "t_start_s": t_start_s})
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
