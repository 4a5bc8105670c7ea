"""``ngsim-gail demo``: the project's main job (:mod:`ngsim_gail.ngsim.demo`) on its embedded data."""

from __future__ import annotations

import argparse
from pathlib import Path

from ngsim_gail.base.guard import seed
from ngsim_gail.ngsim.demo import DemoConfig, run_demo


def _run(args: argparse.Namespace) -> int:
    run_demo(args.out, DemoConfig(seed=args.seed), force=args.force, progress=not args.quiet)
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "demo", help="run the main job on embedded synthetic I-80 data",
        description="Synthesise I-80-like NGSIM data with SUMO, clean it, write the quality report "
                    "and SUMO routes, check that sumo loads them, then extract expert driving, fit "
                    "behavioural cloning, train WGAIL-GP in SUMO with 50 policy-driven vehicles "
                    "per window and evaluate it against baselines on held-out vehicles, alone and "
                    "with every vehicle driven (report, plots, FCD files). About 10 minutes alone "
                    "on two cores, up to 1.7 times that on a slow or shared host.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--out", type=Path, required=True, help="output folder, e.g. runs/demo")
    p.add_argument("--seed", type=seed, default=0, help="seed of the simulation and the corruption")
    p.add_argument("--force", action="store_true", help="overwrite the outputs of an earlier run")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=_run)
