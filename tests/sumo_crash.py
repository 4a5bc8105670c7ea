"""A driver that really crashes SUMO, for the tests of the crash isolation (imported by name in
the worker processes, so it lives in a module of its own).

libsumo 1.28 segfaults in ``simulationStep`` with FCD output on after ``moveToXY(keepRoute=2)``
has put a vehicle that was just added (not yet in the network) beside the road: the shared real
crash scene's shoulder vehicle 254 at its entry. The env never does that (``LaneMap.onto_road``);
this driver makes the raw calls itself.
"""

from __future__ import annotations

import libsumo

from ngsim_gail.envs.drivers import Driver, make_driver
from ngsim_gail.envs.replay import REPLAY_ROUTE

BESIDE_THE_ROAD = (400.0, -23.8)
"""A point 1.84 m right of lane 6 on I-80 (network frame, m)."""


class SegfaultingDriver(Driver):
    """The env's driver ``inner`` (``policy``, ``expert`` or ``sumo``), except that in the episodes
    of ego ``ego_id`` it adds a vehicle at step ``at_step`` and moves it beside the road: SUMO
    crashes in that step's simulation step (with FCD output on)."""

    def __init__(self, ego_id: int, inner: str = "policy", at_step: int = 3):
        self.ego_id, self.at_step = int(ego_id), int(at_step)
        self.inner = make_driver(inner)
        self.name = self.inner.name
        self._crash = False

    def insert(self, scene):
        self.inner.insert(scene)

    def next_pose(self, ego, scene, k, action):
        self._crash = scene.ego_id == self.ego_id and k == self.at_step
        return self.inner.next_pose(ego, scene, k, action)

    def command(self, ego):
        self.inner.command(ego)
        if self._crash:
            libsumo.vehicle.add("crash", REPLAY_ROUTE, depart="now")
            libsumo.vehicle.moveToXY("crash", "", -1, *BESIDE_THE_ROAD, 90.0, 2)

    def observed(self, ego, k, gone):
        return self.inner.observed(ego, k, gone)


class CrashingRolloutRunner:
    """``ngsim-gail rollout``'s runner with :class:`SegfaultingDriver` (around the expert driver)
    for ego ``crash_ego``: SUMO crashes in every attempt of that ego's rollout."""

    crash_ego = 242

    def __init__(self, trajectories, horizon, driver, background, fcd_output, deterministic, safety=None):
        from ngsim_gail.envs.env import NgsimI80Env
        self.env = NgsimI80Env(trajectories, horizon=horizon, driver=SegfaultingDriver(self.crash_ego, "expert"),
                               background=background, fcd_output=fcd_output)
        self.policy = None

    def __call__(self, seed, ego_id, t_start_s):
        from ngsim_gail.envs.episode import drive_episode
        return drive_episode(self.env, self.policy, seed, ego_id=ego_id, t_start_s=t_start_s)

    def close(self):
        self.env.close()
