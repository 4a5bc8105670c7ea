"""``ngsim-gail demo``: the project's main job on its embedded default data.

Stages, in order (later issues append expert extraction, training and evaluation):

1. ``synth``  - simulate 5 minutes of I-80-like traffic in SUMO and write it as raw NGSIM TXT with
   NGSIM's errors, plus the truth (:mod:`preprocessing.synth`);
2. ``clean``  - clean it into Parquet with a quality report and SUMO routes (:mod:`preprocessing.cli`);
3. ``routes`` - check that the real ``sumo`` binary loads the routes on the I-80 network.

Everything goes under ``--out``; ``demo-config.json`` records the seed and every setting.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from preprocessing.cli import do_clean
from preprocessing.errors import InputError, OutputExistsError
from preprocessing.outputs import refuse_existing, write_json
from preprocessing.pipeline import config_dict
from preprocessing.routes import check_routes
from preprocessing.steps import CleanConfig
from preprocessing.synth import SynthConfig, output_paths, synthesise


@dataclass(frozen=True)
class DemoConfig:
    """The embedded default: small enough for a couple of minutes on two cores."""

    seed: int = 0
    synth: SynthConfig = field(default_factory=lambda: SynthConfig(duration_s=300.0))
    clean: CleanConfig = field(default_factory=CleanConfig)


def run_demo(out: Path, cfg: DemoConfig, force: bool = False, progress: bool = True, log=print) -> dict:
    """Run the stages; returns the paths of what they wrote. Raises on bad input or failure."""
    out = Path(out)
    synth_cfg = SynthConfig(**{**asdict(cfg.synth), "seed": cfg.seed})
    # refuse before any stage runs, so that a run without --force changes nothing
    refuse_existing([out / "demo-config.json", out / "clean" / "clean-config.json",
                     *output_paths(out / "data", synth_cfg.period).values()], force)
    t0 = time.perf_counter()

    log(f"[1/3] synth: {synth_cfg.duration_s:.0f} s of I-80-like traffic in SUMO (seed {cfg.seed})")
    data = synthesise(out / "data", synth_cfg, force=force, progress=progress)

    log("[2/3] clean: trajectories, quality report, SUMO routes")
    cleaned = do_clean([data["raw"]], out / "clean", cfg.clean, force=force, progress=progress,
                       log=lambda m: log(f"      {m}"))
    (period, paths), = cleaned.items()

    log("[3/3] routes: loading them in sumo on sumo_networks/i80")
    problems = check_routes(paths["routes"])
    if problems:
        raise RuntimeError(f"sumo reported {len(problems)} route problem(s), first: {problems[0]}")
    log("      sumo loaded the routes without errors or route warnings")

    write_json(out / "demo-config.json", {"seed": cfg.seed, "synth": asdict(synth_cfg),
                                          "clean": config_dict(cfg.clean)})
    log(f"done in {time.perf_counter() - t0:.0f} s. Outputs:")
    results = {"raw": data["raw"], "truth": data["truth"], "cleaned": paths["parquet"],
               "report": paths["report"] / "report.md", "routes": paths["routes"],
               "config": out / "demo-config.json"}
    for name, path in results.items():
        log(f"  {name:8s} {path}")
    return results


def _run(args) -> int:
    try:
        run_demo(args.out, DemoConfig(seed=args.seed), force=args.force, progress=not args.quiet)
    except (InputError, OutputExistsError) as exc:
        print(f"ngsim-gail demo: error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:
        print(f"ngsim-gail demo: failed: {exc}", file=sys.stderr)
        return 1
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "demo", help="run the main job on embedded synthetic I-80 data",
        description="Synthesise I-80-like NGSIM data with SUMO, clean it, write the quality report "
                    "and SUMO routes, and check that sumo loads the routes.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--out", type=Path, required=True, help="output folder, e.g. runs/demo")
    p.add_argument("--seed", type=int, default=0, help="seed of the simulation and the corruption")
    p.add_argument("--force", action="store_true", help="overwrite the outputs of an earlier run")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=_run)


__all__ = ["DemoConfig", "register", "run_demo"]
