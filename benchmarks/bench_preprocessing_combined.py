"""Memory of reading the portal's combined CSV (25 columns, all sites) for one I-80 period.

Builds a combined-layout CSV from a SUMO synthetic period: the period repeated as the three I-80
periods (Global_Time shifted) plus a copy labelled ``us-101``, rows shuffled as on the portal.
Then, each in a fresh subprocess, it reads one period with ``read_ngsim`` (only the needed columns,
500,000-row chunks) and, as the baseline in the same run, loads the whole file with a bare
``pandas.read_csv``; it prints time and peak resident memory of both.

    .venv/bin/python benchmarks/bench_preprocessing_combined.py [--duration-s 300]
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


def _measure(mode: str, path: Path) -> dict:
    import pandas as pd
    t0 = time.perf_counter()
    if mode == "read_ngsim":
        from preprocessing.ngsim_io import read_ngsim
        rows = len(read_ngsim([path], period="0500-0515"))
    else:
        rows = len(pd.read_csv(path))
    return {"rows": rows, "seconds": time.perf_counter() - t0,
            "peak_rss_gb": peak_rss_gb()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration-s", type=float, default=300.0)
    ap.add_argument("--measure", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.measure:
        print(json.dumps(_measure(args.measure[0], Path(args.measure[1]))))
        return
    import numpy as np
    import pandas as pd

    from preprocessing.ngsim_io import COMBINED_COLUMNS, period_epoch_ms
    from ngsim_gail.base.schema import RAW_COLUMNS
    from preprocessing.synth import SynthConfig, synthesise

    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    with tempfile.TemporaryDirectory() as tmp:
        raw_path = synthesise(Path(tmp), SynthConfig(duration_s=args.duration_s), progress=False)["raw"]
        raw = pd.read_csv(raw_path, sep=r"\s+", header=None, names=list(RAW_COLUMNS))
        parts = []
        for label in ("0400-0415", "0500-0515", "0515-0530"):
            parts.append(raw.assign(Global_Time=period_epoch_ms(label) - 65_000 + raw["Frame_ID"] * 100,
                                    Location="i-80"))
        parts.append(raw.assign(Location="us-101"))
        df = pd.concat(parts, ignore_index=True).rename(columns={"v_Length": "v_length"})
        for col in ("O_Zone", "D_Zone", "Int_ID", "Section_ID", "Direction", "Movement"):
            df[col] = ""
        df = df.iloc[np.random.default_rng(0).permutation(len(df))][list(COMBINED_COLUMNS)]
        path = Path(tmp) / "combined.csv"
        df.to_csv(path, index=False)
        del df, parts
        print(f"combined CSV: {path.stat().st_size / 1e6:.0f} MB, {4 * len(raw):,} rows (3 I-80 periods + us-101)")
        res = {}
        for mode in ("pandas_whole_file", "read_ngsim"):
            out = subprocess.run([sys.executable, __file__, "--measure", mode, str(path)],
                                 capture_output=True, text=True, check=True)
            res[mode] = json.loads(out.stdout.strip().splitlines()[-1])
    b, r = res["pandas_whole_file"], res["read_ngsim"]
    print(f"baseline pandas.read_csv, whole file : {b['seconds']:6.1f} s, peak {b['peak_rss_gb']:.2f} GB, {b['rows']:,} rows")
    print(f"read_ngsim --period 0500-0515        : {r['seconds']:6.1f} s, peak {r['peak_rss_gb']:.2f} GB, "
          f"{r['rows']:,} rows kept ({r['peak_rss_gb'] / b['peak_rss_gb']:.2f}x the baseline's memory)")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
