"""``ngsim-preprocess``: synthesise, clean and report NGSIM I-80 trajectories.

Exit codes: 0 success, 2 bad input (one line on stderr naming file, line, field and what was
expected) or an output that exists without ``--force``, 1 any other failure.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from .errors import InputError, OutputExistsError
from .ngsim_io import read_ngsim
from .outputs import atomic_path, json_default, refuse_existing, staged_dir, write_json
from .pipeline import REQUIRED_STEPS, STEPS, clean_periods, config_dict
from .quality import REPORT_FILES, build_report, load_steps, write_report
from .routes import check_routes, write_routes
from .smoothing import SMOOTHERS, SmootherConfig
from .steps import CleanConfig
from .synth import SynthConfig, synthesise

EPILOG = """examples:
  ngsim-preprocess synth --out data/synth                      # one 15-min I-80-like period
  ngsim-preprocess clean data/synth/trajectories-0400-0415.txt --out data/clean
  ngsim-preprocess clean trajectories-0400-0415.csv.gz --smoother savgol --skip repair --out x
  ngsim-preprocess clean Next_Generation_Simulation_*.csv --period 0500-0515 --out data/clean
  ngsim-preprocess report data/synth/trajectories-0400-0415.txt --cleaned data/clean --out rep

outputs of clean (per period P): trajectories-P.parquet (schema: preprocessing/schema.py),
routes-P.rou.xml (SUMO), report-P/ (report.json, report.md, PNG plots), clean-config.json
"""


def parquet_path(out_dir: Path, period: str) -> Path:
    return Path(out_dir) / f"trajectories-{period}.parquet"


def routes_path(out_dir: Path, period: str) -> Path:
    return Path(out_dir) / f"routes-{period}.rou.xml"


def report_dir(out_dir: Path, period: str) -> Path:
    return Path(out_dir) / f"report-{period}"


def write_parquet(cleaned, path: Path, steps: list[dict], config: dict) -> None:
    table = pa.Table.from_pandas(cleaned, preserve_index=False)
    meta = dict(table.schema.metadata or {})
    meta[b"ngsim_gail.steps"] = json.dumps(steps, default=json_default).encode()
    meta[b"ngsim_gail.config"] = json.dumps(config, default=json_default).encode()
    with atomic_path(path) as tmp:
        pq.write_table(table.replace_schema_metadata(meta), tmp)


def do_clean(inputs: list[Path], out_dir: Path, cfg: CleanConfig, skip: tuple[str, ...] = (),
             period: str | None = None, force: bool = False, report: bool = True, routes: bool = True,
             progress: bool = True, log=print) -> dict[str, dict[str, Path]]:
    """Read, clean and write every period of ``inputs``; returns the written paths per period."""
    out_dir = Path(out_dir)
    t0 = time.perf_counter()
    raw = read_ngsim(inputs, period, progress=progress)
    if raw.empty:
        raise InputError(inputs[0], f"rows of period {period}" if period else "I-80 rows", got="none")
    periods = sorted(raw["period"].unique())
    targets = {p: {"parquet": parquet_path(out_dir, p)} for p in periods}
    for p in periods:
        if routes:
            targets[p]["routes"] = routes_path(out_dir, p)
        if report:
            targets[p]["report"] = report_dir(out_dir, p)
    refuse_existing([out_dir / "clean-config.json"] + [
        report_dir(out_dir, p) / f for p in periods if report for f in REPORT_FILES] + [
        path for t in targets.values() for k, path in t.items() if k != "report"], force)
    log(f"read {len(raw):,} rows from {len(inputs)} file(s) in {time.perf_counter() - t0:.1f} s; "
        f"periods: {', '.join(periods)}")
    config = {"inputs": [str(p) for p in inputs], "period": period, **config_dict(cfg, skip)}
    results = clean_periods(raw, cfg, skip, progress)
    with staged_dir(out_dir) as stage:  # all outputs appear together, or none
        for p, (cleaned, steps) in results.items():
            raw_p = raw[(raw["period"] == p).to_numpy()]
            write_parquet(cleaned, parquet_path(stage, p), steps, config)
            if routes:
                write_routes(cleaned, routes_path(stage, p))
            if report:
                write_report(build_report(raw_p, cleaned, steps, p, config), raw_p, cleaned, report_dir(stage, p))
            log(f"period {p}: {len(raw_p):,} raw rows -> {len(cleaned):,} cleaned rows, "
                f"{cleaned['vehicle_id'].nunique():,} trajectories")
        write_json(stage / "clean-config.json", config)
    log(f"cleaned in {time.perf_counter() - t0:.1f} s; outputs in {out_dir}")
    return targets


def do_report(inputs: list[Path], cleaned_dir: Path, out_dir: Path | None, period: str | None,
              force: bool, log=print) -> list[Path]:
    """Raw-versus-cleaned report for each period found in both ``inputs`` and ``cleaned_dir``."""
    import pandas as pd
    raw = read_ngsim(inputs, period)
    written = []
    for p in sorted(raw["period"].unique()):
        path = parquet_path(cleaned_dir, p)
        if not path.exists():
            raise InputError(path, f"the cleaned Parquet of period {p}", got="no such file")
        target = Path(out_dir) / f"report-{p}" if out_dir else report_dir(cleaned_dir, p)
        refuse_existing([target / f for f in REPORT_FILES], force)
        cleaned = pd.read_parquet(path)
        raw_p = raw[(raw["period"] == p).to_numpy()]
        written += write_report(build_report(raw_p, cleaned, load_steps(path), p), raw_p, cleaned, target)
        log(f"report for {p}: {target}")
    return written


# ----------------------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ngsim-preprocess", formatter_class=argparse.RawDescriptionHelpFormatter, epilog=EPILOG,
        description="Turn NGSIM I-80 trajectory files (raw TXT, official CSV or the portal's combined "
                    "CSV; plain, gzip or zip) into clean trajectories (Parquet), a quality report and "
                    "SUMO routes. Without the download, 'synth' makes I-80-like data with SUMO.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    s = sub.add_parser("synth", help="simulate I-80-like traffic in SUMO and write it as raw NGSIM TXT",
                       description="Simulate traffic on sumo_networks/i80 (on-ramp demand, lane changes, "
                                   "a downstream bottleneck), write it in the raw 18-column TXT layout with "
                                   "NGSIM's errors added, plus the uncorrupted truth (TXT and Parquet).")
    s.add_argument("--out", type=Path, required=True, help="output folder")
    s.add_argument("--duration-s", type=float, default=SynthConfig.duration_s,
                   help="recorded seconds (default 900 = one NGSIM period, about 1.2 million rows)")
    s.add_argument("--seed", type=int, default=0, help="seed of the simulation and the corruption")
    s.add_argument("--period", default=SynthConfig.period, help="period label the timestamps get (default 0400-0415)")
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
    c.add_argument("--period", help="clean only this period, e.g. 0400-0415; every period found when omitted")
    c.add_argument("--smoother", choices=SMOOTHERS, default=CleanConfig().smoother.method,
                   help="position smoother (see docs/preprocessing.md)")
    c.add_argument("--lq-width-s", type=float, default=SmootherConfig.lq_width_s,
                   help="local_quadratic: std of the Gaussian weights, s")
    c.add_argument("--sema-width-s", type=float, default=SmootherConfig.sema_width_s,
                   help="sema: Thiemann et al.'s T, s")
    c.add_argument("--sema-passes", type=int, default=SmootherConfig.sema_passes, help="sema: passes")
    c.add_argument("--savgol-window", type=int, default=SmootherConfig.savgol_window,
                   help="savgol: window, frames (odd)")
    c.add_argument("--savgol-order", type=int, default=SmootherConfig.savgol_order, help="savgol: order")
    c.add_argument("--butter-cutoff-hz", type=float, default=SmootherConfig.butter_cutoff_hz,
                   help="butterworth: cut-off frequency, Hz")
    c.add_argument("--skip", action="append", default=[], metavar="STEP",
                   choices=[s for s in STEPS if s not in REQUIRED_STEPS],
                   help="switch a step off (repeatable); one of: "
                        + ", ".join(s for s in STEPS if s not in REQUIRED_STEPS))
    c.add_argument("--min-frames", type=int, default=CleanConfig.min_frames,
                   help="drop trajectories shorter than this many 0.1-s frames")
    c.add_argument("--split-gap-frames", type=int, default=CleanConfig.split_gap_frames,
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
    r.add_argument("--period", help="only this period")
    r.add_argument("--force", action="store_true", help="overwrite existing report files")
    r.set_defaults(func=_report)
    return parser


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
    do_clean(args.inputs, args.out, cfg, tuple(args.skip), args.period, args.force,
             report=not args.no_report, routes=not args.no_routes, progress=not args.quiet)
    return 0


def _report(args) -> int:
    do_report(args.inputs, args.cleaned, args.out, args.period, args.force)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except (InputError, OutputExistsError) as exc:
        print(f"ngsim-preprocess: error: {exc}", file=sys.stderr)
        return 2
    except ValueError as exc:  # a bad option value (e.g. an even Savitzky-Golay window)
        print(f"ngsim-preprocess: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
