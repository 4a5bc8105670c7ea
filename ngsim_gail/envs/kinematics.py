"""The ego's kinematic model and its action space.

Action ``(accel_mps2, turn_rate_radps)``, held for one step of ``dt_s`` (0.1 s) and integrated
semi-implicitly at the front-bumper reference point::

    v'     = v + accel * dt
    theta' = theta + turn_rate * dt
    x'     = x + v' cos(theta') dt
    y'     = y + v' sin(theta') dt

so that the recording's own finite differences (``Scene.expert_actions``) reproduce its speed
and heading exactly.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

ACCEL_BOUNDS_MPS2 = (-5.0, 5.0)
"""Longitudinal acceleration range, m/s^2 (hard braking is about -3 m/s^2; -5 leaves room for
emergency braking)."""
TURN_RATE_BOUNDS_RADPS = (-0.5, 0.5)
"""Yaw-rate range, rad/s (a highway lane change needs well under 0.1 rad/s)."""


def action_space(accel_bounds_mps2: tuple[float, float] = ACCEL_BOUNDS_MPS2,
                 turn_rate_bounds_radps: tuple[float, float] = TURN_RATE_BOUNDS_RADPS) -> spaces.Box:
    """Box(2): ``[accel_mps2, turn_rate_radps]`` within the given bounds (defaults above)."""
    if not (accel_bounds_mps2[0] < accel_bounds_mps2[1] and turn_rate_bounds_radps[0] < turn_rate_bounds_radps[1]):
        raise ValueError(f"action bounds must be (low, high) with low < high, got {accel_bounds_mps2} "
                         f"and {turn_rate_bounds_radps}")
    low = np.array([accel_bounds_mps2[0], turn_rate_bounds_radps[0]], dtype=np.float32)
    high = np.array([accel_bounds_mps2[1], turn_rate_bounds_radps[1]], dtype=np.float32)
    return spaces.Box(low, high, dtype=np.float32)


def integrate(x_m: float, y_m: float, heading_rad: float, speed_mps: float,
              accel_mps2: float, turn_rate_radps: float, dt_s: float):
    """One step of the model above; returns ``(x_m, y_m, heading_rad, speed_mps)``."""
    speed = speed_mps + accel_mps2 * dt_s
    heading = heading_rad + turn_rate_radps * dt_s
    heading = math.atan2(math.sin(heading), math.cos(heading))
    return (x_m + speed * math.cos(heading) * dt_s, y_m + speed * math.sin(heading) * dt_s,
            heading, speed)
