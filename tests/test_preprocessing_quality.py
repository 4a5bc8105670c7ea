"""The report's indicators on signals with known answers."""

from __future__ import annotations

import numpy as np
import pandas as pd

from preprocessing.quality import indicators, report_markdown


def _view(n=100, **cols):
    base = {"key": np.ones(n, dtype=int), "frame": np.arange(n), "x_m": np.arange(n) * 1.0,
            "y_m": np.zeros(n), "speed_mps": np.full(n, 10.0), "accel_mps2": np.zeros(n),
            "jerk_mps3": np.zeros(n), "lane": np.full(n, 3)}
    base.update(cols)
    return pd.DataFrame(base)


def test_indicators_of_a_clean_constant_speed_vehicle():
    ind = indicators(_view())
    assert ind["share_abs_accel_gt_3"] == 0 and ind["share_abs_jerk_gt_15"] == 0
    assert ind["rms_speed_minus_ds_dt_mps"] < 1e-9  # 1 m per 0.1 s = 10 m/s
    assert ind["jerk_sign_changes_per_s"] == 0 and ind["lane_changes"] == 0
    assert np.isclose(ind["vehicle_hours"], 100 * 0.1 / 3600, atol=1e-3)


def test_indicators_count_noise():
    n = 100
    jerk = np.where(np.arange(n) % 2 == 0, 20.0, -20.0)  # a sign change every frame
    accel = np.r_[np.full(10, 4.0), np.zeros(n - 10)]
    lane = np.r_[np.full(50, 3), np.full(50, 4)]
    ind = indicators(_view(jerk_mps3=jerk, accel_mps2=accel, lane=lane, speed_mps=np.full(n, 12.0)))
    assert ind["share_abs_jerk_gt_15"] == 1.0 and ind["share_abs_accel_gt_3"] == 0.1
    assert np.isclose(ind["jerk_sign_changes_per_s"], 99 / 10.0)
    assert ind["share_1s_windows_multiple_jerk_sign_changes"] == 1.0
    assert np.isclose(ind["rms_speed_minus_ds_dt_mps"], 2.0)
    assert ind["lane_changes"] == 1 and np.isclose(ind["lane_changes_per_vehicle_hour"], 1 / (10 / 3600))


def test_markdown_lists_raw_and_cleaned():
    ind = indicators(_view())
    md = report_markdown({"period": "0400-0415", "raw": ind, "cleaned": ind,
                          "steps": [{"step": "deduplicate", "enabled": True, "rows_in": 5, "rows_out": 4,
                                     "seconds": 0.1, "duplicate_rows_removed": 1}]})
    assert "| share of points with abs(a) > 3 m/s² | 0.00% | 0.00% |" in md
    assert "| deduplicate | yes | 5 | 4 | 0.10 | duplicate_rows_removed=1 |" in md
