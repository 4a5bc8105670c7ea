"""Which recorded vehicles a study uses: eligibility, a seeded train/test split by vehicle id,
and clear errors for egos that are absent or recorded too briefly.

Every episode of this package starts at the ego's first recorded frame and lasts ``horizon``
steps of 0.1 s, so a vehicle is *eligible* when its recording is complete (no missing frames),
covers ``horizon + 1`` frames and starts on a drivable lane.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

import sumo_networks as net
from ngsim_gail import envs
from ngsim_gail.base.errors import BadInputError
from ngsim_gail.core.rollout import same_env
from ngsim_gail.envs.lanes import lane_map
from ngsim_gail.envs.scene import SceneError, Trajectories, eligible_egos
from ngsim_gail.envs.scene import check_egos as scene_check_egos

SETS = ("train", "test", "all")

ENV_ID = f"ngsim_gail.envs:{envs.ENV_ID}"
"""The env id the NGSIM layer gives the core (``module:Id``: each worker process imports
``ngsim_gail.envs``, which registers ``NgsimI80-v0``); expert files and checkpoints carry it."""
PARALLEL_ENV_ID = f"ngsim_gail.envs:{envs.PARALLEL_ENV_ID}"
"""The multi-agent env's id for the core (``NgsimI80Parallel-v0``; its expert data is ``ENV_ID``'s)."""


def log_range_inputs(n_beams: int = 20) -> tuple[int, ...]:
    """The observation indices of the beam ranges and of the distance to the lane's end, which
    ``--log-ranges`` hands the core as its ``log_inputs``: the policy and the discriminator then
    see their logs. A leader 3 m ahead and one 9 m ahead (the closest the recorded drivers come)
    lie 0.2 std apart in the range itself, whose std (28 m) the empty beams at 100 m set; their
    logs lie 1.4 std apart. The lane's end is nearly always at its clip (100 m), and its log
    spreads the last metres before an end the same way."""
    fi = envs.feature_index(n_beams)
    beams = fi["beam_range"]
    return tuple(range(beams.start, beams.stop)) + (fi["lane_end_m"].start,)


def is_ngsim_env(env_id: str) -> bool:
    """Whether ``env_id`` names ``NgsimI80-v0`` (with or without its module)."""
    return same_env(env_id, ENV_ID)


class NgsimInputError(BadInputError):
    """Bad input to the NGSIM study (names the file, vehicle or field and what was expected)."""


def load_trajectories(source: str | Path | pd.DataFrame | Trajectories) -> Trajectories:
    """The env's checked trajectory table (raises :class:`NgsimInputError` on bad files)."""
    if isinstance(source, Trajectories):
        return source
    try:
        return Trajectories(source)
    except SceneError as exc:
        raise NgsimInputError(str(exc)) from exc


def eligible_vehicles(traj: Trajectories, horizon: int) -> np.ndarray:
    """Sorted ids of the vehicles whose first ``horizon`` steps can be replayed."""
    return eligible_egos(traj, lane_map(str(net.I80_NET)), horizon)


def check_egos(traj: Trajectories, ego_ids, horizon: int) -> list[int]:
    """``ego_ids`` as ints, or :class:`NgsimInputError` naming the first id that is absent or too
    short for ``horizon`` steps (:func:`ngsim_gail.envs.scene.check_egos`)."""
    try:
        return scene_check_egos(traj, lane_map(str(net.I80_NET)), ego_ids, horizon)
    except SceneError as exc:
        raise NgsimInputError(str(exc)) from exc


def window_start_s(traj: Trajectories, ego_id: int, t_start_s: float | None = None) -> float:
    """Data time (s) at which the episode of ``ego_id`` starts: ``t_start_s`` when given, else the
    ego's first recorded frame (how every episode of this package is cut)."""
    if t_start_s is not None:
        return float(t_start_s)
    return traj.time_of(int(traj.first_frame.loc[int(ego_id)]))


@dataclass(frozen=True)
class Split:
    """A seeded split of the eligible vehicles by id (``test_fraction`` of them held out)."""

    train: tuple[int, ...]
    test: tuple[int, ...]
    seed: int
    test_fraction: float

    def ids(self, which: str, limit: int | None = None) -> list[int]:
        if which not in SETS:
            raise NgsimInputError(f"vehicle set must be one of {SETS}, got {which!r}")
        ids = {"train": self.train, "test": self.test, "all": self.train + self.test}[which]
        return list(ids if limit is None else ids[:int(limit)])

    def to_dict(self) -> dict:
        return {"seed": self.seed, "test_fraction": self.test_fraction,
                "train": list(self.train), "test": list(self.test)}


def covering_ids(traj: Trajectories, ids, steps: int, limit: int | None = None) -> tuple[list[int], list[int]]:
    """The first ``limit`` (all when None) of ``ids``, in order, whose recording covers ``steps``
    steps from its first frame, and the ids passed over on the way (a warm-up before the horizon
    needs longer recordings than the split asked for)."""
    long_enough = set(eligible_vehicles(traj, steps).tolist())
    kept, passed_over = [], []
    for ego in ids:
        if limit is not None and len(kept) == int(limit):
            break
        (kept if ego in long_enough else passed_over).append(int(ego))
    return kept, passed_over


def split_vehicles(traj: Trajectories, horizon: int, seed: int, test_fraction: float = 0.2) -> Split:
    """Shuffle the eligible vehicles with ``seed`` and hold out ``test_fraction`` of them."""
    if not 0.0 < test_fraction < 1.0:
        raise NgsimInputError(f"test fraction must lie in (0, 1), got {test_fraction}")
    ids = eligible_vehicles(traj, horizon)
    if len(ids) < 2:
        raise NgsimInputError(f"{traj.name}: {len(ids)} vehicle(s) cover {horizon} steps from their first "
                              "frame; a train/test split needs at least 2")
    perm = np.random.default_rng(seed).permutation(ids)
    n_test = max(1, int(round(test_fraction * len(ids))))
    return Split(tuple(int(i) for i in perm[n_test:]), tuple(int(i) for i in perm[:n_test]),
                 int(seed), float(test_fraction))
