"""What both I-80 envs (``NgsimI80-v0`` and ``NgsimI80Parallel-v0``) set up alike: the data, the
lane map, the beams, the spaces, the SUMO session and the per-episode FCD path."""

from __future__ import annotations

import libsumo

from . import geometry, kinematics
from .features import feature_index
from .lanes import lane_map
from .observation import MERGE_HORIZON_S, observation_space
from .replay import SimulationError
from .safety import make_safety
from .scene import MAX_OFFROAD_M, Trajectories
from .sumo import SumoSession


class I80Setup:
    """Mixin of the two envs: :meth:`_setup` checks and stores the shared parameters (documented on
    :class:`~ngsim_gail.envs.env.NgsimI80Env`)."""

    def _setup(self, trajectories, horizon: int, n_beams: int, max_range_m: float, fcd_output, render_mode,
               net_file, sumo_options, accel_bounds_mps2, turn_rate_bounds_radps, terminate_on_flags,
               safety=None) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if int(horizon) < 1:
            raise ValueError(f"horizon must be at least 1 step, got {horizon}")
        self.traj = trajectories if isinstance(trajectories, Trajectories) else Trajectories(trajectories)
        self.horizon = int(horizon)
        self.n_beams, self.max_range_m = int(n_beams), float(max_range_m)
        self.fcd_output = None if fcd_output is None else str(fcd_output)
        self.render_mode = render_mode
        self.net_file = str(net_file)
        self.sumo_options = list(sumo_options or [])
        self.terminate_on_flags = bool(terminate_on_flags)
        self.safety = make_safety(safety)
        self._reads_side = bool(getattr(self.safety, "reads_side_neighbours", False))
        # how far ahead a vehicle changing into an agent's lane is seen merging: the bound's look-ahead,
        # and its own for the other agents that it bounds too (the multi-agent env's)
        self._merge_horizon_s = float(getattr(self.safety, "merge_horizon_s", MERGE_HORIZON_S))
        self._bounded_merge_horizon_s = float(getattr(self.safety, "horizon_for_agents_s", self._merge_horizon_s))
        self.lanes = lane_map(self.net_file)
        self.lanes.near_road(0.0, 0.0, MAX_OFFROAD_M)  # builds the off-road rasters now, not in a reset
        self.lanes.onto_road(0.0, 0.0)
        self.beam_rel = geometry.beam_angles(self.n_beams)
        self.feature_index = feature_index(self.n_beams)
        self._obs_space = observation_space(self.feature_index, self.max_range_m)
        self._act_space = kinematics.action_space(accel_bounds_mps2, turn_rate_bounds_radps)
        self._action_bounds = (self._act_space.low.tolist(), self._act_space.high.tolist())
        self._sumo = SumoSession()
        self._ready = False   # an episode is running and may be stepped
        self._episode = -1

    def _next_fcd_path(self) -> str | None:
        """The FCD file of the episode starting now (``{episode}`` in ``fcd_output`` numbers them)."""
        self._episode += 1
        if self.fcd_output is None:
            return None
        return self.fcd_output.format(episode=self._episode) if "{episode}" in self.fcd_output else self.fcd_output

    def _check_steppable(self) -> None:
        """RuntimeError unless an episode is running and this env still holds the process's libsumo."""
        if not self._ready:
            raise RuntimeError("call reset() before step() (after an episode ended or an error)")
        if not self._sumo.running:
            self._ready = False
            raise RuntimeError("another env in this process took over libsumo (one simulation per process); "
                               "call reset() to take it back, or run envs in separate processes (gymnasium "
                               "AsyncVectorEnv, or the core's multi-agent workers)")

    def _step_sumo(self, scene, t: float, expected: int) -> int:
        """Step SUMO to data time ``t`` (s) and check it: no teleport, and ``expected`` vehicles less
        those that arrived (left the network, added to ``self._arrived``). Stores SUMO's vehicle count
        in ``self._count`` and returns how many vehicles are missing (0 when all is well)."""
        try:
            libsumo.simulationStep()
        except libsumo.TraCIException as exc:
            raise SimulationError(f"scene {scene.name}: SUMO failed in the step to t={t:.1f} s: {exc}") from exc
        sim = libsumo.simulation
        if sim.getStartingTeleportNumber():
            raise SimulationError(f"scene {scene.name}: SUMO teleported {list(sim.getStartingTeleportIDList())} "
                                  f"at t={t:.1f} s")
        arrived = sim.getArrivedNumber()
        if arrived:
            self._arrived.update(sim.getArrivedIDList())
        self._count = libsumo.vehicle.getIDCount()
        return expected - arrived - self._count
