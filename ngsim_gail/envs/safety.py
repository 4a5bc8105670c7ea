"""Safety bounds on the actions of policy-driven vehicles: the env's ``safety`` option.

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
(a lane change into a vehicle) or about followers (``"gipps-rear"`` below). The env reports each step's intervention in
``info["safety_limited"]``; the policy's own action is what the learner sees.

``"gipps-road"`` (:class:`RoadBound`) adds the road to Gipps' bound, as SUMO keeps every model it
runs on the road:

* the end of an acceleration lane is a standing leader (``g`` the distance to the lane's end,
  ``v_l = 0``), so a vehicle that has not merged stops at the end of its lane instead of driving
  off it;
* a standing vehicle stays standing: the acceleration is at least ``-v / dt``, so the speed never
  goes below 0 (SUMO's models do not reverse on a freeway either, and a stopped policy that keeps
  braking would otherwise back off the road);
* the same rule sideways keeps the body on the road: with ``d`` the lateral room between the body's
  side and the road's edge, ``v`` the speed and ``w_b`` the yaw rate planned for turning back, the
  heading relative to the lane may be at most ``psi_safe``, where ::

    v psi tau + v psi^2 / (2 w_b)  <=  d
    psi_safe = w_b (-tau + sqrt(tau^2 + 2 d / (v w_b)))

  (one step of reaction, then a turn back at ``w_b``, small angles), and the yaw rate applied is
  capped at ``(psi_safe - psi) / dt`` towards each edge, within the action space's bounds. Lane
  changes between lanes are untouched: only the road's outer edges (and a gore between a ramp and
  the mainline) bound the heading.

``"gipps-lanes"`` (:class:`LaneBound`) adds the safety criterion of a lane change, as SUMO's
lane-change models have one: a vehicle may move into the lane beside it only where Gipps' rule holds
in that lane, both behind the lane's leader (``v <= v_safe(g_l, v_l) + b dt``) and ahead of its
follower (``v_f <= v_safe(g_f, v) + b dt``: the follower, with the same ``b``, ``b_l`` and ``tau``,
need not brake harder than ``b`` for one step), and nobody is alongside. Towards a side where it
fails, the lane's marking takes the place of the road's edge in the sideways rule, so the body stays
in its lane; a lane change already under way when the gap closes stops where it is (the heading may
not turn further towards that side) rather than turning back.

``"gipps-rear"`` (:class:`RearBound`) adds to the road bound the same rule turned round, for the
follower in the vehicle's own lane: a replayed follower does not brake for a vehicle that fell behind
where its recording was. With ``g`` the gap from the follower's front bumper, ``v_f`` its speed (assumed
held), ``a_e`` the acceleration the vehicle plans to pull away with and ``s0_rear`` the gap to keep::

    v_min = v_f - sqrt(2 a_e max(g - s0_rear, 0))

and the acceleration applied is at least ``(v_min - v) / dt``, but never more than the leader's Gipps
cap and the lane end's allow (the vehicle is not pushed into its leader to escape its follower). The
floor only acts when a follower closes in fast for its gap.

``"gipps-merge"`` (:class:`MergeBound`) adds to the rear bound the vehicles about to change into the
vehicle's lane from a lane beside it (:class:`~ngsim_gail.envs.observation.Merging`: moving towards the
lane, their side at its marking within a second): one whose rear is ahead of the vehicle's front is a
leader for Gipps' cap, one whose front is behind the vehicle's rear a follower for the floor. A
replayed vehicle changes lanes where its recording did, whether or not the policy-driven vehicle is
now in the way.

``"gipps-merge-lanes"`` (:class:`MergeLaneBound`) is the merge bound and the lane bound at once: among
policy-driven vehicles each one both makes room for a vehicle changing into its lane and changes lanes
only into a safe gap.

The bounds read what the env observed at the previous step (:class:`BoundInputs`).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from ngsim_gail.base.schema import FRAME_S

from .observation import MERGE_HORIZON_S


@dataclass
class BoundInputs:
    """What the bounds see of N agents: the observation of the previous step (arrays of N, SI
    units; :class:`~ngsim_gail.envs.observation.Observed` has the definitions)."""

    speed_mps: np.ndarray
    leader_gap_m: np.ndarray
    """``inf`` without a leader."""
    leader_speed_mps: np.ndarray
    """NaN without a leader."""
    lane_end_m: np.ndarray
    """``inf`` where the lane leads on to the network's exit."""
    road_left_m: np.ndarray
    road_right_m: np.ndarray
    relative_heading_rad: np.ndarray
    width_m: np.ndarray
    left_marking_m: np.ndarray
    """Lateral distance from the centre to the lane's left marking (m)."""
    right_marking_m: np.ndarray
    side_leader_gap_m: np.ndarray
    """(N, 2), the lanes to the left (column 0) and right (column 1):
    :class:`~ngsim_gail.envs.observation.SideNeighbours`."""
    side_leader_speed_mps: np.ndarray
    side_follower_gap_m: np.ndarray
    side_follower_speed_mps: np.ndarray
    follower_gap_m: np.ndarray
    """The follower in the agent's own lane: ``inf`` for none
    (:attr:`~ngsim_gail.envs.observation.Observed.follower_gap_m`)."""
    follower_speed_mps: np.ndarray
    """NaN for none."""
    merging_leader_gap_m: np.ndarray
    """The nearest vehicle merging into the agent's lane ahead of it: ``inf`` for none
    (:class:`~ngsim_gail.envs.observation.Merging`)."""
    merging_leader_speed_mps: np.ndarray
    merging_follower_gap_m: np.ndarray
    """...and behind it."""
    merging_follower_speed_mps: np.ndarray

    @classmethod
    def empty(cls, n: int) -> BoundInputs:
        """N agents not observed yet: no leader, no lane end, an open road, nobody beside or behind them."""
        inf, zero = np.full(n, np.inf), np.zeros(n)
        inf2, nan2 = np.full((n, 2), np.inf), np.full((n, 2), np.nan)
        return cls(zero.copy(), inf.copy(), np.full(n, np.nan), inf.copy(), inf.copy(), inf.copy(), zero.copy(),
                   zero.copy(), inf.copy(), inf.copy(), inf2, nan2, inf2.copy(), nan2.copy(), inf.copy(),
                   np.full(n, np.nan), inf.copy(), np.full(n, np.nan), inf.copy(), np.full(n, np.nan))

    @classmethod
    def of(cls, seen, speed_mps, width_m) -> BoundInputs:
        """From an :class:`~ngsim_gail.envs.observation.Observed` and the agents' speeds and widths."""
        side = seen.side
        return cls(np.asarray(speed_mps, dtype=float), seen.leader_gap_m, seen.leader_speed_mps, seen.lane_end_m,
                   seen.road_left_m, seen.road_right_m, seen.relative_heading_rad, np.asarray(width_m, dtype=float),
                   seen.left_marking_m, seen.right_marking_m, side.leader_gap_m, side.leader_speed_mps,
                   side.follower_gap_m, side.follower_speed_mps, seen.follower_gap_m, seen.follower_speed_mps,
                   *seen.merging)

    def take(self, idx) -> BoundInputs:
        """The inputs of agents ``idx``."""
        return BoundInputs(*(getattr(self, f.name)[idx] for f in fields(self)))

    def put(self, idx, other: BoundInputs) -> None:
        """Store ``other``'s inputs as those of agents ``idx``."""
        for f in fields(self):
            getattr(self, f.name)[idx] = getattr(other, f.name)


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
    reads_side_neighbours = False
    """Whether :meth:`apply` reads the ``side_*`` and ``follower_*`` inputs (the env finds them only then)."""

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

    def apply(self, actions, inputs: BoundInputs, low, high, dt_s: float = FRAME_S) -> tuple[np.ndarray, np.ndarray]:
        """``(actions, limited)``: actions (N, 2) ``(accel_mps2, turn_rate_radps)`` with the bound
        applied, within the action space's ``low`` and ``high``; ``limited`` (N,): where it acted."""
        out = np.array(actions, dtype=float, copy=True).reshape(-1, 2)
        out[:, 0], limited = self.limit(out[:, 0], inputs.speed_mps, inputs.leader_gap_m, inputs.leader_speed_mps,
                                        low[0], dt_s)
        return out, limited


@dataclass(frozen=True)
class RoadBound(GippsBound):
    """Gipps' bound, the end of an acceleration lane as a standing leader, no reversing, and the same
    rule sideways at the road's edges (module doc). turn_back_radps: the yaw rate planned for turning
    back from an edge (w_b, rad/s, positive; half the action space's bound); lane_end_decel_mps2: the
    deceleration planned for stopping at the lane's end (m/s^2, positive; None: ``decel_mps2``)."""

    turn_back_radps: float = 0.25
    lane_end_decel_mps2: float | None = None
    name: str = "gipps-road"

    def __post_init__(self):
        super().__post_init__()
        if not (np.isfinite(self.turn_back_radps) and self.turn_back_radps > 0):
            raise ValueError("RoadBound.turn_back_radps must be a positive finite number, "
                             f"got {self.turn_back_radps!r}")
        end = self.lane_end_decel_mps2
        if end is not None and not (np.isfinite(end) and end > 0):
            raise ValueError(f"RoadBound.lane_end_decel_mps2 must be None or a positive finite number, got {end!r}")

    def lane_end_rule(self) -> GippsBound:
        """Gipps' rule for the lane's end as a standing leader, at the planned lane-end deceleration."""
        if self.lane_end_decel_mps2 is None:
            return self
        return GippsBound(self.lane_end_decel_mps2, self.leader_decel_mps2, self.min_gap_m, self.reaction_s)

    def safe_heading(self, room_m, speed_mps) -> np.ndarray:
        """The largest heading towards an edge (rad, at least 0) from which the body, ``room_m``
        (m) from that edge, turns back before it at :attr:`turn_back_radps`."""
        room = np.maximum(np.asarray(room_m, dtype=float), 0.0)
        v = np.maximum(np.asarray(speed_mps, dtype=float), 1e-3)
        w, tau = self.turn_back_radps, self.reaction_s
        return w * (-tau + np.sqrt(tau * tau + 2.0 * room / (v * w)))

    def apply(self, actions, inputs: BoundInputs, low, high, dt_s: float = FRAME_S) -> tuple[np.ndarray, np.ndarray]:
        out, limited = super().apply(actions, inputs, low, high, dt_s)
        # the lane's end: a standing leader, stopped for at the planned lane-end deceleration
        at_end, lane_limited = self.lane_end_rule().limit(out[:, 0], inputs.speed_mps, inputs.lane_end_m,
                                                          np.zeros_like(out[:, 0]), low[0], dt_s)
        # no reversing: Gipps' cap is at least -v / dt (its safe speed is at least 0), so this never
        # conflicts with it
        floor = np.minimum(-np.maximum(inputs.speed_mps, 0.0) / dt_s, high[0])
        reversing = at_end < floor
        out[:, 0] = np.where(reversing, floor, at_end)
        # the road's edges, for the body's sides (half its width beside the centre)
        psi = inputs.relative_heading_rad
        half = 0.5 * inputs.width_m
        edge_left, edge_right = self.edges(inputs, dt_s)
        left_cap = (self.safe_heading(edge_left - half, inputs.speed_mps) - psi) / dt_s
        right_floor = (-self.safe_heading(edge_right - half, inputs.speed_mps) - psi) / dt_s
        turn = out[:, 1]
        to_left, to_right = turn > np.maximum(left_cap, low[1]), turn < np.minimum(right_floor, high[1])
        turn = np.where(to_left, np.clip(left_cap, low[1], high[1]), turn)
        turn = np.where(to_right, np.clip(right_floor, low[1], high[1]), turn)
        out[:, 1] = turn
        return out, limited | lane_limited | reversing | to_left | to_right

    def edges(self, inputs: BoundInputs, dt_s: float = FRAME_S) -> tuple[np.ndarray, np.ndarray]:
        """The lateral distances (m) from the centre to the edges the body must stay within, left and
        right, for a step of ``dt_s``: the road's."""
        return inputs.road_left_m, inputs.road_right_m


@dataclass(frozen=True)
class LaneBound(RoadBound):
    """The road bound, and a lane change only into a gap that is safe by Gipps' rule (module doc):
    towards a lane beside it whose leader the vehicle could not follow safely, or whose follower could
    not follow the vehicle safely, braking at most ``decel_mps2`` for one step, the lane's marking is
    the edge the body stays within instead of the road's."""

    name: str = "gipps-lanes"
    reads_side_neighbours = True

    def lane_change_safe(self, inputs: BoundInputs, dt_s: float = FRAME_S) -> np.ndarray:
        """(N, 2) bools, left and right: the gap beside the vehicle is safe to change into."""
        v = np.asarray(inputs.speed_mps, dtype=float)[:, None]
        slack = self.decel_mps2 * dt_s
        with np.errstate(invalid="ignore"):
            behind_leader = v <= self.safe_speed(inputs.side_leader_gap_m, inputs.side_leader_speed_mps) + slack
            follower = np.nan_to_num(inputs.side_follower_speed_mps)
            ahead_of_follower = follower <= self.safe_speed(inputs.side_follower_gap_m, np.broadcast_to(
                v, follower.shape)) + slack
        # a vehicle alongside (a negative gap) blocks the change whatever the speeds: Gipps' rule
        # assumes the leader ahead and the follower behind
        alongside = (inputs.side_leader_gap_m < 0.0) | (inputs.side_follower_gap_m < 0.0)
        return behind_leader & ahead_of_follower & ~alongside

    def edges(self, inputs: BoundInputs, dt_s: float = FRAME_S) -> tuple[np.ndarray, np.ndarray]:
        safe = self.lane_change_safe(inputs, dt_s)
        return (np.where(safe[:, 0], inputs.road_left_m, np.minimum(inputs.road_left_m, inputs.left_marking_m)),
                np.where(safe[:, 1], inputs.road_right_m, np.minimum(inputs.road_right_m, inputs.right_marking_m)))


@dataclass(frozen=True)
class RearBound(RoadBound):
    """The road bound, and Gipps' rule turned round for the follower in the vehicle's own lane (module
    doc): the vehicle keeps a speed from which it can still pull away, at ``escape_accel_mps2``, before a
    follower that holds its speed closes the gap to ``rear_min_gap_m``. It never accelerates beyond what
    its leader and its lane's end allow: where the two conflict, the leader wins.

    escape_accel_mps2: the acceleration planned for pulling away (a_e, m/s^2, positive);
    rear_min_gap_m: the gap to keep to the follower (m, non-negative)."""

    escape_accel_mps2: float = 2.0
    rear_min_gap_m: float = 1.0
    name: str = "gipps-rear"
    reads_side_neighbours = True

    def __post_init__(self):
        super().__post_init__()
        if not (np.isfinite(self.escape_accel_mps2) and self.escape_accel_mps2 > 0):
            raise ValueError("RearBound.escape_accel_mps2 must be a positive finite number, "
                             f"got {self.escape_accel_mps2!r}")
        if not (np.isfinite(self.rear_min_gap_m) and self.rear_min_gap_m >= 0):
            raise ValueError("RearBound.rear_min_gap_m must be a non-negative finite number, "
                             f"got {self.rear_min_gap_m!r}")

    def escape_speed(self, follower_gap_m, follower_speed_mps) -> np.ndarray:
        """The lowest speed (m/s; ``-inf`` without a follower) from which the vehicle, accelerating at
        :attr:`escape_accel_mps2`, keeps :attr:`rear_min_gap_m` to a follower ``follower_gap_m`` (m)
        behind at ``follower_speed_mps`` (m/s, held)::

            v_min = v_f - sqrt(2 a_e max(g - s0_rear, 0))"""
        gap = np.asarray(follower_gap_m, dtype=float)
        vf = np.asarray(follower_speed_mps, dtype=float)
        with np.errstate(invalid="ignore"):
            v = vf - np.sqrt(2.0 * self.escape_accel_mps2 * np.maximum(gap - self.rear_min_gap_m, 0.0))
        return np.where(np.isfinite(gap) & np.isfinite(vf), v, -np.inf)

    def ceiling(self, inputs: BoundInputs, low, high, dt_s: float = FRAME_S) -> np.ndarray:
        """The highest acceleration (m/s^2) the leader and the lane's end allow, which the follower's
        floor may not pass."""
        v = inputs.speed_mps
        top = np.full(np.shape(v), float(high[0]))
        cap, _ = self.limit(top, v, inputs.leader_gap_m, inputs.leader_speed_mps, low[0], dt_s)
        cap, _ = self.lane_end_rule().limit(cap, v, inputs.lane_end_m, np.zeros_like(top), low[0], dt_s)
        return cap

    def floor(self, inputs: BoundInputs, dt_s: float = FRAME_S) -> np.ndarray:
        """The lowest acceleration (m/s^2; ``-inf`` for none) that keeps the vehicle ahead of its
        follower (:meth:`escape_speed`)."""
        return (self.escape_speed(inputs.follower_gap_m, inputs.follower_speed_mps) - inputs.speed_mps) / dt_s

    def apply(self, actions, inputs: BoundInputs, low, high, dt_s: float = FRAME_S) -> tuple[np.ndarray, np.ndarray]:
        out, limited = super().apply(actions, inputs, low, high, dt_s)
        floor = np.minimum(self.floor(inputs, dt_s), self.ceiling(inputs, low, high, dt_s))
        pushed = out[:, 0] < floor
        out[:, 0] = np.where(pushed, floor, out[:, 0])
        return out, limited | pushed


@dataclass(frozen=True)
class MergeBound(RearBound):
    """The rear bound, and a vehicle about to change into the vehicle's lane from a lane beside it
    (:class:`~ngsim_gail.envs.observation.Merging`) counts as a leader when it is ahead and as a follower
    when it is behind (module doc): the vehicle makes room for it, as a driver who sees it coming does.

    merge_horizon_s: how far ahead (s) a vehicle's lateral motion counts it as merging: its side
    reaches the lane's marking within this time (0: only one already reaching over it; the envs find
    the merging vehicles with it); bounded_merge_horizon_s: the same for a vehicle driven under this
    bound too, another agent of the multi-agent env (None: ``merge_horizon_s``)."""

    merge_horizon_s: float = MERGE_HORIZON_S
    bounded_merge_horizon_s: float | None = None
    name: str = "gipps-merge"

    def __post_init__(self):
        super().__post_init__()
        horizons = {"merge_horizon_s": self.merge_horizon_s}
        if self.bounded_merge_horizon_s is not None:
            horizons["bounded_merge_horizon_s"] = self.bounded_merge_horizon_s
        for field, value in horizons.items():
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"MergeBound.{field} must be a non-negative finite number, got {value!r}")

    @property
    def horizon_for_agents_s(self) -> float:
        """The look-ahead (s) for the other vehicles driven under this bound: ``bounded_merge_horizon_s``,
        or ``merge_horizon_s`` where that is None."""
        bounded = self.bounded_merge_horizon_s
        return self.merge_horizon_s if bounded is None else bounded

    def merge_cap(self, accel_mps2, inputs: BoundInputs, low, dt_s: float = FRAME_S) -> tuple[np.ndarray, np.ndarray]:
        """Gipps' cap (m/s^2) behind the merging leader, and where it acted."""
        return self.limit(accel_mps2, inputs.speed_mps, inputs.merging_leader_gap_m,
                          inputs.merging_leader_speed_mps, low[0], dt_s)

    def ceiling(self, inputs: BoundInputs, low, high, dt_s: float = FRAME_S) -> np.ndarray:
        return self.merge_cap(super().ceiling(inputs, low, high, dt_s), inputs, low, dt_s)[0]

    def floor(self, inputs: BoundInputs, dt_s: float = FRAME_S) -> np.ndarray:
        merging = (self.escape_speed(inputs.merging_follower_gap_m, inputs.merging_follower_speed_mps)
                   - inputs.speed_mps) / dt_s
        return np.maximum(super().floor(inputs, dt_s), merging)

    def apply(self, actions, inputs: BoundInputs, low, high, dt_s: float = FRAME_S) -> tuple[np.ndarray, np.ndarray]:
        out, limited = super().apply(actions, inputs, low, high, dt_s)
        out[:, 0], merge_limited = self.merge_cap(out[:, 0], inputs, low, dt_s)
        return out, limited | merge_limited


@dataclass(frozen=True)
class MergeLaneBound(MergeBound, LaneBound):
    """The merge bound and the lane bound at once (module doc): the vehicle makes room for one
    changing into its lane, and changes lanes itself only into a gap that Gipps' rule finds safe.

    Two defaults differ from the merge bound's, for the vehicles the lane bound holds in their lanes:
    ``bounded_merge_horizon_s`` 0 (another agent under this bound changes lanes only into a gap that
    is safe for its new follower, and one whose gap is unsafe drives up to the marking and stops
    there, which a look-ahead would take for a merge and brake for; so only an agent already reaching
    over the marking counts as merging, while replayed vehicles keep the look-ahead), and
    ``lane_end_decel_mps2`` 2 (a vehicle in the acceleration lane waits at its end for a safe gap
    more often, and plans that stop at a comfortable deceleration; the end does not move)."""

    bounded_merge_horizon_s: float | None = 0.0
    lane_end_decel_mps2: float | None = 2.0
    name: str = "gipps-merge-lanes"


SAFETY_BOUNDS: dict[str, type[GippsBound]] = {"gipps": GippsBound, "gipps-road": RoadBound,
                                               "gipps-lanes": LaneBound, "gipps-rear": RearBound,
                                               "gipps-merge": MergeBound, "gipps-merge-lanes": MergeLaneBound}
"""The envs' ``safety`` strings and their classes (``None``: no bound)."""


def make_safety(safety: str | GippsBound | None) -> GippsBound | None:
    """``None``, ``safety`` itself, or a new instance of the class :data:`SAFETY_BOUNDS` names;
    ValueError otherwise."""
    if safety is None or isinstance(safety, GippsBound):
        return safety
    if isinstance(safety, str) and safety in SAFETY_BOUNDS:
        return SAFETY_BOUNDS[safety]()
    raise ValueError(f"safety must be None, one of {tuple(SAFETY_BOUNDS)} or a GippsBound, got {safety!r}")
