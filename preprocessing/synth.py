"""I-80-like NGSIM data without the download: a SUMO microsimulation, written in the raw TXT
layout, then corrupted with the raw data's known errors (REFERENCE.md §1).

1. :func:`simulate` runs SUMO (libsumo, in-process) on ``sumo_networks/i80``: mainline and
   Powell Street on-ramp demand, cars / trucks / motorcycles of varied sizes, smooth lane changes
   (``--lanechange.duration``), and a downstream bottleneck (the speed limit of ``i80_down`` is
   lowered after the warm-up) so that congestion forms and spills back through the study area.
   Vehicles are recorded every 0.1 s while their front is inside the study area.
2. :func:`to_raw` converts that truth to the 18 raw NGSIM columns (feet, ft/s, ms timestamps).
3. :func:`corrupt` adds the raw data's errors: coloured position noise plus outliers, speed and
   acceleration from differencing the noisy positions with the acceleration saturated at
   ±11.2 ft/s², duplicate rows, reused Vehicle_IDs, lane-id flicker near lane lines, wrong and
   varying vehicle dimensions.
"""

from __future__ import annotations

import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

import sumo_networks as net
from ngsim_gail.base.errors import BadInputError
from ngsim_gail.base.outputs import atomic_path, refuse_existing, staged_dir, write_json, write_text
from ngsim_gail.base.schema import FRAME_S, RAW_COLUMNS

from .grouped import Groups, symmetric_kernel_filter
from .ngsim_io import format_raw_txt, period_epoch_ms
from .steps import lanes_from_position, leaders_and_followers

ACC_SATURATION_FTPS2 = 11.2
"""Raw I-80 v_Acc is saturated at this magnitude (ft/s²)."""

# (id, vClass, NGSIM class, length m, width m, accel, decel, share of its class)
VEHICLE_TYPES: tuple[tuple, ...] = (
    ("car_small", "passenger", 2, 3.9, 1.70, 2.6, 4.5, 0.30),
    ("car_mid", "passenger", 2, 4.6, 1.80, 2.6, 4.5, 0.40),
    ("car_large", "passenger", 2, 5.3, 1.95, 2.3, 4.5, 0.30),
    ("truck_box", "truck", 3, 9.5, 2.50, 1.3, 4.0, 0.6),
    ("truck_semi", "truck", 3, 16.5, 2.55, 1.0, 4.0, 0.4),
    ("motorcycle", "motorcycle", 1, 2.2, 0.80, 3.5, 6.0, 1.0),
)


@dataclass(frozen=True)
class SynthConfig:
    """What to simulate and how to corrupt it. Defaults give one I-80 period (15 min)."""

    duration_s: float = 900.0
    """Recorded duration, seconds (one NGSIM period is 900 s); rows scale with it."""
    warmup_s: float = 60.0
    """Simulated before recording starts, so the study area is already filled."""
    mainline_veh_per_h: float = 7000.0
    ramp_veh_per_h: float = 700.0
    truck_share: float = 0.04
    motorcycle_share: float = 0.01
    bottleneck_speed_mps: float = 5.8
    """Speed limit set on i80_down from ``bottleneck_from_s``: the queue grows upstream from there."""
    bottleneck_from_s: float | None = None
    """Simulation time (s) from which the bottleneck applies; None: once recording starts."""
    record_x_m: tuple[float, float] = (0.0, net.STUDY_LENGTH_M)
    """Vehicles are recorded while their front's x (m) lies in this range (default: the study area)."""
    period: str = "0400-0415"
    first_frame: int = 12
    seed: int = 0
    # corruption (REFERENCE.md §1)
    noise_long_m: float = 0.3
    """Std of the coloured longitudinal position noise, metres."""
    noise_lat_m: float = 0.15
    noise_corr_s: float = 0.1
    """Correlation width of the position noise (std of its Gaussian kernel), seconds."""
    noise_white_m: float = 0.01
    difference_half_frames: int = 3
    """v_Vel and v_Acc are central differences over +-3 frames of the noisy series."""
    outlier_rate: float = 0.002
    """Share of rows that start a 1-3 frame position outlier."""
    outlier_m: float = 1.5
    duplicate_rate: float = 0.005
    reuse_share: float = 0.03
    """Share of vehicles that are given the id of a vehicle that left earlier."""
    flicker_band_m: float = 0.6
    flicker_prob: float = 0.3
    dimension_error: float = 0.06
    """Relative std of each vehicle's (constant) length error."""
    varying_dimension_share: float = 0.15
    """Share of vehicles whose recorded dimensions vary from frame to frame."""


# ----------------------------------------------------------------------------------------------
# 1. SUMO microsimulation


def _routes_xml(cfg: SynthConfig) -> str:
    end = cfg.warmup_s + cfg.duration_s
    classes = {2: 1.0 - cfg.truck_share - cfg.motorcycle_share, 3: cfg.truck_share, 1: cfg.motorcycle_share}
    vtypes = "\n".join(
        f'    <vType id="{tid}" vClass="{vc}" length="{ln}" width="{wd}" accel="{ac}" decel="{de}" '
        f'carFollowModel="EIDM" tau="1.2" minGap="2.0" speedFactor="normc(1.05,0.1,0.8,1.3)" lcSpeedGain="1.5" '
        f'probability="{share * classes[cls]:.5f}"/>'
        for tid, vc, cls, ln, wd, ac, de, share in VEHICLE_TYPES)
    per_lane = cfg.mainline_veh_per_h / net.MAINLINE_LANES / 3600.0
    flows = "\n".join(
        f'  <flow id="main{lane}" type="mix" route="r_main" begin="0" end="{end}" probability="{per_lane:.5f}" '
        f'departLane="{lane}" departSpeed="desired" departPos="base"/>' for lane in range(net.MAINLINE_LANES))
    return f"""<routes>
  <vTypeDistribution id="mix">
{vtypes}
  </vTypeDistribution>
  <route id="r_main" edges="{' '.join(net.ROUTE_MAINLINE)}"/>
  <route id="r_ramp" edges="{' '.join(net.ROUTE_RAMP)}"/>
{flows}
  <flow id="ramp" type="mix" route="r_ramp" begin="0" end="{end}"
        probability="{cfg.ramp_veh_per_h / 3600.0:.5f}" departLane="0" departSpeed="desired"/>
</routes>
"""


def simulate(cfg: SynthConfig, progress: bool = True) -> pd.DataFrame:
    """Run SUMO and return the truth: one row per vehicle and 0.1 s frame inside
    ``cfg.record_x_m`` (the study area by default).

    Columns: sumo_id, true_id, frame, x_m, y_m, heading_rad, speed_mps, accel_mps2, length_m,
    width_m, v_class, lane. libsumo holds one simulation per process and a second start silently
    replaces the first, so when this process already runs one (an environment, say) the
    simulation runs in a fresh child process instead.
    """
    import libsumo

    if libsumo.simulation.isLoaded():
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor
        with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
            return pool.submit(_simulate_here, cfg, progress).result()
    return _simulate_here(cfg, progress)


def _simulate_here(cfg: SynthConfig, progress: bool) -> pd.DataFrame:
    import libsumo as traci  # started and closed here
    from libsumo import constants as tc

    with tempfile.TemporaryDirectory() as tmp:
        routes = Path(tmp) / "synth.rou.xml"
        routes.write_text(_routes_xml(cfg))
        traci.start(["sumo", "-n", str(net.I80_NET), "-r", str(routes), "--step-length", str(FRAME_S),
                     "--seed", str(cfg.seed), "--no-step-log", "true", "--no-warnings", "true",
                     "--time-to-teleport", "-1", "--collision.action", "none",
                     "--lanechange.duration", "3", "--step-method.ballistic", "true",
                     "--default.speeddev", "0.1"])
    variables = [tc.VAR_POSITION, tc.VAR_ANGLE, tc.VAR_SPEED, tc.VAR_ACCELERATION]
    dims: dict[str, tuple[float, float, int]] = {}
    class_of = {vc: cls for _, vc, cls, *_ in VEHICLE_TYPES}
    cols: dict[str, list] = {k: [] for k in ("sumo_id", "frame", "x_m", "y_m", "angle_deg", "speed_mps",
                                             "accel_mps2")}
    n_warm = int(round(cfg.warmup_s / FRAME_S))
    n_steps = n_warm + int(round(cfg.duration_s / FRAME_S))
    n_bottleneck = n_warm if cfg.bottleneck_from_s is None else int(round(cfg.bottleneck_from_s / FRAME_S))
    x_lo, x_hi = cfg.record_x_m
    try:
        for step in tqdm(range(n_steps), desc="SUMO", unit="step", disable=not progress,
                         mininterval=1.0, leave=False):
            traci.simulationStep()
            for vid in traci.simulation.getDepartedIDList():
                traci.vehicle.subscribe(vid, variables)
                dims[vid] = (traci.vehicle.getLength(vid), traci.vehicle.getWidth(vid),
                             class_of[traci.vehicle.getVehicleClass(vid)])
            if step == n_bottleneck:
                for edge_lane in range(net.MAINLINE_LANES):
                    traci.lane.setMaxSpeed(f"{net.EDGE_DOWN}_{edge_lane}", cfg.bottleneck_speed_mps)
            if step < n_warm:
                continue
            frame = cfg.first_frame + step - n_warm
            for vid, res in traci.vehicle.getAllSubscriptionResults().items():
                x, y = res[tc.VAR_POSITION]
                if x_lo <= x <= x_hi:
                    cols["sumo_id"].append(vid)
                    cols["frame"].append(frame)
                    cols["x_m"].append(x)
                    cols["y_m"].append(y)
                    cols["angle_deg"].append(res[tc.VAR_ANGLE])
                    cols["speed_mps"].append(res[tc.VAR_SPEED])
                    cols["accel_mps2"].append(res[tc.VAR_ACCELERATION])
    finally:
        traci.close()
    truth = pd.DataFrame(cols)
    truth.insert(4, "heading_rad", net.sumo_angle_to_heading(truth.pop("angle_deg").to_numpy()))
    d = np.array([dims[v] for v in truth["sumo_id"].unique()]) if len(truth) else np.zeros((0, 3))
    lookup = pd.DataFrame(d, columns=["length_m", "width_m", "v_class"], index=truth["sumo_id"].unique())
    truth = truth.join(lookup, on="sumo_id")
    truth["v_class"] = truth["v_class"].astype(np.int8)
    # NGSIM ids: 1.. in order of first appearance
    first = truth.groupby("sumo_id", sort=False)["frame"].min().sort_values(kind="stable")
    truth["true_id"] = truth["sumo_id"].map(pd.Series(np.arange(1, first.size + 1), index=first.index))
    truth = truth.sort_values(["true_id", "frame"], ignore_index=True)
    g = Groups.from_ids(truth["true_id"].to_numpy())
    truth["lane"] = lanes_from_position(truth["x_m"].to_numpy(), truth["y_m"].to_numpy(), g, 0.0)
    # SUMO reports the acceleration of the step that ends at t (speed is piecewise linear with the
    # ballistic update); the acceleration *at* t is the mean of the steps on either side of it
    a = truth["accel_mps2"].to_numpy()
    truth["accel_mps2"] = np.where(g.last, a, 0.5 * (a + np.r_[a[1:], 0.0]))
    return truth


# ----------------------------------------------------------------------------------------------
# 2. The raw NGSIM layout


def to_raw(df: pd.DataFrame, id_col: str, speed_mps: np.ndarray, accel_mps2: np.ndarray,
           lane: np.ndarray, length_m: np.ndarray, width_m: np.ndarray, cfg: SynthConfig) -> pd.DataFrame:
    """The 18 NGSIM columns (feet, ft/s, ft/s², ms) for rows sorted by (``id_col``, frame)."""
    ids = df[id_col].to_numpy()
    frame = df["frame"].to_numpy()
    x, y = df["x_m"].to_numpy(), df["y_m"].to_numpy()
    local_x, local_y = net.network_to_ngsim(x, y)
    # State Plane (EPSG:2227) feet: a fixed rotation and offset near Emeryville; illustrative only
    bearing = np.radians(20.0)
    gx = 6_042_000.0 + local_y * np.sin(bearing) + local_x * np.cos(bearing)
    gy = 2_133_000.0 + local_y * np.cos(bearing) - local_x * np.sin(bearing)
    leader, follower, lead_row = leaders_and_followers(frame, lane, x, ids)
    has = lead_row >= 0
    headway_m = np.zeros(len(df))
    headway_m[has] = x[lead_row[has]] - x[has]
    with np.errstate(divide="ignore", invalid="ignore"):
        time_headway = np.where(has & (speed_mps > 0), headway_m / speed_mps, 0.0)
    time_headway = np.where(has & (speed_mps <= 0), 9999.99, time_headway)
    total = pd.Series(ids).map(pd.Series(ids).value_counts()).to_numpy()
    epoch = period_epoch_ms(cfg.period) - 65_000  # recordings start a little before the quarter hour
    return pd.DataFrame({
        "Vehicle_ID": ids, "Frame_ID": frame, "Total_Frames": total,
        "Global_Time": epoch + frame * int(FRAME_S * 1000),
        "Local_X": local_x, "Local_Y": local_y, "Global_X": gx, "Global_Y": gy,
        "v_Length": length_m / net.FT_TO_M, "v_Width": width_m / net.FT_TO_M,
        "v_Class": df["v_class"].to_numpy(), "v_Vel": speed_mps / net.FT_TO_M,
        "v_Acc": accel_mps2 / net.FT_TO_M, "Lane_ID": lane, "Preceding": leader, "Following": follower,
        "Space_Headway": headway_m / net.FT_TO_M, "Time_Headway": time_headway,
    })[list(RAW_COLUMNS)]


# ----------------------------------------------------------------------------------------------
# 3. Corruption


def _coloured_noise(rng: np.random.Generator, g: Groups, std: float, width_s: float) -> np.ndarray:
    """Tracking noise: white noise smoothed by a Gaussian of ``width_s`` within each trajectory,
    scaled to ``std``."""
    reach = max(1, int(round(3 * width_s / FRAME_S)))
    kernel = np.exp(-0.5 * (np.arange(reach + 1) * FRAME_S / width_s) ** 2)
    smooth = symmetric_kernel_filter(rng.standard_normal(g.n_rows), g, kernel)
    return smooth * (std / max(smooth.std(), 1e-12))


def _central_difference(values: np.ndarray, time_s: np.ndarray, g: Groups, half: int) -> np.ndarray:
    """(v[i+half] - v[i-half]) / (t[i+half] - t[i-half]), the stencil cut at each trajectory's ends."""
    hi = np.minimum(g.pos + half, g.size - 1) - g.pos
    lo = g.pos - np.maximum(g.pos - half, 0)
    rows = np.arange(g.n_rows)
    dt = time_s[rows + hi] - time_s[rows - lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(dt > 0, (values[rows + hi] - values[rows - lo]) / dt, 0.0)


def reassign_ids(truth: pd.DataFrame, share: float, rng: np.random.Generator,
                 min_gap_frames: int = 100) -> np.ndarray:
    """Per row, the id as the corrupted file reports it: ``share`` of the vehicles get the id of a
    vehicle that left at least ``min_gap_frames`` frames before they appeared (NGSIM reuses ids)."""
    span = truth.groupby("true_id")["frame"].agg(["min", "max"])
    ids = span.index.to_numpy()
    n_reuse = int(round(share * ids.size))
    takers = rng.permutation(ids)[:n_reuse]
    mapping = dict(zip(ids, ids))
    used: set[int] = set(takers)
    for taker in sorted(takers, key=lambda v: span.at[v, "min"]):  # a few dozen vehicles
        ended = span.index[(span["max"] + min_gap_frames < span.at[taker, "min"])]
        donors = [d for d in ended if d not in used]
        if donors:
            donor = donors[rng.integers(len(donors))]
            mapping[taker] = mapping[donor]
            used.add(donor)
    return truth["true_id"].map(mapping).to_numpy()


def corrupt(truth: pd.DataFrame, cfg: SynthConfig) -> tuple[pd.DataFrame, np.ndarray]:
    """The raw data set: truth with NGSIM-like errors. Returns (raw 18 columns, corrupted id per truth row)."""
    rng = np.random.default_rng(cfg.seed + 1)
    g = Groups.from_ids(truth["true_id"].to_numpy())
    t = truth["frame"].to_numpy() * FRAME_S
    x = truth["x_m"].to_numpy() + _coloured_noise(rng, g, cfg.noise_long_m, cfg.noise_corr_s)
    y = truth["y_m"].to_numpy() + _coloured_noise(rng, g, cfg.noise_lat_m, cfg.noise_corr_s)
    x = x + rng.normal(0, cfg.noise_white_m, x.size)
    y = y + rng.normal(0, cfg.noise_white_m, y.size)
    # outliers: short jumps of the tracked position
    starts = np.flatnonzero(rng.random(x.size) < cfg.outlier_rate)
    jump = rng.normal(0, cfg.outlier_m, starts.size)
    frames = rng.integers(1, 4, starts.size)
    for k in range(3):
        rows = starts + k
        ok = (rows < x.size) & (k < frames)
        ok[ok] = g.code[rows[ok]] == g.code[starts[ok]]
        x[rows[ok]] += jump[ok]
    # speed and acceleration from differencing the noisy positions, as in the raw data
    speed = np.abs(_central_difference(x, t, g, cfg.difference_half_frames))
    accel = _central_difference(speed, t, g, cfg.difference_half_frames)
    sat = ACC_SATURATION_FTPS2 * net.FT_TO_M
    accel = np.clip(accel, -sat, sat)
    # lane ids from the noisy lateral position, plus flicker near the lane lines
    lane = lanes_from_position(truth["x_m"].to_numpy(), y, g, 0.0).astype(np.int64)
    frac = -y / net.LANE_WIDTH_M - (net.lane_from_y(y) - 1)  # lane-widths into the lane from its left line
    near = np.minimum(frac, 1 - frac) * net.LANE_WIDTH_M < cfg.flicker_band_m
    flick = near & (rng.random(y.size) < cfg.flicker_prob) & (lane <= net.MAINLINE_LANES)
    other = np.where(frac < 0.5, lane - 1, lane + 1)
    lane = np.where(flick & (other >= 1) & (other <= net.MAINLINE_LANES), other, lane)
    # dimensions: a per-vehicle error, and frame-to-frame variation for some vehicles
    n_veh = g.start.size
    length = truth["length_m"].to_numpy() * (1 + rng.normal(0, cfg.dimension_error, n_veh))[g.code]
    width = truth["width_m"].to_numpy() * (1 + rng.normal(0, cfg.dimension_error / 2, n_veh))[g.code]
    varying = (rng.random(n_veh) < cfg.varying_dimension_share)[g.code]
    length = np.where(varying, length + rng.normal(0, 0.4, x.size), length)
    width = np.where(varying, width + rng.normal(0, 0.1, x.size), width)
    length, width = np.maximum(length, 1.0), np.maximum(width, 0.5)
    # reused ids, then duplicate rows
    corrupt_id = reassign_ids(truth, cfg.reuse_share, rng)
    noisy = truth.assign(x_m=x, y_m=y, corrupt_id=corrupt_id)
    order = np.lexsort((noisy["frame"].to_numpy(), corrupt_id))
    noisy = noisy.iloc[order].reset_index(drop=True)
    speed, accel, lane, length, width = (a[order] for a in (speed, accel, lane, length, width))
    raw = to_raw(noisy, "corrupt_id", speed, accel, lane, length, width, cfg)
    dup = np.flatnonzero(rng.random(len(raw)) < cfg.duplicate_rate)
    copies = raw.iloc[dup].copy()
    jitter = rng.random(dup.size) < 0.5  # half are exact repeats, half re-measured positions
    copies.loc[jitter, "Local_Y"] = copies.loc[jitter, "Local_Y"] + rng.normal(0, 1.0, jitter.sum())
    raw = pd.concat([raw, copies]).sort_index(kind="stable").reset_index(drop=True)
    return raw, corrupt_id


# ----------------------------------------------------------------------------------------------
# Files


def output_paths(out_dir: Path, period: str) -> dict[str, Path]:
    out_dir = Path(out_dir)
    stem = f"trajectories-{period}"
    return {"raw": out_dir / f"{stem}.txt", "truth_txt": out_dir / f"{stem}.truth.txt",
            "truth": out_dir / f"{stem}.truth.parquet", "config": out_dir / f"{stem}.synth.json"}


def synthesise(out_dir: Path, cfg: SynthConfig, force: bool = False, progress: bool = True) -> dict[str, Path]:
    """Simulate, corrupt and write the raw TXT, the truth (TXT and Parquet) and the config."""
    paths = output_paths(out_dir, cfg.period)
    refuse_existing(paths.values(), force)
    truth = simulate(cfg, progress)
    if truth.empty:
        raise BadInputError("the simulation recorded no vehicle in the study area; increase duration_s")
    with tqdm(total=3, desc="synth: corrupt, write raw, write truth", disable=not progress, leave=False) as bar:
        _corrupt_and_write(truth, cfg, out_dir, bar)
    return paths


def _corrupt_and_write(truth: pd.DataFrame, cfg: SynthConfig, out_dir: Path, bar) -> None:
    raw, corrupt_id = corrupt(truth, cfg)
    bar.update()
    truth = truth.assign(source_id=corrupt_id)
    true_raw = to_raw(truth, "true_id", truth["speed_mps"].to_numpy(), truth["accel_mps2"].to_numpy(),
                      truth["lane"].to_numpy(), truth["length_m"].to_numpy(), truth["width_m"].to_numpy(), cfg)
    with staged_dir(out_dir) as stage:  # the four files appear together, or none
        staged = output_paths(stage, cfg.period)
        write_text(staged["raw"], format_raw_txt(raw))
        bar.update()
        write_text(staged["truth_txt"], format_raw_txt(true_raw))
        with atomic_path(staged["truth"]) as tmp:
            truth.drop(columns=["sumo_id", "heading_rad"]).to_parquet(tmp, index=False)
        bar.update()
        write_json(staged["config"], {"synth": asdict(cfg), "rows": len(raw), "truth_rows": len(truth),
                                      "vehicles": int(truth["true_id"].nunique()), "sumo_net": str(net.I80_NET)})
