"""The cleaning steps: small pure functions ``step(df, cfg) -> (df, counts)``.

Each takes a frame of trajectory rows (SI units, network frame; see
:data:`preprocessing.ngsim_io.RAW_SI_COLUMNS`) and a :class:`CleanConfig`, returns a new frame
(the input is not modified) and a dict of what it did, which the quality report lists.
:mod:`preprocessing.pipeline` composes them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

import sumo_networks as net
from ngsim_gail.base.schema import FRAME_S

from .grouped import (
    Groups,
    angle_gradient,
    count_changes,
    dilate,
    forward_fill,
    gradient,
    interpolate_rows,
    local_polynomial_filter,
    segment_sum,
    symmetric_kernel_filter,
)
from .smoothing import SmootherConfig, savgol, smooth


@dataclass(frozen=True)
class CleanConfig:
    """Parameters of every cleaning step, with their defaults and units."""

    smoother: SmootherConfig = field(default_factory=SmootherConfig)
    """Default: local quadratic regression, Gaussian weights of 1.2 s (see docs/preprocessing.md)."""
    split_gap_frames: int = 10
    """A jump of more than this many frames inside one Vehicle_ID starts a new trajectory."""
    split_speed_mps: float = 60.0
    """...as does a jump between consecutive rows implying more than this speed (a reused id)."""
    min_frames: int = 0
    """Trajectories shorter than this many frames are dropped (0, the default, keeps them all:
    short ones are real traffic; ``n_frames`` in the output flags them). sisl/ngsim_env uses 100."""
    duplicate_tolerance_m: float = 1.0
    """A repeated (Vehicle_ID, frame) row within this distance of the first one is the same
    observation twice; a farther one contradicts it (both counted, the first kept)."""
    spike_max_frames: int = 5
    """At most this many consecutive rows that jump away implausibly fast (> ``split_speed_mps``)
    and back, with a plausible bridge over them, are absurd points: re-interpolated."""
    area_x_m: tuple[float, float] = (net.UPSTREAM_X_M, net.DOWNSTREAM_X_M)
    area_y_m: tuple[float, float] = (-60.0, 10.0)
    """The network's extent (m, network frame): rows outside it are removed (counted by vehicle)."""
    outlier_window_s: float = 0.5
    """Width (Gaussian std) of the local line that positions are compared with, seconds."""
    outlier_sigmas: float = 4.0
    outlier_min_m: float = 0.5
    outlier_passes: int = 2
    heading_min_speed_mps: float = 1.0
    """Below this speed the heading is held: the direction of a tiny displacement is noise."""
    accel_min_mps2: float = -8.0
    accel_max_mps2: float = 5.0
    jerk_max_mps3: float = 15.0
    """Plausibility limits; points beyond them are repaired (Punzo et al. 2011 use |jerk| 15)."""
    repair_width_s: float = 2.0
    """Half-window of the cubic fit that replaces positions around an implausible point
    (grows 1.5x per pass), seconds."""
    repair_margin_s: float = 0.5
    """Half-width of the repaired stretch around each implausible point, seconds."""
    repair_passes: int = 4
    lane_hysteresis_m: float = 0.4
    """A vehicle is in a new lane only once its front centre is this far past the lane line."""


def _groups(df: pd.DataFrame, key: str = "vehicle_id") -> Groups:
    return Groups.from_ids(df[key].to_numpy())


def _time_s(df: pd.DataFrame) -> np.ndarray:
    return df["frame"].to_numpy() * FRAME_S


def rows_by_vehicle(source_id: np.ndarray) -> dict[str, int]:
    """Rows per NGSIM Vehicle_ID among ``source_id`` (JSON keys, so strings), for the quality report."""
    ids, counts = np.unique(np.asarray(source_id, dtype=np.int64), return_counts=True)
    return {str(int(i)): int(n) for i, n in zip(ids, counts, strict=True)}


def removal(reason: str, source_id: np.ndarray) -> dict:
    """The record of rows a step removed: its reason, row count and :func:`rows_by_vehicle`."""
    return {"reason": reason, "rows": int(np.size(source_id)), "vehicles": rows_by_vehicle(source_id)}


def deduplicate(df: pd.DataFrame, cfg: CleanConfig) -> tuple[pd.DataFrame, dict]:
    """Sort by (source id, frame) and keep the first of rows repeating a (source id, frame).

    Repeats at the first row's position (within ``cfg.duplicate_tolerance_m``) are the same
    observation twice; farther ones contradict it. Both kinds are removed and counted apart.
    """
    df = df.sort_values(["source_id", "frame"], kind="stable", ignore_index=True)
    dup = df.duplicated(["source_id", "frame"], keep="first").to_numpy()
    by = df.groupby(["source_id", "frame"], sort=False)
    dist = np.hypot(df["x_m"].to_numpy() - by["x_m"].transform("first").to_numpy(),
                    df["y_m"].to_numpy() - by["y_m"].transform("first").to_numpy())
    conflicting = dup & (dist > cfg.duplicate_tolerance_m)
    src = df["source_id"].to_numpy()
    return df[~dup].reset_index(drop=True), {
        "duplicate_rows_removed": int(dup.sum()),
        "conflicting_duplicates": int(conflicting.sum()),
        "vehicles_with_duplicates": int(df.loc[dup, "source_id"].nunique()),
        "removed": [removal("repeated (Vehicle_ID, Frame_ID) row at the same position", src[dup & ~conflicting]),
                    removal("repeated (Vehicle_ID, Frame_ID) row contradicting the first one's position",
                            src[conflicting])],
    }


def _jumps(df: pd.DataFrame, cfg: CleanConfig) -> tuple[np.ndarray, np.ndarray]:
    """Per row (sorted by source id and frame): whether it continues the previous row's vehicle
    within ``cfg.split_gap_frames``, and whether the step from that row implies more than
    ``cfg.split_speed_mps``."""
    src, frame = df["source_id"].to_numpy(), df["frame"].to_numpy()
    dframe = np.r_[1, np.diff(frame)]
    same = np.r_[False, src[1:] == src[:-1]] & (dframe <= cfg.split_gap_frames)
    step_m = np.r_[0.0, np.hypot(np.diff(df["x_m"].to_numpy()), np.diff(df["y_m"].to_numpy()))]
    return same, same & (step_m / np.maximum(dframe, 1) / FRAME_S > cfg.split_speed_mps)


def repair_spikes(df: pd.DataFrame, cfg: CleanConfig) -> tuple[pd.DataFrame, dict]:
    """Re-interpolate absurd points: runs of at most ``cfg.spike_max_frames`` rows that a vehicle
    enters and leaves by impossible jumps while the rows around them are consistent.

    Without this, one absurd row would make :func:`split_reused_ids` cut its trajectory in
    three. A jump that is not followed by a jump back is left for the split (a reused id).
    """
    same, fast = _jumps(df, cfg)
    x, y = df["x_m"].to_numpy().copy(), df["y_m"].to_numpy().copy()
    frame = df["frame"].to_numpy()
    spike = np.zeros(len(df), dtype=bool)
    starts = np.flatnonzero(fast)
    for s in starts:  # implausible jumps are rare: a loop over them, not over rows
        if spike[s]:
            continue
        for e in range(s + 1, min(s + cfg.spike_max_frames, len(df) - 1) + 1):
            if not same[e]:
                break
            if not fast[e]:
                continue
            gap_s = (frame[e] - frame[s - 1]) * FRAME_S
            bridge = np.hypot(x[e] - x[s - 1], y[e] - y[s - 1]) / gap_s
            if bridge <= cfg.split_speed_mps:
                w = (frame[s:e] - frame[s - 1]) / (frame[e] - frame[s - 1])
                x[s:e] = x[s - 1] + w * (x[e] - x[s - 1])
                y[s:e] = y[s - 1] + w * (y[e] - y[s - 1])
                spike[s:e] = True
                break
    src = df["source_id"].to_numpy()
    return df.assign(x_m=x, y_m=y), {
        "absurd_points_repaired": int(spike.sum()),
        "vehicles_repaired": rows_by_vehicle(src[spike]),
    }


def crop_to_network(df: pd.DataFrame, cfg: CleanConfig) -> tuple[pd.DataFrame, dict]:
    """Remove the rows outside the network (``cfg.area_x_m`` x ``cfg.area_y_m``): SUMO cannot hold
    them. A vehicle recorded only there is removed whole; both are counted by vehicle."""
    x, y = df["x_m"].to_numpy(), df["y_m"].to_numpy()
    (x0, x1), (y0, y1) = cfg.area_x_m, cfg.area_y_m
    out = ~((x >= x0) & (x <= x1) & (y >= y0) & (y <= y1))
    src = df["source_id"].to_numpy()
    gone = np.setdiff1d(np.unique(src[out]), np.unique(src[~out]))
    return df[~out].reset_index(drop=True), {
        "rows_outside": int(out.sum()),
        "vehicles_removed_whole": int(gone.size),
        "removed": [removal(f"outside the network (x in [{x0:g}, {x1:g}] m, y in [{y0:g}, {y1:g}] m)",
                            src[out])],
    }


def split_reused_ids(df: pd.DataFrame, cfg: CleanConfig) -> tuple[pd.DataFrame, dict]:
    """Split each Vehicle_ID where its frames jump or its position jumps impossibly far.

    NGSIM reuses ids for unrelated vehicles. The first piece keeps the NGSIM id as ``vehicle_id``;
    later pieces get new ids above the largest NGSIM id; ``source_id`` keeps the NGSIM id.
    """
    df = df.sort_values(["source_id", "frame"], kind="stable", ignore_index=True)
    src = df["source_id"].to_numpy()
    frame = df["frame"].to_numpy()
    x, y = df["x_m"].to_numpy(), df["y_m"].to_numpy()
    same = np.r_[False, src[1:] == src[:-1]]
    dframe = np.r_[1, np.diff(frame)]
    step_m = np.r_[0.0, np.hypot(np.diff(x), np.diff(y))]
    with np.errstate(divide="ignore", invalid="ignore"):
        implied = step_m / np.maximum(dframe, 1) / FRAME_S
    cut = same & ((dframe > cfg.split_gap_frames) | (implied > cfg.split_speed_mps))
    new_traj = ~same | cut
    traj = np.cumsum(new_traj) - 1
    later = cut  # starts of second and later pieces
    next_id = int(src.max()) + 1 if src.size else 1
    piece_ids = np.where(later[new_traj], next_id + np.cumsum(later[new_traj]) - 1, src[new_traj])
    out = df.assign(vehicle_id=piece_ids[traj].astype(np.int64))
    return out, {
        "ids_split": int(np.unique(src[cut]).size),
        "new_trajectories": int(cut.sum()),
        "trajectories": int(new_traj.sum()),
    }


def fill_gaps(df: pd.DataFrame, cfg: CleanConfig) -> tuple[pd.DataFrame, dict]:
    """Insert missing frames inside each trajectory: positions and dimensions linearly
    interpolated, other fields taken from the previous frame."""
    g = _groups(df)
    frame = df["frame"].to_numpy()
    first, last = frame[g.start], frame[g.start + g.length - 1]
    n_full = last - first + 1
    missing = int(n_full.sum() - len(df))
    if missing == 0:
        return df, {"frames_filled": 0, "trajectories_with_gaps": 0}
    code = np.repeat(np.arange(g.start.size), n_full)
    offsets = np.r_[0, np.cumsum(n_full)[:-1]]
    full_frame = first[code] + np.arange(code.size) - offsets[code]
    big = float(frame.max() - frame.min() + 2)
    key_old = g.code * big + (frame - frame.min())
    key_new = code * big + (full_frame - frame.min())
    prev = np.searchsorted(key_old, key_new, side="right") - 1
    cols = {}
    for name in df.columns:
        if name in ("x_m", "y_m", "length_m", "width_m", "global_time_ms", "raw_speed_mps",
                    "raw_accel_mps2"):
            vals = np.interp(key_new, key_old, df[name].to_numpy().astype(float))
            cols[name] = vals.round().astype(np.int64) if name == "global_time_ms" else vals
        else:
            cols[name] = df[name].to_numpy()[prev] if name != "frame" else full_frame
    out = pd.DataFrame(cols)
    out["period"] = out["period"].astype("string")
    return out, {"frames_filled": missing, "trajectories_with_gaps": int((n_full > g.length).sum())}


def drop_short(df: pd.DataFrame, cfg: CleanConfig) -> tuple[pd.DataFrame, dict]:
    """Drop trajectories with fewer than ``cfg.min_frames`` frames (the user's explicit choice;
    the default 0 keeps every trajectory)."""
    g = _groups(df)
    short = g.size < cfg.min_frames
    return df[~short].reset_index(drop=True), {
        "trajectories_dropped": int((g.length < cfg.min_frames).sum()),
        "rows_dropped": int(short.sum()),
        "min_frames": cfg.min_frames,
        "removed": [removal(f"trajectory shorter than --min-frames {cfg.min_frames}",
                            df["source_id"].to_numpy()[short])],
    }


def remove_outliers(df: pd.DataFrame, cfg: CleanConfig) -> tuple[pd.DataFrame, dict]:
    """Remove position outliers and re-interpolate them (Montanino & Punzo 2015, step 1).

    A point is an outlier when it lies farther from a local straight-line fit of its trajectory
    (Gaussian weights, ``cfg.outlier_window_s``) than ``cfg.outlier_sigmas`` robust standard
    deviations of all residuals, and at least ``cfg.outlier_min_m``. Repeated
    ``cfg.outlier_passes`` times, as removing a large outlier uncovers smaller ones next to it.
    Only trajectories of at least one full window (``2 * reach + 1`` frames) are tested: in a
    shorter one the reference line rests on a few noisy points, and re-interpolating from the
    one or two left would flatten a moving vehicle.
    """
    g = _groups(df)
    reach = max(1, int(round(3 * cfg.outlier_window_s / FRAME_S)))
    testable = g.size >= 2 * reach + 1
    kernel = np.exp(-0.5 * (np.arange(reach + 1) * FRAME_S / cfg.outlier_window_s) ** 2)
    kernel[0] = 0.0  # leave the point itself out of its own reference fit
    out = {}
    removed = np.zeros(len(df), dtype=bool)
    for col in ("x_m", "y_m"):
        v = df[col].to_numpy().astype(float)
        for _ in range(cfg.outlier_passes):
            resid = v - local_polynomial_filter(v, g, kernel, degree=1)
            scale = 1.4826 * np.median(np.abs(resid[testable])) if testable.any() else 0.0
            bad = testable & (np.abs(resid) > max(cfg.outlier_sigmas * scale, cfg.outlier_min_m))
            if not bad.any():
                break
            v = interpolate_rows(v, bad, g)
            removed |= bad
        out[col] = v
    return df.assign(**out), {"outlier_points_replaced": int(removed.sum())}


def smooth_positions(df: pd.DataFrame, cfg: CleanConfig) -> tuple[pd.DataFrame, dict]:
    """Smooth x and y of every trajectory with the configured smoother."""
    g = _groups(df)
    x, y = df["x_m"].to_numpy(), df["y_m"].to_numpy()
    xs, ys = smooth(x, g, cfg.smoother), smooth(y, g, cfg.smoother)
    return df.assign(x_m=xs, y_m=ys), {
        "method": cfg.smoother.method,
        "rms_change_x_m": float(np.sqrt(np.mean((xs - x) ** 2))) if x.size else 0.0,
        "rms_change_y_m": float(np.sqrt(np.mean((ys - y) ** 2))) if y.size else 0.0,
    }


def kinematics(x_m: np.ndarray, y_m: np.ndarray, time_s: np.ndarray, g: Groups,
               heading_min_speed_mps: float = 1.0) -> dict[str, np.ndarray]:
    """Speed, acceleration, jerk, heading and yaw rate derived from positions alone.

    v = |dp/dt| (central differences), a = dv/dt, jerk = da/dt, heading = atan2(dy/dt, dx/dt),
    held from the last moving frame while slower than ``heading_min_speed_mps``.
    """
    vx, vy = gradient(x_m, time_s, g), gradient(y_m, time_s, g)
    speed = np.hypot(vx, vy)
    heading = forward_fill(np.arctan2(vy, vx), speed >= heading_min_speed_mps, g)
    return {"speed_mps": speed, "heading_rad": heading, **speed_derivatives(speed, heading, time_s, g)}


def speed_derivatives(speed_mps: np.ndarray, heading_rad: np.ndarray, time_s: np.ndarray,
                      g: Groups) -> dict[str, np.ndarray]:
    """Acceleration a = dv/dt, jerk = da/dt and yaw rate = d heading/dt per trajectory, by
    central differences (one-sided at each trajectory's ends; see :func:`gradient`)."""
    accel = gradient(speed_mps, time_s, g)
    return {"accel_mps2": accel, "jerk_mps3": gradient(accel, time_s, g),
            "yaw_rate_radps": angle_gradient(heading_rad, time_s, g)}


def distance_error(df: pd.DataFrame, min_distance_m: float = 10.0) -> np.ndarray:
    """Per trajectory: |integral of speed dt - path length| / path length (trajectories > 10 m)."""
    g = _groups(df)
    t, v = _time_s(df), df["speed_mps"].to_numpy()
    x, y = df["x_m"].to_numpy(), df["y_m"].to_numpy()
    inner = ~g.first
    dt = np.where(inner, t - np.r_[t[0], t[:-1]], 0.0) if t.size else t
    area = np.where(inner, 0.5 * (v + np.r_[0.0, v[:-1]]) * dt, 0.0) if t.size else t
    step = np.where(inner, np.hypot(np.diff(x, prepend=0.0), np.diff(y, prepend=0.0)), 0.0)
    integral, path = segment_sum(area, g), segment_sum(step, g)
    keep = path > min_distance_m
    return np.abs(integral[keep] - path[keep]) / path[keep]


def derive_kinematics(df: pd.DataFrame, cfg: CleanConfig) -> tuple[pd.DataFrame, dict]:
    """Re-derive speed, acceleration, jerk, heading and yaw rate from the (smoothed) positions."""
    g = _groups(df)
    out = df.assign(**kinematics(df["x_m"].to_numpy(), df["y_m"].to_numpy(), _time_s(df), g,
                                 cfg.heading_min_speed_mps))
    err = distance_error(out)
    return out, {"max_distance_error_pct": float(100 * err.max()) if err.size else 0.0}


def _implausible(df: pd.DataFrame, cfg: CleanConfig) -> np.ndarray:
    a, j = df["accel_mps2"].to_numpy(), df["jerk_mps3"].to_numpy()
    return (a < cfg.accel_min_mps2) | (a > cfg.accel_max_mps2) | (np.abs(j) > cfg.jerk_max_mps3)


def repair_implausible(df: pd.DataFrame, cfg: CleanConfig) -> tuple[pd.DataFrame, dict]:
    """Repair implausible accelerations and jerks by re-fitting the positions around them.

    Around each flagged point the positions are blended towards a cubic Savitzky-Golay fit over a
    wider window (cubic, so a braking or accelerating vehicle is not biased), with a weight that is
    1 near the point and falls linearly to 0: the trajectory stays continuous, and speed,
    acceleration and jerk stay derived from the positions. Repeated with a wider window while
    implausible points remain (at most ``cfg.repair_passes`` passes).
    """
    g = _groups(df)
    t = _time_s(df)
    flagged = _implausible(df, cfg)
    before = int(flagged.sum())
    margin = max(1, int(round(cfg.repair_margin_s / FRAME_S)))
    x, y = df["x_m"].to_numpy().copy(), df["y_m"].to_numpy().copy()
    touched = np.zeros(len(df), dtype=bool)
    half = max(2, int(round(cfg.repair_width_s / FRAME_S)))
    first_window = 2 * half + 1
    passes = 0
    while flagged.any() and passes < cfg.repair_passes:
        window = 2 * half + 1
        core = dilate(flagged, g, 2 * margin)
        weight = symmetric_kernel_filter(core.astype(float), g, np.ones(margin + 1))
        weight = np.where(dilate(flagged, g, margin), 1.0, weight)
        fits = weight > 0
        # fit only the trajectories that need it (usually a handful)
        rows = np.isin(g.code, np.unique(g.code[fits]))
        sub = Groups.from_ids(g.code[rows])
        w = weight[rows]
        x[rows] = (1 - w) * x[rows] + w * savgol(x[rows], sub, window, 3)
        y[rows] = (1 - w) * y[rows] + w * savgol(y[rows], sub, window, 3)
        touched |= fits
        kin = kinematics(x, y, t, g, cfg.heading_min_speed_mps)
        a, j = kin["accel_mps2"], kin["jerk_mps3"]
        flagged = (a < cfg.accel_min_mps2) | (a > cfg.accel_max_mps2) | (np.abs(j) > cfg.jerk_max_mps3)
        half = int(round(half * 1.5))
        passes += 1
    # a track shorter than the repair window cannot be re-fitted with a wider one: a straight line
    # over the whole track (constant velocity) is all its few noisy frames support
    short = np.isin(g.code, np.unique(g.code[flagged & (g.size < first_window)]))
    if short.any():
        sub = Groups.from_ids(g.code[short])
        whole = np.ones(int(sub.size.max()) + 1)
        x[short] = local_polynomial_filter(x[short], sub, whole, degree=1)
        y[short] = local_polynomial_filter(y[short], sub, whole, degree=1)
        touched |= short
    out = df.assign(x_m=x, y_m=y, **kinematics(x, y, t, g, cfg.heading_min_speed_mps))
    return out, {
        "short_tracks_made_straight": int(np.unique(g.code[short]).size),
        "implausible_points_before": before,
        "implausible_points_after": int(_implausible(out, cfg).sum()),
        "points_adjusted": int(touched.sum()),
        "passes": passes,
    }


def unify_dimensions(df: pd.DataFrame, cfg: CleanConfig) -> tuple[pd.DataFrame, dict]:
    """One length and width per trajectory (the median) and one class (the most frequent)."""
    by = df.groupby("vehicle_id", sort=False)
    length = by["length_m"].transform("median").to_numpy()
    width = by["width_m"].transform("median").to_numpy()
    varying = (by["length_m"].transform("nunique") > 1) | (by["width_m"].transform("nunique") > 1)
    counts = df.groupby(["vehicle_id", "v_class"], sort=False).size().rename("n").reset_index()
    mode = counts.sort_values(["vehicle_id", "n"], ascending=[True, False]).drop_duplicates("vehicle_id")
    v_class = df["vehicle_id"].map(mode.set_index("vehicle_id")["v_class"]).to_numpy().astype(np.int8)
    return df.assign(length_m=length, width_m=width, v_class=v_class), {
        "trajectories_with_varying_dimensions": int(df.loc[varying.to_numpy(), "vehicle_id"].nunique()),
        "rows_changed": int(((np.abs(length - df["length_m"].to_numpy()) > 1e-9)
                             | (np.abs(width - df["width_m"].to_numpy()) > 1e-9)).sum()),
        "rows_class_changed": int((v_class != df["v_class"].to_numpy()).sum()),
    }


def lanes_from_position(x_m: np.ndarray, y_m: np.ndarray, g: Groups, hysteresis_m: float) -> np.ndarray:
    """NGSIM lane ids from the lateral position, with hysteresis.

    A row is *sure* of its lane when its front centre is at least ``hysteresis_m`` inside the lane
    lines; other rows keep the lane of the last sure row of the trajectory (a Schmitt trigger),
    so noise near a lane line cannot make the lane flicker. Right of lane 6 is lane 7 (the
    Powell Street ramp, then its acceleration lane) upstream of the merge's end and lane 9
    (shoulder) downstream of it.
    """
    depth = -np.asarray(y_m, dtype=float) / net.LANE_WIDTH_M  # lane-widths from the left edge
    lane = net.lane_from_y(y_m)
    into = (depth - (lane - 1)) * net.LANE_WIDTH_M
    sure = np.minimum(into, net.LANE_WIDTH_M - into) >= hysteresis_m
    lane = np.clip(lane, 1, net.MAINLINE_LANES + 1)
    sure |= (depth < 0) | (depth > net.MAINLINE_LANES + 1)
    right = lane > net.MAINLINE_LANES
    ramp = np.asarray(x_m) < net.MERGE_END_X_M  # the ramp beside lane 6, then its acceleration lane
    lane = np.where(right, np.where(ramp, net.RAMP_LANE_ID, net.SHOULDER_LANE_ID), lane)
    return forward_fill(lane, sure, g).astype(np.int8)


def derive_lanes(df: pd.DataFrame, cfg: CleanConfig) -> tuple[pd.DataFrame, dict]:
    """Lane ids re-derived from the (smoothed) lateral position with hysteresis."""
    g = _groups(df)
    lane = lanes_from_position(df["x_m"].to_numpy(), df["y_m"].to_numpy(), g, cfg.lane_hysteresis_m)
    raw = df["raw_lane"].to_numpy()
    return df.assign(lane=lane), {
        "raw_lane_changes": count_changes(raw, g),
        "lane_changes": count_changes(lane, g),
        "rows_lane_changed": int((lane != raw).sum()),
        "rows_lane_7": int((lane == net.RAMP_LANE_ID).sum()),
        "rows_lane_9": int((lane == net.SHOULDER_LANE_ID).sum()),
    }


def raw_lanes(df: pd.DataFrame, cfg: CleanConfig) -> tuple[pd.DataFrame, dict]:
    """Used when ``lanes`` is switched off: the lane column is NGSIM's own Lane_ID."""
    return df.assign(lane=df["raw_lane"].to_numpy().astype(np.int8)), {}


def leaders_and_followers(frame: np.ndarray, lane: np.ndarray, x_m: np.ndarray,
                          ids: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per row: id of the vehicle ahead and behind in the same lane and frame (0 = none), and
    the row index of the one ahead (-1 = none). Vectorised: one sort by (frame, lane, x)."""
    if len(frame) == 0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty.copy(), empty.copy()
    order = np.lexsort((x_m, lane, frame))
    f, ln = frame[order], lane[order]
    same_next = np.r_[(f[1:] == f[:-1]) & (ln[1:] == ln[:-1]), False]
    same_prev = np.r_[False, same_next[:-1]]
    ids_sorted = ids[order]
    leader = np.where(same_next, np.r_[ids_sorted[1:], 0], 0)
    follower = np.where(same_prev, np.r_[0, ids_sorted[:-1]], 0)
    leader_row = np.where(same_next, np.r_[order[1:], -1], -1)
    out_leader, out_follower, out_row = (np.empty_like(leader), np.empty_like(follower),
                                         np.empty_like(leader_row))
    out_leader[order], out_follower[order], out_row[order] = leader, follower, leader_row
    return out_leader, out_follower, out_row


def find_neighbours(df: pd.DataFrame, cfg: CleanConfig) -> tuple[pd.DataFrame, dict]:
    """Leader and follower of every row; overlaps (the leader's rear behind our front) counted."""
    ids = df["vehicle_id"].to_numpy()
    x = df["x_m"].to_numpy()
    leader, follower, row = leaders_and_followers(df["frame"].to_numpy(), df["lane"].to_numpy(), x, ids)
    has = row >= 0
    gap = np.full(len(df), np.inf)
    gap[has] = x[row[has]] - df["length_m"].to_numpy()[row[has]] - x[has]
    overlap = gap < 0
    pairs = pd.DataFrame({"follower": ids[overlap], "leader": leader[overlap], "gap_m": gap[overlap]})
    worst = (pairs.groupby(["follower", "leader"], as_index=False)["gap_m"].min()
             .sort_values("gap_m").head(10))
    return df.assign(leader_id=leader.astype(np.int64), follower_id=follower.astype(np.int64)), {
        "overlap_rows": int(overlap.sum()),
        "overlapping_pairs": int(len(pairs.drop_duplicates(["follower", "leader"]))),
        "worst_overlaps": worst.to_dict("records"),
    }
