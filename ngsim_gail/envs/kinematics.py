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


def integrate(x_m, y_m, heading_rad, speed_mps, accel_mps2, turn_rate_radps, dt_s: float):
    """One step of the model above for one vehicle (floats) or many (arrays); returns
    ``(x_m, y_m, heading_rad, speed_mps)``."""
    speed = speed_mps + accel_mps2 * dt_s
    heading = heading_rad + turn_rate_radps * dt_s
    heading = np.arctan2(np.sin(heading), np.cos(heading))
    return (x_m + speed * np.cos(heading) * dt_s, y_m + speed * np.sin(heading) * dt_s, heading, speed)


def realised_actions(speed_mps, heading_rad, dt_s: float):
    """``(accel_mps2, turn_rate_radps)`` between consecutive entries along the last axis of speeds
    and headings ``dt_s`` apart: the inverse of :func:`integrate` (finite differences, each heading
    change wrapped to (-pi, pi]). How the recordings' actions and the realised actions of SUMO's
    drivers are measured."""
    dh = np.diff(heading_rad, axis=-1)
    return np.diff(speed_mps, axis=-1) / dt_s, np.arctan2(np.sin(dh), np.cos(dh)) / dt_s


def checked_action(action, bounds: tuple[list[float], list[float]], where: str) -> np.ndarray:
    """``action`` as a float array ``(accel_mps2, turn_rate_radps)``, or ValueError (its text
    starts with ``where``) for a wrong shape, a value that is not finite, or one outside
    ``bounds`` = ``([accel_low, turn_low], [accel_high, turn_high])`` (1e-6 of slack)."""
    a = np.asarray(action, dtype=float)
    if a.shape != (2,):
        raise ValueError(f"{where} must have shape (2,) (accel_mps2, turn_rate_radps), got shape {a.shape}")
    accel, turn = a.tolist()
    if not (math.isfinite(accel) and math.isfinite(turn)):
        raise ValueError(f"{where}: {[accel, turn]} is not finite")
    (a_lo, w_lo), (a_hi, w_hi) = bounds
    if not (a_lo - 1e-6 <= accel <= a_hi + 1e-6 and w_lo - 1e-6 <= turn <= w_hi + 1e-6):
        raise ValueError(f"{where}: {[accel, turn]} is outside the bounds accel_mps2 in [{a_lo}, {a_hi}], "
                         f"turn_rate_radps in [{w_lo}, {w_hi}]")
    return a
