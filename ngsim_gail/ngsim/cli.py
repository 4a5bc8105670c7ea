"""``ngsim-gail ngsim {extract,train,evaluate,thesis,study}``: the driver-imitation study.

    ngsim-gail ngsim extract  --trajectories clean.parquet --set train --out runs/experts.npz
    ngsim-gail ngsim train    --trajectories clean.parquet --expert runs/experts.npz --algo wgail-gp
    ngsim-gail ngsim evaluate --trajectories clean.parquet --policy wgail-gp=runs/train/checkpoint.pt \\
                              --bc runs/bc.pt --out runs/eval
    ngsim-gail ngsim thesis   --trajectories clean.parquet --out runs/thesis
    ngsim-gail ngsim study    --out runs/study            (synthetic I-80 data; --ngsim FILE... for real)

Vehicles are split into train and test by id with ``--seed`` and ``--test-fraction`` (the same
flags give the same split in every command). Exit codes: 0 done, 2 bad input, 1 other failure.
"""

from __future__ import annotations

import argparse
import sys

from ngsim_gail.core.checkpoint import CheckpointError
from ngsim_gail.core.config import ConfigError
from ngsim_gail.core.expert_data import ExpertDataError
from ngsim_gail.core.trainer import RunDirError, TrainingDiverged
from ngsim_gail.envs import SceneError, SimulationError, SumoStartError

from .data import SETS, NgsimInputError, load_trajectories, split_vehicles

BAD_INPUT = (NgsimInputError, SceneError, ExpertDataError, CheckpointError, ConfigError, RunDirError,
             FileExistsError, FileNotFoundError)
FAILURE = (SimulationError, SumoStartError, TrainingDiverged)


def _guarded(fn):
    def run(args: argparse.Namespace) -> int:
        try:
            return int(fn(args) or 0)
        except BAD_INPUT as exc:
            print(f"ngsim-gail ngsim {args.ngsim_command}: {exc}", file=sys.stderr)
            return 2
        except FAILURE as exc:
            print(f"ngsim-gail ngsim {args.ngsim_command}: {exc}", file=sys.stderr)
            return 1
    return run


def chosen_egos(args: argparse.Namespace, traj, which: str) -> list[int]:
    """Ego ids from ``--egos`` or from the seeded split (``--set``, ``--max-vehicles``)."""
    if getattr(args, "egos", None):
        try:
            return [int(v) for v in args.egos.split(",") if v.strip()]
        except ValueError as exc:
            raise NgsimInputError(f"--egos expects comma-separated vehicle ids, got {args.egos!r}") from exc
    split = split_vehicles(traj, args.horizon, args.seed, args.test_fraction)
    return split.ids(which, args.max_vehicles)


def _add_common(p: argparse.ArgumentParser, default_set: str | None) -> None:
    p.add_argument("--trajectories", required=True, help="cleaned-trajectory Parquet file")
    p.add_argument("--seed", type=int, default=0, help="seed of the split, SUMO and learning (default 0)")
    p.add_argument("--test-fraction", type=float, default=0.2, help="share of vehicles held out (default 0.2)")
    p.add_argument("--horizon", type=int, default=100, help="steps of 0.1 s per episode (default 100)")
    p.add_argument("--background", choices=("replay", "reactive"), default="replay")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    if default_set is not None:
        p.add_argument("--set", dest="vehicle_set", choices=SETS, default=default_set,
                       help=f"which vehicles of the split (default {default_set})")
        p.add_argument("--egos", help="comma-separated vehicle ids instead of --set")
        p.add_argument("--max-vehicles", type=int, default=None, help="use only the first N of the set")


@_guarded
def _cmd_extract(args: argparse.Namespace) -> int:
    from .extract import extract_experts, sidecar

    traj = load_trajectories(args.trajectories)
    ids = chosen_egos(args, traj, args.vehicle_set)
    data = extract_experts(traj, ids, args.out, args.horizon, args.background, args.seed, args.force)
    print(f"extract: {data.num_episodes} vehicles, {len(data.observations)} (observation, action) pairs "
          f"of {data.obs_shape[0]} features -> {args.out} (record {sidecar(args.out)})")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``ngsim`` command group."""
    top = subparsers.add_parser("ngsim", help="driver imitation on NGSIM I-80 (extract, train, evaluate, "
                                "thesis, study)", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = top.add_subparsers(dest="ngsim_command", metavar="COMMAND")
    top.set_defaults(func=lambda args: (top.print_help(), 2)[1])

    p = sub.add_parser("extract", help="replay recorded vehicles in expert mode and write expert data")
    _add_common(p, "train")
    p.add_argument("--out", required=True, help="expert file to write (.npz, the core's format)")
    p.set_defaults(func=_cmd_extract)
