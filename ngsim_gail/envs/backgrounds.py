"""How the other vehicles move: one small strategy object per ``background`` of
:class:`~ngsim_gail.envs.env.NgsimI80Env`.

A :class:`Background` starts with the episode, tells SUMO what to do with the other vehicles at
each step (and so by how much SUMO's vehicle count changes), gives their state for the features
and says which of them SUMO should hold (to name a missing one). :data:`BACKGROUNDS` maps the
env's ``background`` strings to the classes.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import NamedTuple

import libsumo
import numpy as np

import sumo_networks as net

from . import geometry
from .drivers import EGO, make_strategy
from .replay import reactive_step, replay_step
from .scene import Scene

CONTEXT_MARGIN_M = 20.0
"""The reactive background's context subscription reaches this far beyond the lidar range (m)."""


class BackgroundState(NamedTuple):
    """The other vehicles at one step as rectangles: centres (m), headings (rad), lengths and
    widths (m), velocity components (m/s) and SUMO ids."""

    cx: np.ndarray
    cy: np.ndarray
    heading: np.ndarray
    length: np.ndarray
    width: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    ids: list


class Background(ABC):
    """Interface of the background traffic's model."""

    name: str = ""
    """The env's ``background`` string."""

    @abstractmethod
    def start(self, scene: Scene, reach_m: float) -> None:
        """Once the ego is in SUMO at reset: prepare to report the vehicles within ``reach_m``
        of the ego."""

    @abstractmethod
    def step(self, scene: Scene, k: int) -> int:
        """Give SUMO the background's commands for step ``k`` (before the simulation step);
        returns the change in SUMO's vehicle count that the step will bring."""

    @abstractmethod
    def state(self, scene: Scene, k: int, ego_gone: bool) -> BackgroundState:
        """The other vehicles at step ``k`` (after the simulation step); ``ego_gone``: the ego
        has left the network."""

    @abstractmethod
    def expected_ids(self, scene: Scene, k: int, arrived: set[str]) -> set[str]:
        """SUMO ids of the background vehicles SUMO should hold at step ``k`` (``arrived``: those
        that left the network), to name a missing one."""

    def start_many(self, scene) -> None:  # noqa: B027  (a hook: most backgrounds need nothing)
        """At reset of the multi-agent env (no ego): prepare to report every background vehicle."""

    def state_many(self, scene, k: int) -> BackgroundState:
        """Every background vehicle at step ``k`` (after the simulation step), for the multi-agent env."""
        return self.state(scene, k, False)


class ReplayBackground(Background):
    """Every other vehicle exactly at its recorded pose (``moveToXY`` with ``keepRoute=2``, its
    own models off), inserted at its first frame and removed after its last."""

    name = "replay"

    def start(self, scene, reach_m):
        pass  # the recording says where everyone is

    def step(self, scene, k):
        return replay_step(scene, k)

    def state(self, scene, k, ego_gone):
        bg = scene.bg
        r = bg.step_rows[k]
        (cx, cy), (vx, vy) = bg.centres, bg.velocity
        return BackgroundState(cx[r], cy[r], bg.heading[r], bg.length[r], bg.width[r], vx[r], vy[r], bg.ids[r])

    def expected_ids(self, scene, k, arrived):
        return set(scene.bg.ids[scene.bg.step_rows[k]])


_CONTEXT_VARS = (libsumo.constants.VAR_POSITION, libsumo.constants.VAR_ANGLE, libsumo.constants.VAR_SPEED,
                 libsumo.constants.VAR_LENGTH, libsumo.constants.VAR_WIDTH)


class ReactiveBackground(Background):
    """Every other vehicle inserted at its recorded time, position and speed, then driven by
    SUMO's models (it reacts to the ego); read from a context subscription around the ego."""

    name = "reactive"

    def __init__(self):
        self._every = False  # multi-agent: each vehicle subscribed on insertion, no ego context

    def start(self, scene, reach_m):
        self._every = False
        libsumo.vehicle.subscribeContext(EGO, libsumo.constants.CMD_GET_VEHICLE_VARIABLE,
                                         reach_m + CONTEXT_MARGIN_M, _CONTEXT_VARS)

    def start_many(self, scene):
        self._every = True

    def step(self, scene, k):
        change = reactive_step(scene, k)
        if self._every:
            for r in scene.bg.enter[k]:
                libsumo.vehicle.subscribe(scene.bg.ids[r], _CONTEXT_VARS)
        return change

    def state(self, scene, k, ego_gone):
        res = {} if ego_gone else libsumo.vehicle.getContextSubscriptionResults(EGO)
        return _state_of(res)

    def state_many(self, scene, k):
        return _state_of(libsumo.vehicle.getAllSubscriptionResults())

    def expected_ids(self, scene, k, arrived):
        ids = scene.bg.ids
        return {ids[r] for step in scene.bg.enter[:k + 1] for r in step} - arrived


def _state_of(res: dict) -> BackgroundState:
    """The vehicles of subscription results ``res`` (SUMO id -> variables; the ego left out)."""
    ids = [i for i in res if i != EGO]
    if not ids:
        e = np.empty(0)
        return BackgroundState(e, e, e, e, e, e, e, [])
    pos_k, ang_k, spd_k, len_k, wid_k = _CONTEXT_VARS
    xy = np.array([res[i][pos_k] for i in ids], dtype=float)
    heading = net.sumo_angle_to_heading(np.array([res[i][ang_k] for i in ids], dtype=float))
    speed = np.array([res[i][spd_k] for i in ids], dtype=float)
    length = np.array([res[i][len_k] for i in ids], dtype=float)
    width = np.array([res[i][wid_k] for i in ids], dtype=float)
    cx, cy = geometry.box_centres(xy[:, 0], xy[:, 1], heading, length)
    return BackgroundState(cx, cy, heading, length, width, speed * np.cos(heading),
                           speed * np.sin(heading), ids)


BACKGROUNDS: dict[str, type[Background]] = {b.name: b for b in (ReplayBackground, ReactiveBackground)}
"""The env's ``background`` strings and their classes."""


def make_background(background: str | Background) -> Background:
    """``background`` itself, or a new instance of the class :data:`BACKGROUNDS` names."""
    return make_strategy(background, BACKGROUNDS, Background, "background")
