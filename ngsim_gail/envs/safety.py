"""A safety bound on the acceleration of policy-driven vehicles: the env's ``safety`` option.

A driver model may be a learned policy alone, or a learned policy whose acceleration is capped by
a car-following safety rule, as traffic simulators cap every driver model they run. The bound here
is Gipps' safe speed (Gipps 1981, the rule inside SUMO's Krauss model): the highest speed at the
next step from which the vehicle, after one step of reaction, can still stop behind its leader
should the leader brake as hard as it can. With ``b`` the follower's planned deceleration, ``b_l``
the leader's hardest one, ``tau`` the reaction time, ``g`` the bumper-to-bumper gap, ``s0`` the gap to
keep at a standstill and ``v_l`` the leader's speed (SI units)::

    v tau + v^2 / (2 b)  <=  g - s0 + v_l^2 / (2 b_l)
    v_safe = -b tau + sqrt((b tau)^2 + 2 b (g - s0 + v_l^2 / (2 b_l)))

and the acceleration applied is ``min(a_policy, (v_safe - v) / dt)``, never below the action
space's lower bound. The bound only acts when the gap is short for the speeds: in free flow and at
the recorded drivers' gaps the policy's action passes unchanged. It does nothing about the sides
(a lane change into a vehicle) or about followers. The env reports each step's intervention in
``info["safety_limited"]``; the policy's own action is what the learner sees.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ngsim_gail.base.schema import FRAME_S


@dataclass(frozen=True)
class GippsBound:
    """Gipps' safe speed as an upper bound on the acceleration (module doc).

    decel_mps2: the deceleration the follower plans to stop with (b, m/s^2, positive);
    leader_decel_mps2: the hardest deceleration assumed of the leader (b_l, m/s^2, positive; 5 is
    the action space's bound); min_gap_m: the gap kept at a standstill (s0, m); reaction_s: the
    reaction time (tau, s; one step of the env).
    """

    decel_mps2: float = 4.0
    leader_decel_mps2: float = 5.0
    min_gap_m: float = 2.0
    reaction_s: float = FRAME_S
    name: str = "gipps"

    def __post_init__(self):
        for field in ("decel_mps2", "leader_decel_mps2"):
            value = getattr(self, field)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"GippsBound.{field} must be a positive finite number, got {value!r}")
        for field in ("min_gap_m", "reaction_s"):
            value = getattr(self, field)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"GippsBound.{field} must be a non-negative finite number, got {value!r}")

    def safe_speed(self, gap_m, leader_speed_mps) -> np.ndarray:
        """Gipps' safe speed (m/s, at least 0) for gaps (m; ``inf`` for no leader: ``inf``) and leader
        speeds (m/s) along the follower's heading."""
        gap = np.asarray(gap_m, dtype=float)
        vl = np.maximum(np.nan_to_num(np.asarray(leader_speed_mps, dtype=float)), 0.0)
        b, bt = self.decel_mps2, self.decel_mps2 * self.reaction_s
        with np.errstate(invalid="ignore"):
            room = np.maximum(gap - self.min_gap_m + vl * vl / (2.0 * self.leader_decel_mps2), 0.0)
            v = -bt + np.sqrt(bt * bt + 2.0 * b * room)
        return np.where(np.isfinite(gap), np.maximum(v, 0.0), np.inf)

    def limit(self, accel_mps2, speed_mps, gap_m, leader_speed_mps, min_accel_mps2: float,
              dt_s: float = FRAME_S) -> tuple[np.ndarray, np.ndarray]:
        """``(accel, limited)``: the accelerations (m/s^2) capped so that the next speed stays at most
        the safe speed, never below ``min_accel_mps2``; ``limited``: where the cap acted."""
        accel = np.asarray(accel_mps2, dtype=float)
        cap = (self.safe_speed(gap_m, leader_speed_mps) - np.asarray(speed_mps, dtype=float)) / dt_s
        cap = np.maximum(cap, min_accel_mps2)
        limited = accel > cap
        return np.where(limited, cap, accel), limited


SAFETY_BOUNDS: dict[str, type[GippsBound]] = {"gipps": GippsBound}
"""The envs' ``safety`` strings and their classes (``None``: no bound)."""


def make_safety(safety: str | GippsBound | None) -> GippsBound | None:
    """``None``, ``safety`` itself, or a new instance of the class :data:`SAFETY_BOUNDS` names;
    ValueError otherwise."""
    if safety is None or isinstance(safety, GippsBound):
        return safety
    if isinstance(safety, str) and safety in SAFETY_BOUNDS:
        return SAFETY_BOUNDS[safety]()
    raise ValueError(f"safety must be None, one of {tuple(SAFETY_BOUNDS)} or a GippsBound, got {safety!r}")
