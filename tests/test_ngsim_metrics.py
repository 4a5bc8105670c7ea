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


def test_the_collision_interval_resamples_vehicles_not_rollouts():
    from ngsim_gail.ngsim.metrics import vehicle_bootstrap_ci
    ran = np.ones((50, 5), dtype=bool)
    together = np.zeros((50, 5), dtype=bool)
    together[:4] = True                                   # 4 vehicles collide in all their rollouts: rate 0.08
    spread = np.zeros((50, 5), dtype=bool)
    spread[:20, 0] = True                                 # 20 vehicles collide once each: rate 0.08 too
    lo_t, hi_t = vehicle_bootstrap_ci(together, ran)
    lo_s, hi_s = vehicle_bootstrap_ci(spread, ran)
    assert lo_t < 0.08 < hi_t and lo_s < 0.08 < hi_s
    assert hi_t - lo_t > 1.5 * (hi_s - lo_s)              # correlated rollouts: a wider interval
    assert lo_t == pytest.approx(0.0, abs=0.021) and hi_t == pytest.approx(0.16, abs=0.041)  # ~ binomial(50, 0.08)
    assert vehicle_bootstrap_ci(together, ran) == (lo_t, hi_t)               # seeded: the same every time
    assert vehicle_bootstrap_ci(np.zeros((50, 5), bool), ran) == (0.0, 0.0)
    # a rollout that did not run counts neither way; no rollout at all: no interval
    part = ran.copy()
    part[:4] = False
    assert vehicle_bootstrap_ci(together, part) == (0.0, 0.0)
    assert all(np.isnan(vehicle_bootstrap_ci(together, np.zeros((50, 5), bool))))


def test_each_first_collision_gets_exactly_one_cause():
    from ngsim_gail.ngsim.evaluate import COLLISION_CAUSES, collision_causes
    T = 101
    human_x = np.tile(np.arange(T) * 2.0, (8, 1))              # (vehicles, steps): 20 m/s along the road
    s = {"x_m": np.repeat(human_x[:, None, :], 1, axis=1).copy(), "lane_id": np.full((8, 1, T), 3.0),
         "leader_id": np.full((8, 1, T), 7.0), "leader_gap_m": np.full((8, 1, T), 20.0),
         "collision": np.zeros((8, 1, T))}

    def crash(v, k, gap):
        s["collision"][v, 0, k:] = 1.0
        s["leader_gap_m"][v, 0, k:] = gap

    crash(0, 50, -0.5)                                          # into the leader it always had: rear-end
    s["leader_id"][1, 0, 45:] = 8.0
    crash(1, 48, -0.2)                                          # into one that arrived 0.3 s before: cut-in
    s["lane_id"][2, 0, 44:], s["leader_id"][2, 0, 44:] = 2.0, 8.0
    crash(2, 47, -0.1)                                          # behind the one it changed lanes to
    crash(3, 60, 15.0)
    s["x_m"][3, 0] -= 5.0                                       # hit while 5 m behind its human
    crash(4, 60, 15.0)
    s["x_m"][4, 0] += 5.0                                       # hit while 5 m ahead
    crash(5, 60, 15.0)
    s["x_m"][5, 0] += 1.0                                       # hit on its track
    s["leader_id"][7, 0, 10:] = 9.0
    crash(7, 60, -0.3)                                          # a leader that arrived 5 s before: rear-end
    causes = collision_causes(s, human_x)
    assert set(causes) == set(COLLISION_CAUSES)
    kinds = {v: [k for k in COLLISION_CAUSES if causes[k][v, 0]] for v in range(8)}
    assert kinds == {0: ["rear_end"], 1: ["cut_in"], 2: ["own_lane_change"], 3: ["hit_lagging"],
                     4: ["hit_ahead"], 5: ["hit_on_track"], 6: [], 7: ["rear_end"]}
    # a human that left the network before the ego's collision was ahead of it
    human_x[3, 55:] = np.nan
    s["x_m"][3, 0] += 10.0
    assert collision_causes(s, human_x)["hit_lagging"][3, 0]
