"""Who drives the ego: one small strategy object per ``driver`` of :class:`~ngsim_gail.envs.env.NgsimI80Env`.

A :class:`Driver` inserts the ego into SUMO at reset, gives its next pose at each step, tells
SUMO what to do with the ego before the simulation step, and reads the pose back afterwards.
:data:`DRIVERS` maps the env's ``driver`` strings to the classes.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import libsumo
import numpy as np

import sumo_networks as net
from ngsim_gail.base.schema import FRAME_S

from . import kinematics
from .replay import AGENT_TYPE
from .scene import Scene

EGO = "ego"
"""SUMO id of the ego vehicle."""



@dataclass(frozen=True)
class EgoState:
    """The ego's front-bumper pose (m, rad, m/s) and the action ``(accel_mps2, turn_rate_radps)``
    that led to it (zeros at reset)."""

    x: float
    y: float
    heading: float
    speed: float
    action: np.ndarray

    @classmethod
    def recorded(cls, scene: Scene, k: int, action: np.ndarray) -> EgoState:
        """The ego's recorded pose at step ``k``."""
        return cls(float(scene.ego_x[k]), float(scene.ego_y[k]), float(scene.ego_heading[k]),
                   float(scene.ego_speed[k]), action)


def add_ego(scene: Scene) -> tuple[float, float, float]:
    """Add the ego to SUMO with its recorded size and speed; returns its recorded first pose
    ``(x, y, SUMO angle in deg)`` for the driver to place it at."""
    v = libsumo.vehicle
    x, y = float(scene.ego_x[0]), float(scene.ego_y[0])
    route = f"from_{net.edge_at(x, int(scene.ego_lane[0]))}"
    v.add(EGO, route, typeID=AGENT_TYPE, depart="now", departSpeed=f"{max(scene.ego_speed[0], 0.0):.3f}")
    v.setLength(EGO, scene.ego_length)
    v.setWidth(EGO, scene.ego_width)
    return x, y, float(net.heading_to_sumo_angle(scene.ego_heading[0]))


class Driver(ABC):
    """Interface of the ego's driver. The default SUMO side places the ego exactly at each pose
    (``moveToXY`` with ``keepRoute=2``, its own speed and lane-change models off)."""

    name: str = ""
    """The env's ``driver`` string."""

    def insert(self, scene: Scene) -> None:
        """Add the ego to SUMO at its recorded first pose, under this driver's control."""
        x, y, angle = add_ego(scene)
        v = libsumo.vehicle
        v.setSpeedMode(EGO, 0)
        v.setLaneChangeMode(EGO, 0)
        v.moveToXY(EGO, "", -1, x, y, angle, 2)

    @abstractmethod
    def next_pose(self, ego: EgoState, scene: Scene, k: int, action: np.ndarray) -> EgoState:
        """The ego's pose at step ``k`` and the action that leads there, from its pose at step
        ``k - 1`` and the (checked) action of the step."""

    def command(self, ego: EgoState) -> None:
        """What SUMO must do with the ego before the simulation step: place it at ``ego``."""
        libsumo.vehicle.moveToXY(EGO, "", -1, ego.x, ego.y, float(net.heading_to_sumo_angle(ego.heading)), 2)

    def observed(self, ego: EgoState, k: int, gone: bool) -> EgoState:
        """The ego's pose once SUMO has stepped to step ``k`` (``gone``: it left the network)."""
        return ego


class PolicyDriver(Driver):
    """The action drives the ego through the kinematic model (:mod:`~ngsim_gail.envs.kinematics`)."""

    name = "policy"

    def next_pose(self, ego, scene, k, action):
        x, y, heading, speed = kinematics.integrate(ego.x, ego.y, ego.heading, ego.speed,
                                                    action[0], action[1], FRAME_S)
        return EgoState(x, y, heading, speed, action)


class ExpertDriver(Driver):
    """The ego follows its recording; the action is ignored and the recording's own action is
    reported as applied."""

    name = "expert"

    def next_pose(self, ego, scene, k, action):
        return EgoState.recorded(scene, k, scene.expert_action(k - 1))


class SumoDriver(Driver):
    """SUMO's own car-following and lane-change models drive the ego; the action is ignored and
    the realised one (finite differences of SUMO's speed and heading) is reported."""

    name = "sumo"

    def insert(self, scene):
        x, y, angle = add_ego(scene)
        libsumo.vehicle.moveToXY(EGO, "", -1, x, y, angle, 1)  # its own models on: onto its route's lane

    def next_pose(self, ego, scene, k, action):
        return ego  # SUMO moves it in the simulation step

    def command(self, ego):
        pass

    def observed(self, ego, k, gone):
        if gone:
            return ego  # it left the network: keep its last pose (reported as off-road)
        v = libsumo.vehicle
        x, y = v.getPosition(EGO)
        heading = float(net.sumo_angle_to_heading(v.getAngle(EGO)))
        speed = v.getSpeed(EGO)
        action = ego.action
        if k > 0:
            action = np.concatenate(kinematics.realised_actions([ego.speed, speed], [ego.heading, heading], FRAME_S))
        return EgoState(x, y, heading, speed, action)


DRIVERS: dict[str, type[Driver]] = {d.name: d for d in (PolicyDriver, ExpertDriver, SumoDriver)}
"""The env's ``driver`` strings and their classes."""


def make_strategy(value, registry: dict[str, type], base: type, option: str):
    """``value`` itself when it is a ``base``, else a new instance of the class ``registry`` names;
    ValueError naming the env parameter ``option`` otherwise (the envs' drivers and backgrounds)."""
    if isinstance(value, base):
        return value
    if isinstance(value, str) and value in registry:
        return registry[value]()
    article = "an" if base.__name__[0] in "AEIOU" else "a"
    raise ValueError(f"{option} must be one of {tuple(registry)} or {article} {base.__name__}, got {value!r}")


def make_driver(driver: str | Driver) -> Driver:
    """``driver`` itself, or a new instance of the class :data:`DRIVERS` names."""
    return make_strategy(driver, DRIVERS, Driver, "driver")
