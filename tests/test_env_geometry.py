"""Lidar and collision geometry against shapely's exact geometry on random scenes."""

import numpy as np
import pytest
import shapely

from ngsim_gail.envs import geometry


def random_scene(rng, n):
    cx = rng.uniform(-120, 120, n)
    cy = rng.uniform(-30, 30, n)
    heading = rng.uniform(-np.pi, np.pi, n)
    length = rng.uniform(3.0, 14.0, n)
    width = rng.uniform(1.5, 2.6, n)
    return cx, cy, heading, length, width


def shapely_ranges(origin, angles, polys, max_range):
    out = []
    o = shapely.Point(origin)
    for a in angles:
        ray = shapely.LineString([origin, (origin[0] + max_range * np.cos(a), origin[1] + max_range * np.sin(a))])
        hits = [shapely.distance(o, ray.intersection(p)) for p in polys if ray.intersects(p)]
        out.append(min(hits) if hits else max_range)
    return np.array(out)


@pytest.mark.parametrize("seed", range(12))
def test_lidar_matches_shapely_on_random_scenes(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(5, 80))
    cx, cy, h, ln, wd = random_scene(rng, n)
    origin = (float(rng.uniform(-5, 5)), float(rng.uniform(-5, 5)))
    ego_h = float(rng.uniform(-np.pi, np.pi))
    corners = geometry.box_corners(cx, cy, h, ln, wd)
    polys = shapely.polygons(corners)
    inside = shapely.contains_xy(polys, *origin)
    keep = ~inside  # the exact reference measures from outside the rectangles
    rel = geometry.beam_angles(20)
    vx, vy = rng.normal(0, 5, n), rng.normal(0, 5, n)
    ranges, rates = geometry.lidar_scan(origin, ego_h, cx[keep], cy[keep], h[keep], ln[keep], wd[keep],
                                        vx[keep], vy[keep], (3.0, -1.0), rel, 100.0)
    ref = shapely_ranges(origin, ego_h + rel, list(polys[keep]), 100.0)
    np.testing.assert_allclose(ranges, ref, atol=1e-6)
    assert (ranges < 100.0).sum() >= 3  # the scenes are dense enough for the test to mean something


def test_range_rate_is_relative_velocity_along_the_beam():
    # one car straight ahead (beam 0), moving away at 4 m/s relative to the ego
    ranges, rates = geometry.lidar_scan((0.0, 0.0), 0.0, np.array([20.0]), np.array([0.0]), np.array([0.0]),
                                        np.array([4.0]), np.array([2.0]), np.array([14.0]), np.array([0.0]),
                                        (10.0, 0.0), geometry.beam_angles(20), 100.0)
    assert ranges[0] == pytest.approx(18.0)
    assert rates[0] == pytest.approx(4.0)
    assert np.all(ranges[1:] == 100.0) and np.all(rates[1:] == 0.0)


def test_beam_order_is_counter_clockwise_from_the_heading():
    # ego heading +90 deg (pointing +y); a car at -x is on the ego's left: beam 5 of 20
    ranges, _ = geometry.lidar_scan((0.0, 0.0), np.pi / 2, np.array([-10.0]), np.array([0.0]), np.array([0.0]),
                                    np.array([2.0]), np.array([2.0]), np.zeros(1), np.zeros(1), (0.0, 0.0),
                                    geometry.beam_angles(20), 100.0)
    assert np.argmin(ranges) == 5 and ranges[5] == pytest.approx(9.0)


def test_distance_culling_keeps_far_cars_out_of_range():
    ranges, _ = geometry.lidar_scan((0.0, 0.0), 0.0, np.array([103.0]), np.array([0.0]), np.array([0.0]),
                                    np.array([4.0]), np.array([2.0]), np.zeros(1), np.zeros(1), (0.0, 0.0),
                                    geometry.beam_angles(20), 100.0)
    assert ranges[0] == pytest.approx(100.0)  # its rear at 101 m lies beyond the 100 m beam
    ranges, _ = geometry.lidar_scan((0.0, 0.0), 0.0, np.array([101.5]), np.array([0.0]), np.array([0.0]),
                                    np.array([4.0]), np.array([2.0]), np.zeros(1), np.zeros(1), (0.0, 0.0),
                                    geometry.beam_angles(20), 100.0)
    assert ranges[0] == pytest.approx(99.5)


@pytest.mark.parametrize("seed", range(5))
def test_overlap_matches_shapely(seed):
    rng = np.random.default_rng(100 + seed)
    n = 400
    cx, cy, h, ln, wd = random_scene(rng, n)
    cx, cy = cx / 12.0, cy / 6.0  # crowd them around the ego so that many touch it
    got = geometry.boxes_overlap(0.0, 0.0, 0.3, 4.6, 1.8, cx, cy, h, ln, wd)
    ego = shapely.Polygon(geometry.box_corners(0.0, 0.0, 0.3, 4.6, 1.8))
    ref = shapely.intersects(shapely.polygons(geometry.box_corners(cx, cy, h, ln, wd)), ego)
    np.testing.assert_array_equal(got, ref)
    assert 20 < got.sum() < n - 20


def test_box_centre_is_half_a_length_behind_the_front_bumper():
    cx, cy = geometry.box_centres(10.0, 5.0, np.pi / 2, 4.0)
    assert (cx, cy) == pytest.approx((10.0, 3.0))


@pytest.mark.parametrize("seed", range(4))
def test_lidar_for_many_origins_equals_one_scan_each(seed):
    """N agents scanned in one array operation give each agent's own scan (its box left out),
    to the last bit of :func:`geometry.lidar_scan`."""
    rng = np.random.default_rng(100 + seed)
    m = int(rng.integers(30, 160))
    cx, cy, h, ln, wd = random_scene(rng, m)
    vx, vy = rng.normal(20, 5, m), rng.normal(0, 1, m)
    agents = rng.choice(m, size=int(rng.integers(1, 50)), replace=False)
    rel = geometry.beam_angles(20)
    ox, oy = cx[agents] + rng.normal(0, 0.5, agents.size), cy[agents]
    ego_v = np.stack([vx[agents], vy[agents]], axis=1)
    ranges, rates = geometry.lidar_scan_many(np.stack([ox, oy], axis=1), h[agents], ego_v, cx, cy, h, ln, wd,
                                             vx, vy, rel, 100.0, own=agents)
    assert ranges.shape == rates.shape == (agents.size, 20)
    for i, a in enumerate(agents):
        others = np.arange(m) != a
        r1, q1 = geometry.lidar_scan((ox[i], oy[i]), h[a], cx[others], cy[others], h[others], ln[others],
                                     wd[others], vx[others], vy[others], ego_v[i], rel, 100.0)
        np.testing.assert_array_equal(ranges[i], r1)
        np.testing.assert_array_equal(rates[i], q1)
    assert (ranges < 100.0).mean() > 0.2  # dense enough to mean something
