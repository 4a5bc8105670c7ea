"""Memory and speed of reading the portal's combined CSV (25 columns, all sites), as it comes.

Builds a combined CSV with the real portal file's quirks from a SUMO synthetic period: a UTF-8
BOM, CRLF, quoted thousands separators where the portal writes them (``Total_Frames``,
``Preceding``, ``Following``, ``Space_Headway``, ``Time_Headway``: ``"1,156"``, ``"9,999.99"``),
the lower-case ``v_length``; the period repeated as the three I-80 periods (Global_Time shifted, so
every (Vehicle_ID, Frame_ID) pair repeats across periods) plus copies labelled ``us-101`` (two
periods), ``lankershim`` and ``peachtree``, all mixed in random order; and 1,000 rows of other
sites with a bad field (text in ``v_Vel``) or a field too many. With the default 900-s period
that is 8 x 1.17 million rows, about the real file's 11.8 million rows and 1.5 GB.

Then, each in a fresh subprocess, it reads the I-80 rows with ``read_ngsim`` (one period with
``--period 0500-0515``, and all three), and, as the baseline in the same run, loads the whole file
with a bare ``pandas.read_csv`` (all 25 columns). It prints time, rows/s and peak resident memory.

    .venv/bin/python benchmarks/bench_preprocessing_combined.py [--duration-s 900]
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

PERIODS = ("0400-0415", "0500-0515", "0515-0530")
COPIES = [("i-80", p) for p in PERIODS] + [("us-101", "0500-0515"), ("us-101", "0515-0530"),
                                           ("lankershim", "0400-0415"), ("peachtree", "0400-0415")]
ROUNDS = 8
"""The file is written in rounds, each a shuffled mix of 1/ROUNDS of every copy (bounded memory)."""


def peak_rss_gb() -> float:
    """This process's peak resident memory (VmHWM; unlike ru_maxrss, not inherited over fork+exec)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024 ** 2
    raise RuntimeError("no VmHWM in /proc/self/status")


def _measure(mode: str, path: Path) -> dict:
    import pandas as pd
    t0 = time.perf_counter()
    report = {}
    if mode == "pandas_whole_file":
        rows = len(pd.read_csv(path, low_memory=False, on_bad_lines="skip"))  # skips the 10 bad lines
    else:
        from preprocessing.ngsim_io import read_ngsim, read_report
        df = read_ngsim([path], period="0500-0515" if mode == "read_ngsim_period" else None, progress=True)
        rows = len(df)
        r = read_report(df)
        report = {"file_rows": r.rows, "other_locations": r.other_locations,
                  "malformed_other_rows": r.malformed_other_rows, "periods": r.periods}
    return {"rows": rows, "seconds": time.perf_counter() - t0, "peak_rss_gb": peak_rss_gb(), **report}


def write_combined(raw, path: Path, seed: int = 0) -> int:
    """The portal-like file described above; returns its number of data rows."""
    import numpy as np
    import pandas as pd

    from preprocessing.ngsim_io import PORTAL_THOUSANDS, period_epoch_ms, portal_frame, write_portal_csv

    base = portal_frame(raw.assign(Location=""), PORTAL_THOUSANDS)
    frame_ms = raw["Frame_ID"].to_numpy() * 100
    rng = np.random.default_rng(seed)
    perms = [rng.permutation(len(base)) for _ in COPIES]
    n = 0
    with open(path, "w", encoding="utf-8-sig", newline="") as fh:
        for k in range(ROUNDS):
            parts = []
            for c, (site, period) in enumerate(COPIES):
                idx = perms[c][k::ROUNDS]
                part = base.iloc[idx].copy()
                part["Global_Time"] = period_epoch_ms(period) - 65_000 + frame_ms[idx]
                part["Location"] = site
                parts.append(part)
            block = pd.concat(parts, ignore_index=True)
            block = block.iloc[rng.permutation(len(block))]
            write_portal_csv(block, fh, header=k == 0)
            n += len(block)
        # at the end (so that finding them scans the whole file): rows of another site with a bad
        # field, one in a hundred with a field too many
        bad = block[block["Location"] == "peachtree"].head(1000).assign(v_Vel="n/a")
        lines = bad.to_csv(header=False, index=False, lineterminator="\r\n").split("\r\n")[:-1]
        lines[::100] = [line.replace(",", ",,", 1) for line in lines[::100]]
        fh.write("\r\n".join(lines) + "\r\n")
    return n + len(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration-s", type=float, default=900.0)
    ap.add_argument("--measure", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.measure:
        print(json.dumps(_measure(args.measure[0], Path(args.measure[1]))))
        return
    import pandas as pd

    from ngsim_gail.base.schema import RAW_COLUMNS
    from preprocessing.synth import SynthConfig, synthesise

    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    with tempfile.TemporaryDirectory() as tmp:
        raw_path = synthesise(Path(tmp), SynthConfig(duration_s=args.duration_s), progress=False)["raw"]
        raw = pd.read_csv(raw_path, sep=r"\s+", header=None, names=list(RAW_COLUMNS))
        path = Path(tmp) / "combined.csv"
        t0 = time.perf_counter()
        n_rows = write_combined(raw, path)
        print(f"combined CSV: {path.stat().st_size / 1e9:.2f} GB, {n_rows:,} rows ({len(raw):,} per copy: "
              f"3 I-80 periods, 2 us-101, lankershim, peachtree; 1,000 malformed peachtree rows), "
              f"written in {time.perf_counter() - t0:.0f} s")
        del raw
        res = {}
        for mode in ("pandas_whole_file", "read_ngsim_period", "read_ngsim_all"):
            out = subprocess.run([sys.executable, __file__, "--measure", mode, str(path)],
                                 capture_output=True, text=True)
            if out.returncode:
                sys.exit(f"{mode} failed: {out.stderr.strip().splitlines()[-1]}")
            res[mode] = json.loads(out.stdout.strip().splitlines()[-1])
    b = res["pandas_whole_file"]
    print(f"baseline pandas.read_csv, whole file: {b['seconds']:6.1f} s, {b['rows'] / b['seconds']:,.0f} rows/s, "
          f"peak {b['peak_rss_gb']:.2f} GB, {b['rows']:,} rows")
    for mode, label in (("read_ngsim_period", "read_ngsim --period 0500-0515"),
                        ("read_ngsim_all", "read_ngsim, all periods")):
        r = res[mode]
        print(f"{label:37s}: {r['seconds']:6.1f} s, {r['file_rows'] / r['seconds']:,.0f} file rows/s, "
              f"peak {r['peak_rss_gb']:.2f} GB ({r['peak_rss_gb'] / b['peak_rss_gb']:.2f}x the baseline's), "
              f"{r['rows']:,} I-80 rows kept {r['periods']}")
    r = res["read_ngsim_all"]
    print(f"left out: {r['other_locations']}, malformed rows of other sites: {r['malformed_other_rows']:,}")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
