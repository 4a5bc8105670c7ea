"""The overtaking criterion on hand-built trajectories."""

import numpy as np
import pandas as pd
import pytest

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


def test_finds_the_overtake_with_a_quarter_of_the_window_before_the_change():
    found = find_overtakes(_scene(), steps=100)
    assert len(found) == 1
    o = found[0]
    assert (o.vehicle_id, o.passed_vehicle_id, o.lane_change_frame, o.start_frame) == (1, 2, 100, 75)
    # frame 174: the overtaker is at 15 * 17.4 = 261 m, the passed car at 15 + 10 * 17.4 = 189 m
    assert abs(o.lead_at_end_m - 72.0) < 1e-9


def test_centred_window_when_asked():
    o = find_overtakes(_scene(), steps=100, lead_in_frames=50)[0]
    assert o.start_frame == 50 and abs(o.lead_at_end_m - 59.5) < 1e-9  # frame 149: 223.5 - 164


def test_no_overtake_when_the_leader_is_not_passed():
    assert find_overtakes(_scene(fast_speed=10.5), steps=100) == []


def test_no_overtake_when_the_window_leaves_the_recording():
    assert find_overtakes(_scene(change_at=20), steps=100) == []


def test_passing_on_the_right_counts_unless_only_left_is_asked():
    df = _scene()
    mask = df.vehicle_id == 1
    df.loc[mask, "lane"] = np.where(df.loc[mask, "frame"] < 100, 2, 3).astype("int8")
    df.loc[df.vehicle_id == 2, "lane"] = 2
    assert [o.vehicle_id for o in find_overtakes(df, steps=100)] == [1]
    assert find_overtakes(df, steps=100, sides=("left",)) == []


def test_changes_to_the_on_ramp_do_not_count_and_bad_arguments_are_named():
    df = _scene()
    mask = df.vehicle_id == 1
    df.loc[mask, "lane"] = np.where(df.loc[mask, "frame"] < 100, 6, 7).astype("int8")
    df.loc[df.vehicle_id == 2, "lane"] = 6
    assert find_overtakes(df, steps=100) == []
    with pytest.raises(ValueError, match="sides"):
        find_overtakes(df, sides=("up",))
    with pytest.raises(ValueError, match="lead_in_frames"):
        find_overtakes(df, steps=100, lead_in_frames=100)
