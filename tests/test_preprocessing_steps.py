"""Each cleaning step and smoother on small hand-made trajectories with known answers."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import signal

import sumo_networks as net
from ngsim_gail.base.schema import CLEAN_COLUMNS
from preprocessing import steps as st
from preprocessing.grouped import Groups, forward_fill, gradient, interpolate_rows
from preprocessing.pipeline import STEPS, clean
from preprocessing.smoothing import SmootherConfig, butterworth, savgol, sema, smooth
from preprocessing.steps import CleanConfig

CFG = CleanConfig()


def _traj(vid, n, x0=0.0, v=10.0, lane=3, frame0=0, accel=0.0, rng=None, noise=0.0, **extra):
    t = np.arange(n) * 0.1
    x = x0 + v * t + 0.5 * accel * t ** 2
    y = np.full(n, float(net.lane_center_y(lane)))
    if rng is not None:
        x = x + rng.normal(0, noise, n)
        y = y + rng.normal(0, noise / 2, n)
    frames = frame0 + np.arange(n)
    d = {"source_id": vid, "frame": frames, "global_time_ms": 1_113_433_135_000 + frames * 100,
         "x_m": x, "y_m": y, "raw_speed_mps": v + accel * t, "raw_accel_mps2": np.full(n, accel),
         "raw_lane": np.full(n, lane, dtype=np.int8), "length_m": 4.5, "width_m": 1.8,
         "v_class": np.int8(2), "raw_leader": 0, "raw_follower": 0, "period": "0400-0415"}
    d.update(extra)
    return pd.DataFrame(d)


def _frame(*parts):
    df = pd.concat(parts, ignore_index=True)
    df["period"] = df["period"].astype("string")
    return df


# ---------------------------------------------------------------------------------------------
# smoothers: vectorised over vehicles, equal to the per-vehicle reference


@pytest.fixture()
def noisy_group():
    rng = np.random.default_rng(1)
    lens = [150, 21, 400, 60]
    ids = np.repeat(np.arange(len(lens)), lens)
    x = np.concatenate([np.cumsum(rng.uniform(0.5, 1.5, n)) + rng.normal(0, 0.3, n) for n in lens])
    return ids, x, Groups.from_ids(ids)


def test_savgol_equals_scipy_per_vehicle(noisy_group):
    ids, x, g = noisy_group
    ref = np.concatenate([signal.savgol_filter(x[ids == i], 21, 3, mode="interp") for i in np.unique(ids)])
    assert np.allclose(savgol(x, g, 21, 3), ref, atol=1e-8)
    # a window longer than a trajectory: each frame gets the cubic least-squares fit over the
    # frames of the window that exist
    got = savgol(x, g, 101, 3)[ids == 3]  # 60 frames
    xs, t = x[ids == 3], np.arange(60)
    ref = [np.polyval(np.polyfit(t[max(0, i - 50):i + 51] - i, xs[max(0, i - 50):i + 51], 3), 0) for i in t]
    assert np.allclose(got, ref, atol=1e-6)


def test_butterworth_equals_scipy_filtfilt_inside_and_never_mixes_vehicles(noisy_group):
    ids, x, g = noisy_group
    sos = signal.butter(1, 1.0, fs=10.0, output="sos")
    ref = np.concatenate([signal.sosfiltfilt(sos, x[ids == i]) for i in np.unique(ids)])
    got = butterworth(x, g, 1.0, 1)
    inner = (g.pos > 40) & (g.pos < g.size - 40)
    assert np.allclose(got[inner], ref[inner], atol=1e-6)
    # moving one vehicle far away does not change another's result
    x2 = x.copy()
    x2[ids == 0] += 1000.0
    assert np.allclose(butterworth(x2, g)[ids != 0], got[ids != 0])


def test_sema_is_thiemann_kernel_inside_and_unbiased_at_the_ends(noisy_group):
    ids, x, g = noisy_group
    out = sema(x, g, 0.5)
    w = np.exp(-np.abs(np.arange(-15, 16)) * 0.1 / 0.5)
    i = 100  # an interior row of vehicle 0
    assert np.isclose(out[i], np.sum(w * x[i - 15:i + 16]) / w.sum())
    # a vehicle at constant speed is reproduced exactly, ends included (local linear fit there)
    line = np.arange(200) * 1.3
    assert np.allclose(sema(line, Groups.from_ids(np.zeros(200)), 0.5), line)


def test_smoothers_reduce_noise_and_none_is_identity(noisy_group):
    ids, x, g = noisy_group
    for method in ("sema", "savgol", "butterworth"):
        out = smooth(x, g, SmootherConfig(method=method))
        second = np.diff(out, 2)[~(g.first | g.last)[1:-1]]
        assert np.std(second) < 0.5 * np.std(np.diff(x, 2)), method
    assert np.array_equal(smooth(x, g, SmootherConfig(method="none")), x)
    with pytest.raises(ValueError):
        SmootherConfig(method="kalman")


def test_group_helpers():
    g = Groups.from_ids(np.array([5, 5, 5, 7, 7]))
    assert g.start.tolist() == [0, 3] and g.pos.tolist() == [0, 1, 2, 0, 1]
    t = np.array([0, 0.1, 0.2, 0, 0.1])
    assert np.allclose(gradient(np.array([0, 1, 2, 10, 30.0]), t, g), [10, 10, 10, 200, 200])
    assert forward_fill(np.arange(5), np.array([0, 1, 0, 0, 1], bool), g).tolist() == [1, 1, 1, 4, 4]
    gaps = np.array([0, 1, 0, 1, 0], bool)
    assert interpolate_rows(np.array([0, 9, 2, 50, 4.0]), gaps, g).tolist() == [0, 1, 2, 4, 4]


# ---------------------------------------------------------------------------------------------
# steps


def test_deduplicate_keeps_the_first_row():
    a = _traj(1, 50)
    df = _frame(a, a.iloc[[10, 20]].assign(x_m=999.0))
    out, counts = st.deduplicate(df, CFG)
    assert counts["duplicate_rows_removed"] == 2 and len(out) == 50
    assert out["x_m"].max() < 999 and out["frame"].is_monotonic_increasing


def test_reused_id_is_split_at_frame_gaps_and_impossible_jumps():
    df = _frame(_traj(4, 120), _traj(4, 130, x0=0.0, frame0=400), _traj(9, 100),
                _traj(4, 110, x0=480.0, frame0=530))  # same id, no frame gap, but 400 m away
    df = df.sort_values(["source_id", "frame"], ignore_index=True)
    out, counts = st.split_reused_ids(df, CFG)
    assert counts["ids_split"] == 1 and counts["new_trajectories"] == 2 and counts["trajectories"] == 4
    sizes = out.groupby("vehicle_id").size().to_dict()
    assert sizes == {4: 120, 9: 100, 10: 130, 11: 110}  # new ids above the largest NGSIM id
    assert set(out.loc[out["vehicle_id"] >= 10, "source_id"]) == {4}


def test_fill_gaps_interpolates_missing_frames():
    a = _traj(1, 100)
    df = a.drop(index=[30, 31, 32]).reset_index(drop=True).assign(vehicle_id=1)
    df["period"] = df["period"].astype("string")
    out, counts = st.fill_gaps(df, CFG)
    assert counts["frames_filled"] == 3 and len(out) == 100
    assert np.allclose(out["x_m"], a["x_m"]) and (np.diff(out["frame"]) == 1).all()


def test_short_trajectories_are_kept_unless_the_user_asks():
    df = _frame(_traj(1, 99), _traj(2, 100)).assign(vehicle_id=lambda d: d["source_id"])
    out, counts = st.drop_short(df, CFG)
    assert len(out) == len(df) and counts["rows_dropped"] == 0 and counts["removed"][0]["rows"] == 0
    out, counts = st.drop_short(df, CleanConfig(min_frames=100))
    assert counts["trajectories_dropped"] == 1 and counts["rows_dropped"] == 99
    assert counts["removed"] == [{"reason": "trajectory shorter than --min-frames 100", "rows": 99,
                                  "vehicles": {"1": 99}}]
    assert set(out["vehicle_id"]) == {2}


def test_duplicates_are_counted_apart_when_they_contradict():
    a = _traj(7, 50)
    same = a.iloc[[10, 20]].copy()
    other = a.iloc[[30]].copy().assign(x_m=a["x_m"].iloc[30] + 40.0)
    out, counts = st.deduplicate(_frame(a, same, other), CFG)
    assert len(out) == 50 and np.allclose(out["x_m"], a["x_m"])  # the first of each pair kept
    assert counts["duplicate_rows_removed"] == 3 and counts["conflicting_duplicates"] == 1
    assert [(r["rows"], r["vehicles"]) for r in counts["removed"]] == [(2, {"7": 2}), (1, {"7": 1})]


@pytest.mark.parametrize("where, run", [(60, 1), (10, 3), (140, 5)])
def test_an_absurd_point_is_repaired_and_keeps_its_trajectory(where, run):
    """A run of absurd rows (1 km away) inside a 150-frame trajectory: re-interpolated, so the
    vehicle is one trajectory after the pipeline, with every row kept."""
    a = _traj(5, 150, x0=50.0)
    truth = a["x_m"].to_numpy().copy()
    a.loc[where:where + run - 1, "x_m"] -= 1000.0
    out, counts = st.repair_spikes(a, CFG)
    assert counts["absurd_points_repaired"] == run and counts["vehicles_repaired"] == {"5": run}
    assert np.allclose(out["x_m"], truth)
    cleaned, records = clean(a, CFG, progress=False)
    assert len(cleaned) == 150 and cleaned["vehicle_id"].nunique() == 1
    assert (cleaned["n_frames"] == 150).all()


def test_a_reused_id_is_split_not_repaired():
    """A jump without a jump back (another vehicle under the same id) is left to the split."""
    a = _traj(5, 150, x0=50.0)
    a.loc[100:, "x_m"] += 300.0
    out, counts = st.repair_spikes(a, CFG)
    assert counts["absurd_points_repaired"] == 0
    cleaned, _ = clean(a, CFG, progress=False)
    assert len(cleaned) == 150 and sorted(cleaned.groupby("vehicle_id").size()) == [50, 100]


def test_rows_outside_the_network_are_removed_and_listed():
    inside = _traj(1, 80, x0=100.0)
    far = _traj(2, 80, x0=-1000.0)  # 1 km upstream the whole time
    leaving = _traj(3, 80, x0=640.0)  # crosses the network's end at x = 653 m
    out, counts = st.crop_to_network(_frame(inside, far, leaving), CFG)
    assert set(out["source_id"]) == {1, 3} and out["x_m"].max() <= net.DOWNSTREAM_X_M
    assert counts["vehicles_removed_whole"] == 1
    rem = counts["removed"][0]
    assert rem["vehicles"]["2"] == 80 and 0 < rem["vehicles"]["3"] < 80 and "1" not in rem["vehicles"]
    assert rem["rows"] == 80 + rem["vehicles"]["3"]


def test_tiny_trajectories_clean_without_warnings():
    """One-, two- and three-row vehicles (tracks cut at the recording's edges) go through every
    step with finite kinematics."""
    df = _frame(_traj(1, 1), _traj(2, 2, x0=30.0), _traj(3, 3, x0=60.0), _traj(4, 120, x0=90.0))
    with np.errstate(all="raise"):
        cleaned, _ = clean(df, CFG, progress=False)
    assert len(cleaned) == len(df)
    assert cleaned.groupby("vehicle_id")["n_frames"].first().to_dict() == {1: 1, 2: 2, 3: 3, 4: 120}
    assert np.isfinite(cleaned[["speed_mps", "accel_mps2", "jerk_mps3", "heading_rad"]].to_numpy()).all()


def test_outliers_are_replaced_by_interpolation():
    rng = np.random.default_rng(0)
    df = _traj(1, 300, rng=rng, noise=0.05).assign(vehicle_id=1)
    clean_x = df["x_m"].to_numpy().copy()
    df.loc[[100, 101, 200], "x_m"] += [3.0, 3.0, -2.5]
    out, counts = st.remove_outliers(df, CFG)
    assert counts["outlier_points_replaced"] >= 3
    assert np.abs(out["x_m"].to_numpy()[[100, 101, 200]] - clean_x[[100, 101, 200]]).max() < 0.3


def test_kinematics_are_derived_from_positions_and_consistent():
    rng = np.random.default_rng(2)
    df = _frame(_traj(1, 300, v=12.0, accel=-1.0, rng=rng, noise=0.3), _traj(2, 200, v=5.0, accel=0.5))
    df = df.assign(vehicle_id=df["source_id"])
    smoothed, _ = st.smooth_positions(df, CFG)
    smoothed, counts = st.derive_kinematics(smoothed, CFG)
    assert 0 < counts["max_distance_error_pct"] < 1.0  # the 1 % criterion
    assert (smoothed["speed_mps"] >= 0).all()
    out, _ = st.derive_kinematics(df, CFG)
    b = out[out["vehicle_id"] == 2]
    assert np.allclose(b["speed_mps"].iloc[1:-1], 5.0 + 0.5 * np.arange(1, 199) * 0.1, atol=1e-6)
    assert np.allclose(b["accel_mps2"].iloc[2:-2], 0.5, atol=1e-6)
    assert np.allclose(b["heading_rad"], 0.0) and np.allclose(b["yaw_rate_radps"], 0.0)


def test_repair_fixes_implausible_points_and_keeps_continuity():
    df = _traj(1, 300, v=10.0).assign(vehicle_id=1)
    df.loc[150:, "x_m"] += 0.8  # a tracking jump: an impossible speed spike
    df, _ = st.derive_kinematics(df, CFG)
    assert st._implausible(df, CFG).sum() > 0
    out, counts = st.repair_implausible(df, CFG)
    assert counts["implausible_points_before"] > 0 and counts["implausible_points_after"] == 0
    assert np.abs(np.diff(out["x_m"])).max() < 1.2  # continuous: no jump left
    assert np.abs(out["x_m"] - df["x_m"]).max() < 1.0


def test_one_dimension_and_class_per_vehicle():
    a = _traj(1, 120, v_class=np.int8(2))
    a.loc[:9, "v_class"] = np.int8(3)
    a["length_m"] = 4.5 + np.random.default_rng(0).normal(0, 0.3, 120)
    df = a.assign(vehicle_id=1)
    out, counts = st.unify_dimensions(df, CFG)
    assert out["length_m"].nunique() == 1 and np.isclose(out["length_m"].iloc[0], np.median(a["length_m"]))
    assert set(out["v_class"]) == {2} and counts["trajectories_with_varying_dimensions"] == 1


def test_lanes_have_hysteresis_and_know_ramp_and_shoulder():
    n = 200
    y_line = -3 * net.LANE_WIDTH_M  # between lanes 3 and 4
    y = y_line + 0.25 * np.sin(np.arange(n))  # noise around the lane line: no real change
    y[150:] = float(net.lane_center_y(4))
    g = Groups.from_ids(np.zeros(n))
    y[:20] = float(net.lane_center_y(3))
    lanes = st.lanes_from_position(np.full(n, 300.0), y, g, 0.4)
    assert set(lanes[:150]) == {3} and set(lanes[150:]) == {4}
    ramp = st.lanes_from_position(np.array([100.0, 300.0]), np.full(2, float(net.lane_center_y(7))),
                                  Groups.from_ids(np.array([0, 1])), 0.4)
    assert ramp.tolist() == [net.RAMP_LANE_ID, net.SHOULDER_LANE_ID]


def test_neighbours_and_overlaps():
    lead = _traj(1, 100, x0=20.0)
    follow = _traj(2, 100, x0=0.0)
    squeezed = _traj(3, 100, x0=18.0, lane=3)  # 2 m behind vehicle 1's front: overlaps it
    other_lane = _traj(4, 100, x0=10.0, lane=2)
    df = _frame(lead, follow, squeezed, other_lane)
    df = df.assign(vehicle_id=df["source_id"], lane=df["raw_lane"])
    out, counts = st.find_neighbours(df, CFG)
    first = out[out["frame"] == 0].set_index("vehicle_id")
    assert first.loc[2, "leader_id"] == 3 and first.loc[3, "leader_id"] == 1
    assert first.loc[1, "follower_id"] == 3 and first.loc[4, "leader_id"] == 0
    assert counts["overlap_rows"] == 100 and counts["overlapping_pairs"] == 1
    assert counts["worst_overlaps"][0]["follower"] == 3


def test_pipeline_output_follows_the_schema_and_steps_can_be_switched_off():
    rng = np.random.default_rng(5)
    df = _frame(_traj(1, 150, rng=rng, noise=0.3), _traj(2, 150, x0=30.0, rng=rng, noise=0.3), _traj(3, 50))
    out, records = clean(df, progress=False)
    assert list(out.columns) == list(CLEAN_COLUMNS)
    assert {c: str(t) for c, t in out.dtypes.items()} == CLEAN_COLUMNS
    assert [r["step"] for r in records] == list(STEPS) and all(r["enabled"] for r in records)
    assert out["time_s"].min() == 0.0 and set(out["vehicle_id"]) == {1, 2, 3}
    assert out.groupby("vehicle_id")["n_frames"].first().to_dict() == {1: 150, 2: 150, 3: 50}
    raw_out, rec = clean(df, CleanConfig(smoother=SmootherConfig(method="none")),
                         skip=("smooth", "repair", "outliers", "lanes"), progress=False)
    assert [r["step"] for r in rec if not r["enabled"]] == ["outliers", "smooth", "repair", "lanes"]
    assert np.allclose(raw_out["x_m"], df["x_m"])
    with pytest.raises(ValueError):
        clean(df, skip=("kinematics",), progress=False)
