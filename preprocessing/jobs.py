"""Clean and report whole NGSIM files: the jobs behind ``ngsim-preprocess clean`` and ``report``.

:func:`clean_files` reads every period of the given files, cleans it with the pipeline and writes,
per period ``P``: ``trajectories-P.parquet`` (schema: :mod:`ngsim_gail.base.schema`; the steps'
counts and the config in its metadata), ``routes-P.rou.xml`` (SUMO), ``report-P/`` (the quality
report) and ``clean-config.json``, all together or none. :func:`report_files` writes the
raw-versus-cleaned report of an earlier cleaning.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from ngsim_gail.base.errors import BadInputError, InputError
from ngsim_gail.base.outputs import atomic_path, json_default, refuse_existing, staged_dir, write_json

from .ngsim_io import read_ngsim, read_report
from .pipeline import clean_periods, config_dict
from .quality import REPORT_FILES, build_report, load_steps, removals, row_accounting, write_report
from .routes import write_routes
from .steps import CleanConfig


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


def clean_files(inputs: list[Path], out_dir: Path, cfg: CleanConfig, skip: tuple[str, ...] = (),
             period: str | None = None, force: bool = False, report: bool = True, routes: bool = True,
             progress: bool = True, log=print) -> dict[str, dict[str, Path]]:
    """Read, clean and write every period of ``inputs``; returns the written paths per period."""
    out_dir = Path(out_dir)
    t0 = time.perf_counter()
    raw = read_ngsim(inputs, period, progress=progress)
    read_record = read_report(raw)
    read = asdict(read_record)
    for line in read_record.warnings():
        log(f"warning: {line}")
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
    for p, (cleaned, steps) in results.items():
        if cleaned.empty:
            why = "; ".join(f"{r['rows']:,} {r['reason']}" for r in removals(steps))
            raise BadInputError(f"period {p}: no rows left after cleaning ({why}); nothing written")
    with staged_dir(out_dir) as stage:  # all outputs appear together, or none
        for p, (cleaned, steps) in results.items():
            raw_p = raw[(raw["period"] == p).to_numpy()]
            write_parquet(cleaned, parquet_path(stage, p), steps, config)
            if routes:
                write_routes(cleaned, routes_path(stage, p))
            if report:
                write_report(build_report(raw_p, cleaned, steps, p, config, read), raw_p, cleaned, report_dir(stage, p))
            rows = row_accounting(len(raw_p), len(cleaned), steps)
            log(f"period {p}: {len(raw_p):,} raw rows -> {len(cleaned):,} cleaned rows "
                f"({rows['rows_removed']:,} removed, {rows['rows_filled']:,} gap rows filled), "
                f"{cleaned['vehicle_id'].nunique():,} trajectories")
        write_json(stage / "clean-config.json", config)
    log(f"cleaned in {time.perf_counter() - t0:.1f} s; outputs in {out_dir}")
    return targets


def report_files(inputs: list[Path], cleaned_dir: Path, out_dir: Path | None, period: str | None,
              force: bool, log=print) -> list[Path]:
    """Raw-versus-cleaned report for each period found in both ``inputs`` and ``cleaned_dir``."""
    raw = read_ngsim(inputs, period)
    root = Path(out_dir) if out_dir else Path(cleaned_dir)
    periods = sorted(raw["period"].unique())
    for p in periods:  # every period checked before anything is written
        path = parquet_path(cleaned_dir, p)
        if not path.exists():
            raise InputError(path, f"the cleaned Parquet of period {p}", got="no such file")
        refuse_existing([root / f"report-{p}" / f for f in REPORT_FILES], force)
    read = asdict(read_report(raw))
    written = []
    with staged_dir(root) as stage:  # the reports of every period appear together, or none
        for p in periods:
            path = parquet_path(cleaned_dir, p)
            cleaned = pd.read_parquet(path)
            raw_p = raw[(raw["period"] == p).to_numpy()]
            report = build_report(raw_p, cleaned, load_steps(path), p, read=read)
            files = write_report(report, raw_p, cleaned, stage / f"report-{p}")
            written += [root / f.relative_to(stage) for f in files]
            log(f"report for {p}: {root / f'report-{p}'}")
    return written
