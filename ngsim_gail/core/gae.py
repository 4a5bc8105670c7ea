"""Generalised Advantage Estimation, GAE(γ, λ) (Schulman et al. 2016; thesis §3.3, eq. 3.26-3.28).

    δ_t = r_t + γ · V(s_{t+1}) · (1 − terminated_t) − V(s_t)
    Â_t = δ_t + γλ · (1 − done_t) · Â_{t+1}

``terminated`` means the MDP really ended (a fall, a collision): the future is worth 0, no bootstrap.
``truncated`` means time ran out (a step limit) or the batch ended: the future still has value, so the
TD target bootstraps with V of the *final* observation of that episode (``next_values``), and the
recursion is cut (``done = terminated or truncated``) because the next row belongs to another episode.
"""

from __future__ import annotations

import numpy as np


def compute_gae(rewards: np.ndarray, values: np.ndarray, next_values: np.ndarray,
                terminated: np.ndarray, truncated: np.ndarray, gamma: float, lam: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """Advantages and returns (Â + V) for arrays shaped (T, num_envs).

    ``next_values[t]`` is V(s_{t+1}) of the observation that *followed* action t in the same episode
    (for a truncated step: the episode's final observation, not the reset one). Set ``truncated`` on the
    last row of a rollout for every env that did not terminate there.
    """
    rewards, values, next_values = (np.asarray(a, dtype=np.float64) for a in (rewards, values, next_values))
    terminated = np.asarray(terminated, dtype=bool)
    done = terminated | np.asarray(truncated, dtype=bool)
    deltas = rewards + gamma * next_values * (~terminated) - values
    advantages = np.zeros_like(deltas)
    running = np.zeros(deltas.shape[1:], dtype=np.float64)
    for t in range(deltas.shape[0] - 1, -1, -1):
        running = deltas[t] + gamma * lam * (~done[t]) * running
        advantages[t] = running
    return advantages, advantages + values
