"""Speed and peak memory of cleaning one I-80 period (issue 2's second figure: 1.2 million rows
in <= 60 s and <= 4 GB).

The input is a full 900-s SUMO synthetic period written as raw NGSIM TXT (no tiling: SUMO makes
about 1.2 million rows in well under a minute). Reading + validation, the cleaning pipeline and
writing the Parquet are timed in a fresh subprocess, whose peak resident memory is reported. As a
baseline measured in the same run, the same file is parsed with a bare ``pandas.read_csv``.

The same rows are also written as the data portal writes its combined CSV (UTF-8 BOM, CRLF, 25
columns, quoted thousands separators in every numeric column holding values of 1,000 or more,
more than the portal itself formats), and both readers are timed in the same subprocess, twice
each, alternating, best of two: the raw-TXT reader (``read_ngsim`` on the TXT: whitespace
separated, all 18 columns parsed as float64) and the portal-CSV reader (``read_ngsim`` on the CSV:
13 needed columns + ``Location`` by ``usecols``, numbers inferred with ``thousands=","``, the I-80
rows kept). Issue 10's figure: the portal-CSV reader at >= 0.5 of the raw-TXT reader's rows/s.
The machine is shared: the load average is printed before and after.

    .venv/bin/python benchmarks/bench_preprocessing_speed.py [--duration-s 900] [--input FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def peak_rss_gb() -> float:
    """This process's peak resident memory (VmHWM; unlike ru_maxrss, not inherited over fork+exec)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024 ** 2
    raise RuntimeError("no VmHWM in /proc/self/status")


def measure(path: Path, portal: Path | None = None) -> dict:
    """Runs in the subprocess: read, clean, write; returns timings and peak memory."""
    import pandas as pd

    from ngsim_gail.base.schema import RAW_COLUMNS
    from preprocessing.jobs import write_parquet
    from preprocessing.ngsim_io import read_ngsim
    from preprocessing.pipeline import clean_periods

    t0 = time.perf_counter()
    baseline = pd.read_csv(path, sep=r"\s+", header=None, names=list(RAW_COLUMNS))
    t_base = time.perf_counter() - t0
    n_rows = len(baseline)
    del baseline
    t0 = time.perf_counter()
    raw = read_ngsim([path])
    t_read = time.perf_counter() - t0
    readers = {}
    if portal is not None:
        times = {"raw_txt": [t_read], "portal_csv": []}
        for name in ("portal_csv", "raw_txt", "portal_csv"):
            t0 = time.perf_counter()
            n = len(read_ngsim([portal if name == "portal_csv" else path]))
            times[name].append(time.perf_counter() - t0)
            assert n == len(raw), (name, n, len(raw))
        readers = {f"{k}_read_s": min(v) for k, v in times.items()}
    t0 = time.perf_counter()
    results = clean_periods(raw, progress=False)
    t_clean = time.perf_counter() - t0
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for period, (cleaned, steps) in results.items():
            write_parquet(cleaned, Path(tmp) / f"{period}.parquet", steps, {})
    t_write = time.perf_counter() - t0
    steps = {s["step"]: s["seconds"] for _, (_, st) in results.items() for s in st}
    return {"rows": n_rows, "cleaned_rows": sum(len(c) for c, _ in results.values()),
            "baseline_read_csv_s": t_base, "read_validate_s": t_read, "clean_s": t_clean,
            "write_parquet_s": t_write, "step_seconds": steps, **readers,
            "peak_rss_gb": peak_rss_gb()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration-s", type=float, default=900.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--input", type=Path, help="use this NGSIM file instead of synthesising one")
    ap.add_argument("--no-portal", action="store_true", help="skip the portal-CSV variant")
    ap.add_argument("--measure", type=Path, nargs="+", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.measure:
        print(json.dumps(measure(*args.measure)))
        return

    print(f"load average before: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f} "
          f"({os.cpu_count()} CPUs)")
    with tempfile.TemporaryDirectory() as tmp:
        path = args.input
        if path is None:
            from preprocessing.synth import SynthConfig, synthesise
            t0 = time.perf_counter()
            path = synthesise(Path(tmp), SynthConfig(duration_s=args.duration_s, seed=args.seed), progress=False)["raw"]
            print(f"input: full SUMO synthetic period, {args.duration_s:.0f} s, written in "
                  f"{time.perf_counter() - t0:.1f} s ({path.stat().st_size / 1e6:.0f} MB)")
        measured = [str(path)]
        if not args.no_portal:
            import pandas as pd

            from ngsim_gail.base.schema import RAW_COLUMNS
            from preprocessing.ngsim_io import portal_frame, write_portal_csv
            t0 = time.perf_counter()
            raw = pd.read_csv(path, sep=r"\s+", header=None, names=list(RAW_COLUMNS))
            portal = Path(tmp) / "portal.csv"
            with open(portal, "w", encoding="utf-8-sig", newline="") as fh:
                write_portal_csv(portal_frame(raw.assign(Location="i-80")), fh)
            del raw
            print(f"portal-CSV variant of the same rows: {portal.stat().st_size / 1e6:.0f} MB, "
                  f"written in {time.perf_counter() - t0:.1f} s")
            measured.append(str(portal))
        out = subprocess.run([sys.executable, __file__, "--measure", *measured], capture_output=True,
                             text=True, check=True)
        r = json.loads(out.stdout.strip().splitlines()[-1])
    total = r["read_validate_s"] + r["clean_s"]
    print(f"rows: {r['rows']:,} raw -> {r['cleaned_rows']:,} cleaned")
    base = r["baseline_read_csv_s"]
    print(f"baseline pandas.read_csv       {base:7.2f} s")
    print(f"read + validate + SI frame     {r['read_validate_s']:7.2f} s  "
          f"({r['read_validate_s'] / base:.2f}x baseline)")
    print(f"cleaning pipeline              {r['clean_s']:7.2f} s  ({r['clean_s'] / base:.2f}x baseline)")
    print("   " + ", ".join(f"{k} {v:.2f}" for k, v in r["step_seconds"].items()))
    print(f"write Parquet                  {r['write_parquet_s']:7.2f} s")
    print(f"read + clean                   {total:7.2f} s  -> {r['rows'] / total:,.0f} rows/s   "
          f"{'PASS' if total <= 60 else 'FAIL'} (<= 60 s)")
    if "portal_csv_read_s" in r:
        txt_rate, portal_rate = r["rows"] / r["raw_txt_read_s"], r["rows"] / r["portal_csv_read_s"]
        ratio = portal_rate / txt_rate
        print(f"raw-TXT reader (TXT file)      {r['raw_txt_read_s']:7.2f} s  -> {txt_rate:,.0f} rows/s (best of 2)")
        print(f"portal-CSV reader (CSV file)   {r['portal_csv_read_s']:7.2f} s  -> {portal_rate:,.0f} rows/s "
              "(best of 2)")
        print(f"portal-CSV / raw-TXT rows/s    {ratio:7.2f}     {'PASS' if ratio >= 0.5 else 'FAIL'} (>= 0.5)")
    peak = r["peak_rss_gb"]
    print(f"peak memory (subprocess RSS)   {peak:7.2f} GB  {'PASS' if peak <= 4 else 'FAIL'} (<= 4 GB)")
    print(f"load average after: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}")


if __name__ == "__main__":
    main()
