"""Fidelity of the cleaning against the synthetic data's truth (issue 2's first figure).

Simulates one I-80-like period in SUMO (900 s, about 1.2 million rows), corrupts it with NGSIM's
errors, then cleans it with each smoother (published defaults, repair step off, so the smoother
alone is compared) and with the default pipeline, and prints the RMSE of position, speed and
acceleration against the truth, with the issue's criteria:

* default acceleration RMSE <= 1/4 of the raw data's and <= Savitzky-Golay (21, 3)'s;
* default position RMSE <= the raw data's;
* default speed and acceleration RMSE below Savitzky-Golay (41, 3)'s (issue 10), and >= 98 % of the
  raw rows kept, on the whole period and on a crop like a held-out real case (a 60 s, 150 m piece of
  the road, where most vehicles are recorded for less than 10 s).

    .venv/bin/python benchmarks/bench_preprocessing_fidelity.py [--duration-s 900] [--seed 0]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import pandas as pd

from preprocessing.grouped import Groups, gradient
from preprocessing.ngsim_io import to_network_frame
from preprocessing.pipeline import clean
from preprocessing.quality import cleaned_view, indicators, raw_view, row_accounting
from preprocessing.smoothing import SmootherConfig
from preprocessing.steps import CleanConfig
from preprocessing.synth import SynthConfig, corrupt, simulate


def rmse(df: pd.DataFrame, truth: pd.DataFrame, speed: str, accel: str) -> dict[str, float]:
    d = df.drop_duplicates(["source_id", "frame"]).merge(truth, on=["source_id", "frame"])
    return {
        "rows_compared": int(len(d)),
        "position_m": float(np.sqrt(np.mean((d["x_m"] - d["t_x_m"]) ** 2 + (d["y_m"] - d["t_y_m"]) ** 2))),
        "speed_mps": float(np.sqrt(np.mean((d[speed] - d["t_speed_mps"]) ** 2))),
        "accel_mps2": float(np.sqrt(np.mean((d[accel] - d["t_accel_mps2"]) ** 2))),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration-s", type=float, default=900.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path, help="also write the figures here")
    args = ap.parse_args()

    cfg = SynthConfig(duration_s=args.duration_s, seed=args.seed)
    t0 = time.perf_counter()
    truth = simulate(cfg, progress=False)
    raw, corrupt_id = corrupt(truth, cfg)
    print(f"synthetic data: {len(raw):,} raw rows, {truth['true_id'].nunique():,} vehicles, "
          f"SUMO + corruption {time.perf_counter() - t0:.1f} s (seed {args.seed})")
    truth_cols = truth.assign(source_id=corrupt_id)[["source_id", "frame", "x_m", "y_m", "speed_mps", "accel_mps2"]]
    truth_cols = truth_cols.rename(columns={c: f"t_{c}" for c in ("x_m", "y_m", "speed_mps", "accel_mps2")})
    si = to_network_frame(raw)

    results = {"raw (v_Vel, v_Acc as given)": rmse(si, truth_cols, "raw_speed_mps", "raw_accel_mps2")}
    variants = [
        ("sEMA, Thiemann T=0.5 s", CleanConfig(smoother=SmootherConfig(method="sema")), ("repair",)),
        ("Savitzky-Golay (21, 3)", CleanConfig(smoother=SmootherConfig(method="savgol")), ("repair",)),
        ("Savitzky-Golay (41, 3)", SG41, ("repair",)),
        ("Butterworth 1st order 1 Hz", CleanConfig(smoother=SmootherConfig(method="butterworth")), ("repair",)),
        ("local quadratic, Gauss 1.2 s", CleanConfig(smoother=SmootherConfig(method="local_quadratic")), ("repair",)),
        ("default pipeline", CleanConfig(), ()),
    ]
    for name, ccfg, skip in variants:
        cleaned, records = clean(si, ccfg, skip, progress=False)
        results[name] = rmse(cleaned, truth_cols, "speed_mps", "accel_mps2")
    default_cleaned, kept = cleaned, row_accounting(len(si), len(cleaned), records)["share_of_raw_rows_kept"]

    print(f"\n{'data':32s} {'position RMSE m':>16s} {'speed RMSE m/s':>15s} {'accel RMSE m/s2':>16s}")
    for name, r in results.items():
        print(f"{name:32s} {r['position_m']:16.3f} {r['speed_mps']:15.3f} {r['accel_mps2']:16.3f}")
    raw_r, sg = results["raw (v_Vel, v_Acc as given)"], results["Savitzky-Golay (21, 3)"]
    default = results["default pipeline"]
    checks = {
        "default accel RMSE / raw accel RMSE <= 0.25": default["accel_mps2"] / raw_r["accel_mps2"],
        "default accel RMSE / Savitzky-Golay(21,3) accel RMSE <= 1": default["accel_mps2"] / sg["accel_mps2"],
        "default position RMSE / raw position RMSE <= 1": default["position_m"] / raw_r["position_m"],
        **against_sg41(results),
    }
    limits = [0.25, 1.0, 1.0, 1.0, 1.0]
    print()
    for (label, ratio), limit in zip(checks.items(), limits, strict=True):
        print(f"{label:58s} ratio {ratio:.3f}  {'PASS' if ratio <= limit else 'FAIL'}")
    print(f"{'share of raw rows kept >= 0.98':58s} {kept:.4f}  {'PASS' if kept >= 0.98 else 'FAIL'}")
    crop = crop_case(si, truth_cols)
    # the report's indicators for raw, cleaned and the truth itself (what "clean" looks like here)
    g = Groups.from_ids(truth["true_id"].to_numpy())
    truth_view = pd.DataFrame({"key": truth["true_id"], "frame": truth["frame"], "x_m": truth["x_m"],
                               "y_m": truth["y_m"], "speed_mps": truth["speed_mps"],
                               "accel_mps2": truth["accel_mps2"], "lane": truth["lane"],
                               "jerk_mps3": gradient(truth["accel_mps2"].to_numpy(),
                                                     truth["frame"].to_numpy() * 0.1, g)})
    table = {"raw": indicators(raw_view(si)), "default pipeline": indicators(cleaned_view(default_cleaned)),
             "truth": indicators(truth_view)}
    print(f"\n{'indicator':44s} {'raw':>9s} {'cleaned':>9s} {'truth':>9s}")
    for key in ("share_abs_accel_gt_3", "share_abs_jerk_gt_15", "jerk_sign_changes_per_s",
                "share_1s_windows_multiple_jerk_sign_changes", "rms_speed_minus_ds_dt_mps",
                "lane_changes_per_vehicle_hour"):
        print(f"{key:44s} " + " ".join(f"{table[c][key]:9.3f}" for c in table))
    if args.json:
        args.json.write_text(json.dumps({"config": vars(args) | {"json": str(args.json)}, "rmse": results,
                                         "ratios": checks, "rows_kept": kept, "crop": crop,
                                         "indicators": table}, indent=2))


SG41 = CleanConfig(smoother=SmootherConfig(method="savgol", savgol_window=41))


def against_sg41(results: dict) -> dict[str, float]:
    sg41, default = results["Savitzky-Golay (41, 3)"], results["default pipeline"]
    return {"default speed RMSE / Savitzky-Golay(41,3) speed RMSE <= 1": default["speed_mps"] / sg41["speed_mps"],
            "default accel RMSE / Savitzky-Golay(41,3) accel RMSE <= 1": default["accel_mps2"] / sg41["accel_mps2"]}


def crop_case(si: pd.DataFrame, truth_cols: pd.DataFrame, x_m=(150.0, 300.0), time_s=(300.0, 360.0)) -> dict:
    """The pipeline and Savitzky-Golay (41, 3) on a crop of the period: rows kept and RMSEs."""
    t = (si["frame"] - si["frame"].min()) * 0.1
    part = si[si["x_m"].between(*x_m) & t.between(*time_s)].reset_index(drop=True)
    lengths = part.groupby("source_id").size()
    results = {}
    for name, ccfg, skip in (("Savitzky-Golay (41, 3)", SG41, ("repair",)), ("default pipeline", CleanConfig(), ())):
        cleaned, records = clean(part, ccfg, skip, progress=False)
        results[name] = rmse(cleaned, truth_cols, "speed_mps", "accel_mps2")
    kept = row_accounting(len(part), len(cleaned), records)["share_of_raw_rows_kept"]
    print(f"\ncrop x in {x_m} m, t in {time_s} s: {len(part):,} raw rows, {lengths.size} NGSIM ids, "
          f"{(lengths < 100).mean():.0%} of them under 10 s")
    for name, r in results.items():
        print(f"{name:32s} {r['position_m']:16.3f} {r['speed_mps']:15.3f} {r['accel_mps2']:16.3f}")
    checks = against_sg41(results)
    for label, ratio in checks.items():
        print(f"{label:58s} ratio {ratio:.3f}  {'PASS' if ratio <= 1 else 'FAIL'}")
    print(f"{'share of raw rows kept >= 0.98':58s} {kept:.4f}  {'PASS' if kept >= 0.98 else 'FAIL'}")
    return {"rmse": results, "ratios": checks, "rows_kept": kept, "short_share": float((lengths < 100).mean())}


if __name__ == "__main__":
    main()
