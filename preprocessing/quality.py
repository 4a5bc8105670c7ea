"""Data-quality report: raw versus cleaned indicators, the pipeline's step counts, plots.

Indicators (computed the same way for both data sets, per trajectory, then pooled):

* share of points with |a| > 3 m/s² and with |jerk| > 15 m/s³;
* jerk sign changes per second, and the share of 1-s windows with more than one sign change
  (Punzo, Borzacchiello & Ciuffo 2011);
* RMS of ``v - Δs/Δt``: the speed column against the backward difference of the positions;
* lane changes per vehicle-hour.

Raw data uses NGSIM's own ``v_Vel``/``v_Acc`` (jerk = Δ v_Acc / Δt) and ``Lane_ID`` per Vehicle_ID
after removing exact duplicate (id, frame) rows; cleaned data uses its derived columns.
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from ngsim_gail.base.outputs import atomic_path, write_json, write_text
from ngsim_gail.base.schema import FRAME_S

from .grouped import Groups, backward_difference, count_changes
from .ngsim_io import ReadReport

ACCEL_LIMIT_MPS2 = 3.0
JERK_LIMIT_MPS3 = 15.0


def raw_view(raw: pd.DataFrame) -> pd.DataFrame:
    """Raw rows as given, one row per (Vehicle_ID, frame): the columns the indicators use."""
    df = raw.drop_duplicates(["source_id", "frame"]).sort_values(["source_id", "frame"], ignore_index=True)
    g = Groups.from_ids(df["source_id"].to_numpy())
    t = df["frame"].to_numpy() * FRAME_S
    return pd.DataFrame({
        "key": df["source_id"].to_numpy(), "frame": df["frame"].to_numpy(),
        "x_m": df["x_m"].to_numpy(), "y_m": df["y_m"].to_numpy(),
        "speed_mps": df["raw_speed_mps"].to_numpy(), "accel_mps2": df["raw_accel_mps2"].to_numpy(),
        "jerk_mps3": backward_difference(df["raw_accel_mps2"].to_numpy(), t, g),
        "lane": df["raw_lane"].to_numpy(),
    })


def cleaned_view(cleaned: pd.DataFrame) -> pd.DataFrame:
    return pd.DataFrame({"key": cleaned["vehicle_id"].to_numpy(), **{
        c: cleaned[c].to_numpy() for c in ("frame", "x_m", "y_m", "speed_mps", "accel_mps2", "jerk_mps3", "lane")}})


def indicators(view: pd.DataFrame) -> dict:
    """The report's indicators for one view (see the module docstring)."""
    if view.empty:
        return {"rows": 0}
    g = Groups.from_ids(view["key"].to_numpy())
    t = view["frame"].to_numpy() * FRAME_S
    a, j = view["accel_mps2"].to_numpy(), view["jerk_mps3"].to_numpy()
    jv = np.isfinite(j)
    step = np.hypot(np.diff(view["x_m"].to_numpy(), prepend=np.nan), np.diff(view["y_m"].to_numpy(), prepend=np.nan))
    dt = np.diff(t, prepend=np.nan)
    ok = ~g.first & (dt > 0)
    dsdt = step[ok] / dt[ok]
    sign = np.sign(j)
    change = np.r_[False, (sign[1:] * sign[:-1] < 0)] & ~g.first & jv & np.r_[False, jv[:-1]]
    window = pd.DataFrame({"key": g.code, "w": g.pos // 10, "c": change})
    full = g.pos < (g.size // 10) * 10  # only complete 1-s windows
    per_window = window[full].groupby(["key", "w"])["c"].sum()
    lane_changes = count_changes(view["lane"].to_numpy(), g)
    hours = len(view) * FRAME_S / 3600.0
    return {
        "rows": int(len(view)),
        "trajectories": int(g.start.size),
        "vehicle_hours": round(hours, 3),
        "share_abs_accel_gt_3": float(np.mean(np.abs(a) > ACCEL_LIMIT_MPS2)),
        "share_abs_jerk_gt_15": float(np.mean(np.abs(j[jv]) > JERK_LIMIT_MPS3)) if jv.any() else 0.0,
        "jerk_sign_changes_per_s": float(change.sum() / (len(view) * FRAME_S)),
        "share_1s_windows_multiple_jerk_sign_changes": float((per_window > 1).mean()) if len(per_window) else 0.0,
        "rms_speed_minus_ds_dt_mps": float(np.sqrt(np.mean((view["speed_mps"].to_numpy()[ok] - dsdt) ** 2))),
        "lane_changes": lane_changes,
        "lane_changes_per_vehicle_hour": float(lane_changes / hours) if hours else 0.0,
        "accel_range_mps2": [float(np.min(a)), float(np.max(a))],
        "jerk_range_mps3": [float(np.min(j[jv])), float(np.max(j[jv]))] if jv.any() else [0.0, 0.0],
    }


def removals(steps: list[dict]) -> list[dict]:
    """Every removal of rows the steps recorded, one entry per (step, reason) that removed any:
    ``{"step", "reason", "rows", "vehicles": {NGSIM Vehicle_ID: rows}}``."""
    return [{"step": r["step"], **rem} for r in steps for rem in r.get("removed", []) if rem["rows"]]


def row_accounting(raw_rows: int, cleaned_rows: int, steps: list[dict]) -> dict:
    """Raw rows, rows removed (by reason), rows added by gap filling, cleaned rows; ``balanced``
    says whether they add up (raw − removed + filled = cleaned)."""
    removed = sum(r["rows"] for r in removals(steps))
    filled = sum(r.get("frames_filled", 0) for r in steps if r.get("enabled", True))
    kept = (raw_rows - removed) / raw_rows if raw_rows else 1.0
    return {"raw_rows": raw_rows, "rows_removed": removed, "rows_filled": filled,
            "cleaned_rows": cleaned_rows, "share_of_raw_rows_kept": kept,
            "balanced": raw_rows - removed + filled == cleaned_rows}


def build_report(raw: pd.DataFrame, cleaned: pd.DataFrame, steps: list[dict], period: str,
                 config: dict | None = None, read: dict | None = None) -> dict:
    """The report as plain data (what ``report.json`` holds); ``read`` is the reader's
    :class:`~preprocessing.ngsim_io.ReadReport` as a dict (all files, every period)."""
    by = {r["step"]: r for r in steps}
    return {
        "period": period,
        "raw": indicators(raw_view(raw)),
        "cleaned": indicators(cleaned_view(cleaned)),
        "rows": row_accounting(int(len(raw)), int(len(cleaned)), steps),
        "removed": removals(steps),
        "read": read or {},
        "steps": steps,
        "summary": {
            "raw_rows": int(len(raw)),
            "cleaned_rows": int(len(cleaned)),
            "duplicates_removed": by.get("deduplicate", {}).get("duplicate_rows_removed", 0),
            "absurd_points_repaired": by.get("spikes", {}).get("absurd_points_repaired", 0),
            "rows_outside_network_removed": by.get("crop", {}).get("rows_outside", 0),
            "ids_split": by.get("split_ids", {}).get("ids_split", 0),
            "new_trajectories_from_splits": by.get("split_ids", {}).get("new_trajectories", 0),
            "trajectories_dropped_short": by.get("drop_short", {}).get("trajectories_dropped", 0),
            "trajectories_shorter_than_10s_kept": int((cleaned.groupby("vehicle_id").size() < 101).sum()),
            "outlier_points_replaced": by.get("outliers", {}).get("outlier_points_replaced", 0),
            "implausible_points_repaired": by.get("repair", {}).get("implausible_points_before", 0),
            "overlap_rows": by.get("neighbours", {}).get("overlap_rows", 0),
            "overlapping_pairs": by.get("neighbours", {}).get("overlapping_pairs", 0),
            "max_distance_error_pct": by.get("kinematics", {}).get("max_distance_error_pct", 0.0),
        },
        "config": config or {},
    }


_ROWS = [
    ("share_abs_accel_gt_3", "share of points with abs(a) > 3 m/s²", "{:.2%}"),
    ("share_abs_jerk_gt_15", "share of points with abs(jerk) > 15 m/s³", "{:.2%}"),
    ("jerk_sign_changes_per_s", "jerk sign changes per second", "{:.2f}"),
    ("share_1s_windows_multiple_jerk_sign_changes", "1-s windows with > 1 jerk sign change", "{:.1%}"),
    ("rms_speed_minus_ds_dt_mps", "RMS of v − Δs/Δt (m/s)", "{:.3f}"),
    ("lane_changes_per_vehicle_hour", "lane changes per vehicle-hour", "{:.2f}"),
    ("rows", "rows", "{:,}"),
    ("trajectories", "trajectories", "{:,}"),
]


MD_LISTED = 20
"""Vehicle ids listed per removal reason in ``report.md`` (``report.json`` lists them all)."""


def _ids(vehicles: dict[str, int]) -> str:
    ids = sorted(vehicles, key=int)
    text = ", ".join(f"{i} ({vehicles[i]})" for i in ids[:MD_LISTED])
    return text + (f", … {len(ids) - MD_LISTED} more in report.json" if len(ids) > MD_LISTED else "")


def _counts(record: dict) -> str:
    return ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in record.items()
                     if k not in ("step", "enabled", "rows_in", "rows_out", "seconds")
                     and not isinstance(v, dict | list))


def report_markdown(report: dict) -> str:
    raw, cln = report["raw"], report["cleaned"]
    lines = [f"# Data quality, period {report['period']}", "",
             "| indicator | raw | cleaned |", "|---|---:|---:|"]
    for key, label, fmt in _ROWS:
        lines.append(f"| {label} | {fmt.format(raw.get(key, 0))} | {fmt.format(cln.get(key, 0))} |")
    rows = report.get("rows")
    if rows:
        lines += ["", "## Rows", "",
                  f"{rows['raw_rows']:,} raw rows − {rows['rows_removed']:,} removed + {rows['rows_filled']:,} "
                  f"filled gaps = {rows['cleaned_rows']:,} cleaned rows; {rows['share_of_raw_rows_kept']:.2%} "
                  "of the raw rows kept."]
    lines += ["", "## Rows removed, by reason", ""]
    if report.get("removed"):
        lines += ["| step | reason | rows | vehicles | NGSIM Vehicle_ID (rows) |", "|---|---|---:|---:|---|"]
        lines += [f"| {r['step']} | {r['reason']} | {r['rows']:,} | {len(r['vehicles']):,} | {_ids(r['vehicles'])} |"
                  for r in report["removed"]]
    else:
        lines.append("None.")
    repaired = next((r.get("vehicles_repaired") for r in report["steps"] if r["step"] == "spikes"), None)
    if repaired:
        lines += ["", f"Absurd points re-interpolated (NGSIM Vehicle_ID (rows)): {_ids(repaired)}."]
    read_lines = _read_lines(report.get("read") or {})
    if read_lines:
        lines += ["", "## Reading", ""] + [f"- {line}" for line in read_lines]
    lines += ["", "## Pipeline steps", "", "| step | on | rows in | rows out | s | counts |",
              "|---|---|---:|---:|---:|---|"]
    for r in report["steps"]:
        lines.append(f"| {r['step']} | {'yes' if r['enabled'] else 'off'} | {r['rows_in']:,} | "
                     f"{r['rows_out']:,} | {r['seconds']:.2f} | {_counts(r)} |")
    worst = next((r.get("worst_overlaps") for r in report["steps"] if r["step"] == "neighbours"), None)
    if worst:
        lines += ["", "## Worst leader/follower overlaps", "", "| follower | leader | min gap (m) |",
                  "|---:|---:|---:|"]
        lines += [f"| {w['follower']} | {w['leader']} | {w['gap_m']:.2f} |" for w in worst]
    lines += ["", "## Plots", "", "![acceleration](accel_hist.png)", "![jerk](jerk_hist.png)",
              "![example vehicle](example_vehicle.png)", "![time-space](time_space.png)", ""]
    return "\n".join(lines)


def _read_lines(read: dict) -> list[str]:
    """The reader's counts (all input files) as sentences: what it read, the other sites it left
    out, and its warnings (:meth:`ReadReport.warnings`)."""
    if not read:
        return []
    lines = [f"{read.get('rows', 0):,} data rows read; rows per period: "
             + ", ".join(f"{p} {n:,}" for p, n in read.get("periods", {}).items())]
    if read.get("other_locations"):
        lines.append("rows of other NGSIM sites left out: "
                     + ", ".join(f"{n:,} {loc}" for loc, n in read["other_locations"].items()))
    return lines + ReadReport(**read).warnings()


def _hist(ax, raw, cleaned, limit, bins, label):
    for data, name, colour in ((raw, "raw", "tab:red"), (cleaned, "cleaned", "tab:blue")):
        data = data[np.isfinite(data)]
        if data.size == 0:
            continue
        ax.hist(np.clip(data, bins[0], bins[-1]), bins=bins, histtype="step", lw=1.5, color=colour,
                label=name, density=True)
    for s in (-limit, limit):
        ax.axvline(s, color="grey", ls="--", lw=1)
    ax.set_yscale("log")
    ax.set_xlabel(label)
    ax.set_ylabel("density (log)")
    ax.legend()


def write_plots(raw: pd.DataFrame, cleaned: pd.DataFrame, out_dir: Path, period: str) -> list[Path]:
    rv, cv = raw_view(raw), cleaned_view(cleaned)
    paths = []

    def save(fig, name):
        path = Path(out_dir) / name
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=110, format="png")
        plt.close(fig)
        paths.append(path)

    histograms = (
        ("accel_mps2", ACCEL_LIMIT_MPS2, np.linspace(-6, 6, 121), "acceleration (m/s²)",
         f"Acceleration, raw v_Acc vs cleaned ({period})", "accel_hist.png"),
        ("jerk_mps3", JERK_LIMIT_MPS3, np.linspace(-80, 80, 161), "jerk (m/s³), clipped to ±80",
         f"Jerk, raw vs cleaned ({period})", "jerk_hist.png"),
    )
    for column, limit, bins, label, title, name in histograms:
        fig, ax = plt.subplots(figsize=(7, 4.2))
        _hist(ax, rv[column].to_numpy(), cv[column].to_numpy(), limit, bins, label)
        ax.set_title(title)
        fig.tight_layout()
        save(fig, name)

    # the longest cleaned trajectory that kept its NGSIM id
    lengths = cleaned.groupby("vehicle_id").size()
    vid = int(lengths.idxmax()) if len(lengths) else None
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    if vid is not None:
        c = cleaned[cleaned["vehicle_id"] == vid]
        sid = int(c["source_id"].iloc[0])
        r = rv[(rv["key"] == sid) & rv["frame"].between(c["frame"].min(), c["frame"].max())]
        for ax, col, label in zip(axes, ("speed_mps", "accel_mps2", "lane"),
                                  ("speed (m/s)", "acceleration (m/s²)", "lane id")):
            ax.plot(r["frame"] * FRAME_S, r[col], color="tab:red", lw=0.8, label="raw")
            ax.plot(c["frame"] * FRAME_S, c[col], color="tab:blue", lw=1.5, label="cleaned")
            ax.set_ylabel(label)
        axes[2].yaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
        axes[2].invert_yaxis()
        axes[0].legend()
        axes[0].set_title(f"Vehicle {vid} (NGSIM id {sid}), period {period}")
    axes[-1].set_xlabel("time (s, frame × 0.1)")
    fig.tight_layout()
    save(fig, "example_vehicle.png")

    fig, ax = plt.subplots(figsize=(8, 4.5))
    lane3 = cleaned[cleaned["lane"] == 3]
    sc = ax.scatter(lane3["time_s"], lane3["x_m"], c=lane3["speed_mps"], s=0.3, cmap="RdYlGn",
                    vmin=0, vmax=30, rasterized=True)
    fig.colorbar(sc, ax=ax, label="speed (m/s)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("x along the road (m)")
    ax.set_title(f"Cleaned trajectories in lane 3 ({period})")
    fig.tight_layout()
    save(fig, "time_space.png")
    return paths


def write_report(report: dict, raw: pd.DataFrame, cleaned: pd.DataFrame, out_dir: Path) -> list[Path]:
    """Write ``report.json``, ``report.md`` and the PNG plots into ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_json(out_dir / "report.json", report)
    write_text(out_dir / "report.md", report_markdown(report))
    return [out_dir / "report.json", out_dir / "report.md", *write_plots(raw, cleaned, out_dir, report["period"])]


REPORT_FILES = ("report.json", "report.md", "accel_hist.png", "jerk_hist.png", "example_vehicle.png",
                "time_space.png")


def load_steps(parquet_path: Path) -> list[dict]:
    """The step records stored in a cleaned Parquet file's metadata (empty when absent)."""
    import pyarrow.parquet as pq
    meta = pq.read_schema(parquet_path).metadata or {}
    raw = meta.get(b"ngsim_gail.steps")
    return json.loads(raw) if raw else []
