"""Evaluation metrics against hand computations."""

import numpy as np
import pytest

from ngsim_gail.ngsim import metrics as M


def test_rwse_matches_hand_computation_for_positions():
    recorded = np.array([[0.0, 0.0], [10.0, 0.0]])            # m = 2 trajectories, (x, y)
    simulated = np.array([[[3.0, 4.0], [0.0, 0.0]],            # errors 5 and 0
                          [[10.0, 1.0], [10.0, -1.0]]])        # errors 1 and 1
    expected = np.sqrt((25 + 0 + 1 + 1) / 4)
    assert M.rwse(recorded, simulated) == pytest.approx(expected)


def test_rwse_ignores_rollouts_that_ended_before_the_horizon():
    recorded = np.array([1.0])
    simulated = np.array([[2.0, np.nan]])
    assert M.rwse(recorded, simulated) == pytest.approx(1.0)


def test_rwse_by_horizon_takes_the_right_index():
    t = np.arange(51) * 0.1
    recorded = (2.0 * t)[None, :]                               # 2 m/s
    simulated = (3.0 * t)[None, None, :]                        # 3 m/s: error = t
    out = M.rwse_by_horizon(recorded, simulated, dt_s=0.1)
    for h in M.HORIZONS_S:
        assert out[h] == pytest.approx(h, abs=1e-9)


def test_rwse_rejects_mismatched_shapes():
    with pytest.raises(ValueError, match="does not match"):
        M.rwse(np.zeros((3, 2)), np.zeros((2, 5, 2)))


def test_kl_is_zero_for_identical_and_positive_for_different_samples():
    rng = np.random.default_rng(0)
    a = rng.normal(20, 3, 5000)
    assert M.kl_divergence(a, a, "speed_mps") == pytest.approx(0.0, abs=1e-12)
    near = M.kl_divergence(a, rng.normal(20, 3, 5000), "speed_mps")
    far = M.kl_divergence(a, rng.normal(10, 3, 5000), "speed_mps")
    assert 0 < near < 0.1 < far


def test_histogram_clips_out_of_range_values_into_edge_bins():
    h = M.histogram(np.array([-100.0, 100.0]), "accel_mps2")
    assert h[0] == pytest.approx(0.5) and h[-1] == pytest.approx(0.5)


def test_inverse_ttc():
    out = M.inverse_ttc(np.array([10.0, 10.0, np.nan, 0.0]),
                        np.array([15.0, 10.0, 15.0, 15.0]),
                        np.array([10.0, 12.0, 10.0, 10.0]))
    assert np.allclose(out, [0.5, 0.0, 0.0, 0.0])


def test_event_rates():
    r = M.event_rates(np.array([True, False]), np.array([False, False]),
                      [np.array([-4.0, 0.0]), np.array([0.0, 1.0])],
                      [np.array([2, 2, 3]), np.array([1, 1, 1])])
    assert r.collision == 0.5 and r.offroad == 0.0
    assert r.hard_brake == pytest.approx(0.25)
    assert r.lane_changes_per_rollout == pytest.approx(0.5)
