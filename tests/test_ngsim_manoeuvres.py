"""The overtaking criterion on hand-built trajectories."""

import numpy as np
import pandas as pd

from ngsim_gail.ngsim.manoeuvres import find_overtakes


def _vehicle(vid, frames, x, lane, leader):
    n = len(frames)
    return pd.DataFrame({"vehicle_id": vid, "frame": frames, "x_m": x,
                         "lane": np.broadcast_to(lane, n).astype("int8"),
                         "leader_id": np.broadcast_to(leader, n).astype("int64")})


def _scene(fast_speed=15.0, slow_speed=10.0, change_at=100):
    frames = np.arange(0, 200)
    t = frames * 0.1
    fast_lane = np.where(frames < change_at, 3, 2)
    fast_leader = np.where(frames < change_at, 2, 0)
    fast = _vehicle(1, frames, 0.0 + fast_speed * t, fast_lane, fast_leader)
    slow = _vehicle(2, frames, 15.0 + slow_speed * t, 3, 0)
    return pd.concat([fast, slow], ignore_index=True)


def test_finds_the_overtake_and_centres_the_window():
    found = find_overtakes(_scene(), steps=100)
    assert len(found) == 1
    o = found[0]
    assert (o.vehicle_id, o.passed_vehicle_id, o.lane_change_frame, o.start_frame) == (1, 2, 100, 50)
    # frame 149: the overtaker is at 15 * 14.9 = 223.5 m, the passed car at 15 + 10 * 14.9 = 164 m
    assert abs(o.lead_at_end_m - 59.5) < 1e-9


def test_no_overtake_when_the_leader_is_not_passed():
    assert find_overtakes(_scene(fast_speed=10.5), steps=100) == []


def test_no_overtake_when_the_window_leaves_the_recording():
    assert find_overtakes(_scene(change_at=20), steps=100) == []


def test_right_lane_change_is_not_an_overtake():
    df = _scene()
    mask = df.vehicle_id == 1
    df.loc[mask, "lane"] = np.where(df.loc[mask, "frame"] < 100, 2, 3).astype("int8")
    assert find_overtakes(df, steps=100) == []
