"""``ngsim-preprocess``: synthesise, clean and report NGSIM I-80 trajectories.

Exit codes: 0 success, 2 bad input (one line on stderr naming file, line, field and what was
expected) or an output that exists without ``--force``, 1 any other failure.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

from ngsim_gail.base.errors import BadInputError
from ngsim_gail.base.guard import Parser, non_negative_int, positive_float, positive_int, run_command, seed
from preprocessing.jobs import clean_files, report_files
from preprocessing.ngsim_io import PERIOD_EXPECTED, check_period_label
from preprocessing.pipeline import REQUIRED_STEPS, STEPS
from preprocessing.smoothing import SMOOTHERS, SmootherConfig
from preprocessing.steps import CleanConfig
from preprocessing.synth import SynthConfig, synthesise

PROG = "ngsim-preprocess"

EPILOG = """examples:
  ngsim-preprocess synth --out data/synth                      # one 15-min I-80-like period
  ngsim-preprocess clean data/synth/trajectories-0400-0415.txt --out data/clean
  ngsim-preprocess clean trajectories-0400-0415.csv.gz --smoother savgol --skip repair --out x
  ngsim-preprocess clean Next_Generation_Simulation_*.csv --period 0500-0515 --out data/clean
  ngsim-preprocess report data/synth/trajectories-0400-0415.txt --cleaned data/clean --out rep

outputs of clean (per period P): trajectories-P.parquet (schema: ngsim_gail/base/schema.py),
routes-P.rou.xml (SUMO), report-P/ (report.json, report.md, PNG plots), clean-config.json
"""

def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog=PROG, formatter_class=argparse.RawDescriptionHelpFormatter, epilog=EPILOG,
        description="Turn NGSIM I-80 trajectory files (raw TXT, official CSV or the portal's combined "
                    "CSV; plain, gzip or zip) into clean trajectories (Parquet), a quality report and "
                    "SUMO routes. Without the download, 'synth' makes I-80-like data with SUMO.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    s = sub.add_parser("synth", help="simulate I-80-like traffic in SUMO and write it as raw NGSIM TXT",
                       description="Simulate traffic on sumo_networks/i80 (on-ramp demand, lane changes, "
                                   "a downstream bottleneck), write it in the raw 18-column TXT layout with "
                                   "NGSIM's errors added, plus the uncorrupted truth (TXT and Parquet).")
    s.add_argument("--out", type=Path, required=True, help="output folder")
    s.add_argument("--duration-s", type=positive_float, default=SynthConfig.duration_s,
                   help="recorded seconds (default 900 = one NGSIM period, about 1.2 million rows)")
    s.add_argument("--seed", type=seed, default=0, help="seed of the simulation and the corruption")
    s.add_argument("--period", type=period_label, default=SynthConfig.period,
                   help="period label the timestamps get (default 0400-0415)")
    s.add_argument("--force", action="store_true", help="overwrite existing outputs")
    s.add_argument("--quiet", action="store_true", help="no progress bars")
    s.set_defaults(func=_synth)

    c = sub.add_parser("clean", help="clean NGSIM files into Parquet, a report and SUMO routes",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter,
                       description="Clean each I-80 period found in INPUT (recognised from Global_Time) "
                                   "with a pipeline of steps: " + ", ".join(STEPS) + ".")
    c.add_argument("inputs", nargs="+", type=Path, metavar="INPUT",
                   help="NGSIM files: raw TXT, official CSV or combined portal CSV; plain, .gz or .zip")
    c.add_argument("--out", type=Path, required=True, help="output folder")
    c.add_argument("--period", type=period_label,
                   help="clean only this period, e.g. 0400-0415; every period found when omitted")
    c.add_argument("--smoother", choices=SMOOTHERS, default=CleanConfig().smoother.method,
                   help="position smoother (see docs/preprocessing.md)")
    c.add_argument("--lq-width-s", type=positive_float, default=SmootherConfig.lq_width_s,
                   help="local_quadratic: std of the Gaussian weights, s")
    c.add_argument("--sema-width-s", type=positive_float, default=SmootherConfig.sema_width_s,
                   help="sema: Thiemann et al.'s T, s")
    c.add_argument("--sema-passes", type=positive_int, default=SmootherConfig.sema_passes, help="sema: passes")
    c.add_argument("--savgol-window", type=int, default=SmootherConfig.savgol_window,
                   help="savgol: window, frames (odd)")
    c.add_argument("--savgol-order", type=int, default=SmootherConfig.savgol_order, help="savgol: order")
    c.add_argument("--butter-cutoff-hz", type=positive_float, default=SmootherConfig.butter_cutoff_hz,
                   help="butterworth: cut-off frequency, Hz")
    c.add_argument("--skip", action="append", default=[], metavar="STEP",
                   choices=[s for s in STEPS if s not in REQUIRED_STEPS],
                   help="switch a step off (repeatable); one of: "
                        + ", ".join(s for s in STEPS if s not in REQUIRED_STEPS))
    c.add_argument("--min-frames", type=non_negative_int, default=CleanConfig.min_frames,
                   help="drop trajectories shorter than this many 0.1-s frames (default 0: keep every "
                        "vehicle; short ones are flagged by n_frames and stay background traffic)")
    c.add_argument("--split-gap-frames", type=positive_int, default=CleanConfig.split_gap_frames,
                   help="split a Vehicle_ID where its frames jump by more than this")
    c.add_argument("--no-report", action="store_true", help="do not write the quality report")
    c.add_argument("--no-routes", action="store_true", help="do not write SUMO routes")
    c.add_argument("--force", action="store_true", help="overwrite existing outputs")
    c.add_argument("--quiet", action="store_true", help="no progress bars")
    c.set_defaults(func=_clean)

    r = sub.add_parser("report", help="raw-versus-cleaned quality report (JSON, Markdown, PNG)",
                       description="Compare INPUT (raw NGSIM files) with the cleaned Parquet files in "
                                   "--cleaned, period by period.")
    r.add_argument("inputs", nargs="+", type=Path, metavar="INPUT", help="the raw NGSIM files that were cleaned")
    r.add_argument("--cleaned", type=Path, required=True, help="folder written by 'clean'")
    r.add_argument("--out", type=Path, help="output folder (default: the --cleaned folder)")
    r.add_argument("--period", type=period_label, help="only this period")
    r.add_argument("--force", action="store_true", help="overwrite existing report files")
    r.set_defaults(func=_report)
    return parser


def period_label(text: str) -> str:
    """argparse type: an NGSIM period label (see :func:`preprocessing.ngsim_io.check_period_label`)."""
    try:
        return check_period_label(text)
    except BadInputError:
        raise argparse.ArgumentTypeError(f"expected {PERIOD_EXPECTED}, got {text!r}") from None


def _synth(args) -> int:
    cfg = SynthConfig(duration_s=args.duration_s, seed=args.seed, period=args.period)
    paths = synthesise(args.out, cfg, force=args.force, progress=not args.quiet)
    for name, path in paths.items():
        print(f"{name}: {path}")
    return 0


def _clean(args) -> int:
    base = CleanConfig()
    smoother = replace(base.smoother, method=args.smoother, lq_width_s=args.lq_width_s,
                       sema_width_s=args.sema_width_s,
                       sema_passes=args.sema_passes, savgol_window=args.savgol_window,
                       savgol_order=args.savgol_order, butter_cutoff_hz=args.butter_cutoff_hz)
    cfg = replace(base, smoother=smoother, min_frames=args.min_frames, split_gap_frames=args.split_gap_frames)
    clean_files(args.inputs, args.out, cfg, tuple(args.skip), args.period, args.force,
             report=not args.no_report, routes=not args.no_routes, progress=not args.quiet)
    return 0


def _report(args) -> int:
    report_files(args.inputs, args.cleaned, args.out, args.period, args.force)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    return run_command(parser, argv)


if __name__ == "__main__":
    sys.exit(main())
