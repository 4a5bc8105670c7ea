"""A scene's background vehicles in libsumo, step by step: the bare replay.

Both the environment and the benchmark's baseline call these functions, so the benchmark's
"bare libsumo replay" is exactly the env's own SUMO work without the ego, features and checks.
"""

from __future__ import annotations

import libsumo

import sumo_networks as net
from ngsim_gail.base.errors import RunFailedError

from .scene import Scene

REPLAY_ROUTE = f"from_{net.EDGE_UP}"
"""Route given to replayed vehicles (``moveToXY`` with ``keepRoute=2`` ignores it)."""


REPLAY_ACTION_STEP_S = 1.0
"""SUMO action step length of replayed vehicles, s (their decisions are never used)."""


class SimulationError(RunFailedError):
    """SUMO misbehaved during a scene (failed placement, teleport, vanished vehicle); the message
    names the scene, vehicle and time. Call ``reset()`` to start a new episode."""


def route_from(edge: str) -> list[str]:
    """The edges from ``edge`` to the network's end."""
    if edge == net.EDGE_RAMP:
        return list(net.ROUTE_RAMP)
    route = list(net.ROUTE_MAINLINE)
    return route[route.index(edge):]


AGENT_TYPE = "agent"
"""SUMO vehicle type of the driven vehicles (the single ego, the multi-agent env's agents): a copy of
SUMO's default type, coloured red, so FCD rows tell them from the replayed traffic."""
AGENT_COLOUR = (230, 57, 53, 255)


def add_routes() -> None:
    """Define ``from_<edge>`` routes for every edge and the :data:`AGENT_TYPE` vehicle type (after
    each SUMO load)."""
    for edge in (net.EDGE_RAMP, net.EDGE_UP, net.EDGE_MERGE, net.EDGE_MAIN, net.EDGE_DOWN):
        libsumo.route.add(f"from_{edge}", route_from(edge))
    libsumo.vehicletype.copy("DEFAULT_VEHTYPE", AGENT_TYPE)
    libsumo.vehicletype.setColor(AGENT_TYPE, AGENT_COLOUR)


def _failed(scene: Scene, k: int, vid: str, exc: Exception) -> SimulationError:
    return SimulationError(f"scene {scene.name}: SUMO failed on vehicle {vid} at "
                           f"t={scene.time_of(k):.1f} s: {exc}")


def replay_step(scene: Scene, k: int) -> int:
    """Remove the vehicles gone since step ``k - 1``, add those appearing at step ``k``
    (speed and lane-change models off, decisions once a second) and place every vehicle of step
    ``k`` exactly at its recorded pose. Returns the change in SUMO's vehicle count once the next
    simulation step has run."""
    v = libsumo.vehicle
    bg = scene.bg
    ids = bg.ids
    vid = "?"
    try:
        for vid in bg.leave[k]:
            v.remove(vid)
        for r in bg.enter[k]:
            vid = ids[r]
            v.add(vid, REPLAY_ROUTE, depart="now", departSpeed=f"{max(bg.speed[r], 0.0):.3f}")
            v.setLength(vid, bg.length[r])
            v.setWidth(vid, bg.width[r])
            v.setSpeedMode(vid, 0)
            v.setLaneChangeMode(vid, 0)
            # its own driving decisions are overridden every step: let SUMO make them once a
            # second instead of every 0.1 s (cuts SUMO's step time about threefold)
            v.setActionStepLength(vid, REPLAY_ACTION_STEP_S)
        rows = bg.step_rows[k]
        move = v.moveToXY
        for vid, x, y, a in zip(ids[rows], bg.sumo_xs[rows], bg.sumo_ys[rows], bg.angle_deg[rows]):
            move(vid, "", -1, x, y, a, 2)
    except libsumo.TraCIException as exc:
        raise _failed(scene, k, vid, exc) from exc
    return len(bg.enter[k]) - len(bg.leave[k])


def reactive_step(scene: Scene, k: int) -> int:
    """Insert the vehicles appearing at step ``k`` at their recorded lane position and speed
    and leave them to SUMO's models. Returns the change in SUMO's vehicle count."""
    v = libsumo.vehicle
    bg = scene.bg
    vid = "?"
    try:
        for r in bg.enter[k]:
            vid = bg.ids[r]
            x, y = float(bg.x[r]), float(bg.y[r])
            v.add(vid, f"from_{net.edge_at(x, int(bg.lane[r]))}", depart="now",
                  departSpeed=f"{max(bg.speed[r], 0.0):.3f}")
            v.setLength(vid, bg.length[r])
            v.setWidth(vid, bg.width[r])
            v.moveToXY(vid, "", -1, x, y, bg.angle_deg[r], 1)  # onto its route's lane
    except libsumo.TraCIException as exc:
        raise _failed(scene, k, vid, exc) from exc
    return len(bg.enter[k])
