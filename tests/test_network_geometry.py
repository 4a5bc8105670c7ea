"""The network against the real road: the state-plane -> local transform fitted on real NGSIM
rows, and sisl/NGSIM.jl's CAD lane lines projected with it (real files in tests/data/)."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import sumolib

import sumo_networks as net
from sumo_networks import cad

DATA = Path(__file__).parent / "data"
RAW = DATA / "i80-0515-0530-vehicle3.txt"
STUDY = np.arange(0.0, net.STUDY_LENGTH_M + 1e-9, 0.5)
TOL_M = 0.3


@pytest.fixture(scope="module")
def proj():
    return cad.project_i80(RAW, DATA / "boundaries80.txt", DATA / "centerlines80.txt")


@pytest.fixture(scope="module")
def sides():
    network = sumolib.net.readNet(str(net.I80_NET), withInternal=True)  # junction lanes fill the gaps
    return cad.network_sides((lane.getID(), lane.getShape(), lane.getWidth())
                             for e in network.getEdges(withInternal=True) for lane in e.getLanes())


def test_cad_reader_reads_both_layouts(tmp_path):
    b = cad.read_polylines(DATA / "boundaries80.txt")
    c = cad.read_polylines(DATA / "centerlines80.txt")
    assert list(b) == [f"BOUNDARY {k}" for k in range(1, 12)] and len(b["BOUNDARY 1"]) == 26
    assert set(c) == {f"centerline{k}" for k in range(1, 7)} | {"onramp", "offramp"} and len(c["onramp"]) == 110
    assert b["BOUNDARY 1"][0].tolist() == [6043353.877, 2131556.357]
    bad = tmp_path / "bad.txt"
    bad.write_text("BOUNDARIES\n1\nBOUNDARY 1\n3\n1 2\n3 4\n")
    with pytest.raises(ValueError, match="2 points, expected 3"):
        cad.read_polylines(bad)


def test_rigid_transform_reproduces_the_local_coordinates():
    raw = cad.read_raw_txt(RAW)
    src = np.column_stack([raw["Global_X"], raw["Global_Y"]])
    dst = np.column_stack([raw["Local_X"], raw["Local_Y"]])
    fit = cad.fit_transform(src, dst)
    # both frames are right-handed: a proper rotation, no scale (0.9996 fitted, within its noise)
    assert not fit.reflected and fit.angle_deg == pytest.approx(-7.076, abs=0.01)
    assert np.abs(fit.residuals[:, 0]).max() < 0.02 and np.abs(fit.residuals[:, 1]).max() < 0.1  # feet
    assert abs(cad.fit_transform(src, dst, scale=True).scale - 1.0) < 1e-3
    # the reflection fits far worse across the road: the handedness is not a guess
    assert cad.fit_transform(src, dst, reflect=True).rms[0] > 10 * fit.rms[0]
    # the mapping reproduces Local_X/Local_Y from Global_X/Global_Y through the public helpers
    x_m, y_m = net.ngsim_to_network(raw["Local_X"], raw["Local_Y"])
    assert np.abs(cad.state_plane_to_network(fit, src) - np.column_stack([x_m, y_m])).max() < 0.1 * net.FT_TO_M


def test_fit_recovers_a_known_transform():
    rng = np.random.default_rng(0)
    p = rng.uniform(-100, 100, (30, 2))
    a = np.radians(33.0)
    r = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    q = p @ r.T + [5.0, -7.0]
    fit = cad.fit_transform(p, q)
    assert fit.angle_deg == pytest.approx(33.0) and np.allclose(fit.translation, [5.0, -7.0])
    mirrored = q * [-1.0, 1.0]
    assert cad.fit_transform(p, mirrored, reflect=None).reflected
    assert np.abs(cad.fit_transform(p, mirrored, reflect=None).residuals).max() < 1e-9


def test_sample_vehicle_sits_in_its_lane_in_both_frames(proj):
    raw = cad.read_raw_txt(RAW)
    veh = cad.state_plane_to_network(proj.transform, np.column_stack([raw["Global_X"], raw["Global_Y"]]))
    left = cad.lateral_at(proj.rigid["BOUNDARY 3"], veh[:, 0])   # lane 2 | lane 3
    right = cad.lateral_at(proj.rigid["BOUNDARY 5"], veh[:, 0])  # lane 3 | lane 4
    assert set(raw["Lane_ID"]) == {3} and ((veh[:, 1] < left) & (veh[:, 1] > right)).all()
    assert (net.lane_from_y(veh[:, 1]) == 3).all()


def test_the_fitted_rotation_lines_the_straight_road_up_with_x(proj):
    # the fit saw 20 m of one lane; the CAD's first 180 m (never seen by the fit) run parallel to x
    for k in cad.MAINLINE_LINES:
        assert abs(cad.straightness(proj.rigid[k], 0.0, 180.0)["slope"]) < 1.5e-3, k


def test_cad_bends_but_real_trajectories_do_not(proj):
    """Why the network is straight: the CAD road bends (over 8 m off level over the study area in
    the rigid projection), but NGSIM's Local frame follows the road: real vehicles far
    downstream keep their lateral position, and only the road-following frame holds them."""
    for k in cad.MAINLINE_LINES:
        assert cad.straightness(proj.rigid[k], 0.0, net.STUDY_LENGTH_M)["level_dev"] > 8.0, k
        assert cad.straightness(proj.straight[k], 0.0, net.STUDY_LENGTH_M)["level_dev"] < 0.1, k
    scene = pd.read_parquet(DATA / "crash-scene-ego242.parquet")
    x, y = scene["x_m"].to_numpy(), scene["y_m"].to_numpy()
    assert x.min() > 370.0
    bend = cad.straightness(proj.rigid["centerline4"], x.min(), x.max())["slope"]
    slopes = [np.polyfit(g["x_m"], g["y_m"], 1)[0] for _, g in scene.groupby("vehicle_id") if np.ptp(g["x_m"]) > 20]
    assert bend > 0.03 and len(slopes) > 10 and np.max(np.abs(slopes)) < 0.005
    inside = {}
    for name, lines in (("rigid", proj.rigid), ("straight", proj.straight)):
        left, right = cad.lateral_at(lines["BOUNDARY 8"], x), cad.lateral_at(lines["BOUNDARY 11"], x)
        inside[name] = np.mean((y <= left + TOL_M) & (y >= right - TOL_M))
    # the rows outside the straight road are the scene's shoulder rows (lane 9), 1.8 m right of the edge
    assert inside["rigid"] < 0.6 and inside["straight"] == pytest.approx(1 - np.mean(scene["lane"] == 9))


@pytest.mark.parametrize("line, x_lo, x_hi", [
    *[(k, 0.0, net.STUDY_LENGTH_M) for k in cad.MAINLINE_LINES],
    ("BOUNDARY 1", 0.0, net.RAMP_JOIN_X_M - 2.0),   # right edge of lane 6, beside the gore
    ("BOUNDARY 2", 13.0, net.RAMP_JOIN_X_M - 2.0),  # the ramp's left edge
    ("BOUNDARY 11", 13.5, net.RAMP_JOIN_X_M - 2.0),  # the ramp's right edge
    ("BOUNDARY 11", 320.0, net.STUDY_LENGTH_M),     # the right edge past the merge taper
])
def test_network_lane_edges_follow_the_cad(proj, sides, line, x_lo, x_hi):
    xs = STUDY[(STUDY >= x_lo) & (STUDY <= x_hi)]
    d, _ = cad.nearest_side(proj.straight[line], sides, xs)
    assert np.isfinite(d).all() and np.abs(d).max() < TOL_M


def test_lane_widths_and_counts_match_the_cad(proj):
    s = proj.straight
    ys = np.array([cad.lateral_at(s[k], STUDY) for k in cad.MAINLINE_LINES])
    assert np.abs(-np.diff(ys, axis=0) - net.LANE_WIDTH_M).max() < TOL_M       # lanes 1..5
    main, ramp = cad.i80_lane_counts(s, STUDY)
    beside = (STUDY > 14.0) & (STUDY < net.RAMP_JOIN_X_M)
    assert (ramp[beside] == 1).all() and (ramp[STUDY > net.RAMP_JOIN_X_M] == 0).all()
    on_merge = (STUDY > net.RAMP_JOIN_X_M + 1) & (STUDY < net.MERGE_END_X_M - 1)
    assert (main[on_merge] == 7).all()
    assert (main[(STUDY < net.RAMP_JOIN_X_M) | (STUDY > net.MERGE_END_X_M + 2)] == 6).all()


def test_ramp_join_and_merge_end_are_where_the_cad_has_them(proj, sides):
    geo = cad.merge_geometry(proj.straight)
    assert geo["join_x"] == pytest.approx(net.RAMP_JOIN_X_M, abs=TOL_M)
    assert geo["half_lane_x"] == pytest.approx(net.MERGE_END_X_M, abs=1.0)
    # the one deliberate misfit: a SUMO lane has one width, so the tapering merge is a full-width
    # acceleration lane that stops where the taper is half a lane wide, half a lane off at most
    xs = STUDY[(STUDY > geo["join_x"]) & (STUDY < geo["taper_end_x"])]
    d, _ = cad.nearest_side(proj.straight["BOUNDARY 11"], sides, xs)
    assert np.abs(d).max() < 0.5 * net.LANE_WIDTH_M + 0.05
    assert 300.0 < geo["taper_end_x"] < 320.0
