"""Evaluation metrics of the driver-imitation literature (Kuefler et al. 2017).

All functions are pure and vectorised over rollouts. Units are SI: positions m, speeds m/s,
accelerations m/s^2, jerk m/s^3, turn rate rad/s, inverse time-to-collision 1/s.

Root-weighted-square error at horizon ``H`` over ``m`` recorded trajectories with ``n`` rollouts each:

    RWSE(H) = sqrt( 1/(m n) * sum_i sum_j (v_H^(i) - v_hat_H^(i,j))^2 )

For position, the squared term is the squared Euclidean distance between recorded and simulated
front-bumper positions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ngsim_gail.envs.observation import HARD_BRAKE_MPS2  # the envs' own threshold (their hard_brake info)

HORIZONS_S: tuple[float, ...] = (0.5, 1.0, 2.0, 3.0, 4.0, 5.0)
"""RWSE horizons of Kuefler et al. (seconds after the rollout starts)."""

# Fixed histogram ranges so that KL divergences are comparable across models and runs.
# Values outside a range fall into its first or last bin.
HISTOGRAM_RANGES: dict[str, tuple[float, float]] = {
    "speed_mps": (0.0, 40.0),
    "accel_mps2": (-6.0, 6.0),
    "jerk_mps3": (-20.0, 20.0),
    "turn_rate_radps": (-0.6, 0.6),
    "inv_ttc_per_s": (0.0, 2.0),
}
HISTOGRAM_BINS = 100


def rwse(recorded: np.ndarray, simulated: np.ndarray) -> float:
    """RWSE of one quantity at one horizon.

    ``recorded``: shape (m,) or (m, d); ``simulated``: shape (m, n) or (m, n, d) — n rollouts of each
    of the m recorded trajectories. A trailing dimension d (e.g. x, y) is summed as a squared norm.
    NaN entries (a rollout that ended before the horizon) are left out of the mean.
    """
    recorded = np.asarray(recorded, dtype=float)
    simulated = np.asarray(simulated, dtype=float)
    if recorded.ndim == simulated.ndim - 1 and recorded.shape[0] == simulated.shape[0]:
        diff = simulated - np.expand_dims(recorded, 1)
    else:
        raise ValueError(f"recorded shape {recorded.shape} does not match simulated {simulated.shape}")
    sq = diff**2
    if sq.ndim == 3:
        sq = sq.sum(axis=-1)
    if np.all(np.isnan(sq)):
        return float("nan")
    return float(np.sqrt(np.nanmean(sq)))


def rwse_by_horizon(recorded: np.ndarray, simulated: np.ndarray, dt_s: float,
                    horizons_s=HORIZONS_S) -> dict[float, float]:
    """RWSE at each horizon from full time series.

    ``recorded``: (m, T[, d]) recorded values from the rollout start (index 0 = start);
    ``simulated``: (m, n, T[, d]). The value at horizon H is taken at index round(H / dt_s).
    """
    recorded = np.asarray(recorded, dtype=float)
    simulated = np.asarray(simulated, dtype=float)
    out = {}
    for h in horizons_s:
        k = int(round(h / dt_s))
        if k >= recorded.shape[1] or k >= simulated.shape[2]:
            out[h] = float("nan")
            continue
        out[h] = rwse(recorded[:, k], simulated[:, :, k])
    return out


def histogram(values: np.ndarray, name: str, bins: int = HISTOGRAM_BINS) -> np.ndarray:
    """Normalised histogram (sums to 1) of ``values`` over the fixed range of ``name``."""
    lo, hi = HISTOGRAM_RANGES[name]
    v = np.asarray(values, dtype=float)
    v = np.clip(v[np.isfinite(v)], lo, hi)
    counts, _ = np.histogram(v, bins=bins, range=(lo, hi))
    total = counts.sum()
    return counts / total if total else counts.astype(float)


def kl_divergence(p_samples: np.ndarray, q_samples: np.ndarray, name: str,
                  bins: int = HISTOGRAM_BINS, eps: float = 1e-6) -> float:
    """KL(P || Q) in nats between the 100-bin histograms of human (P) and model (Q) samples.

    ``eps`` is added to every bin of both histograms (then renormalised) so that a bin the model
    never visits gives a large but finite divergence instead of infinity.
    """
    p = histogram(p_samples, name, bins) + eps
    q = histogram(q_samples, name, bins) + eps
    p /= p.sum()
    q /= q.sum()
    return float(np.sum(p * np.log(p / q)))


def inverse_ttc(gap_m: np.ndarray, ego_speed_mps: np.ndarray, leader_speed_mps: np.ndarray) -> np.ndarray:
    """Inverse time-to-collision (1/s): closing speed over gap, 0 when not closing or no leader.

    ``gap_m`` is the bumper-to-bumper gap to the leader; NaN or non-positive gaps (no leader) give 0.
    """
    gap = np.asarray(gap_m, dtype=float)
    closing = np.asarray(ego_speed_mps, dtype=float) - np.asarray(leader_speed_mps, dtype=float)
    out = np.zeros(np.broadcast(gap, closing).shape)
    ok = np.isfinite(gap) & (gap > 0) & np.isfinite(closing) & (closing > 0)
    out[ok] = (closing / np.where(ok, gap, 1.0))[ok]
    return out


@dataclass(frozen=True)
class EventRates:
    """Per-rollout event rates. Collision and off-road: share of rollouts in which it happened.
    Hard brake: share of steps with a < -3 m/s^2. Lane changes: per rollout."""

    collision: float
    offroad: float
    hard_brake: float
    lane_changes_per_rollout: float


def event_rates(collided: np.ndarray, offroad: np.ndarray, accel_mps2: list[np.ndarray],
                lanes: list[np.ndarray]) -> EventRates:
    """Rates over rollouts. ``collided``/``offroad``: one bool per rollout; ``accel_mps2``/``lanes``:
    one array per rollout (its steps). A lane change is a step where the lane id differs from the
    previous step's."""
    steps = np.concatenate([np.asarray(a, dtype=float) for a in accel_mps2]) if accel_mps2 else np.zeros(0)
    changes = [int(np.count_nonzero(np.diff(np.asarray(lane)) != 0)) for lane in lanes]
    return EventRates(
        collision=float(np.mean(collided)) if len(collided) else float("nan"),
        offroad=float(np.mean(offroad)) if len(offroad) else float("nan"),
        hard_brake=float(np.mean(steps < HARD_BRAKE_MPS2)) if steps.size else float("nan"),
        lane_changes_per_rollout=float(np.mean(changes)) if changes else float("nan"),
    )


BOOTSTRAP_RESAMPLES = 2000
"""Resamples of :func:`vehicle_bootstrap_ci`."""


def vehicle_bootstrap_ci(hits: np.ndarray, ran: np.ndarray, level: float = 0.95,
                         resamples: int = BOOTSTRAP_RESAMPLES, seed: int = 0) -> tuple[float, float]:
    """Percentile-bootstrap interval of a rate over rollouts, resampling *vehicles* (the rollouts of
    one vehicle share its scene, so they are not independent draws). ``hits`` and ``ran``: (vehicles,
    rollouts) bools, the event happened in the rollout and the rollout ran; the rate is
    ``hits.sum() / ran.sum()`` over the resampled vehicles. ``(nan, nan)`` without a rollout."""
    hits = np.asarray(hits, dtype=bool) & np.asarray(ran, dtype=bool)
    per_hits, per_ran = hits.sum(axis=1).astype(float), np.asarray(ran, dtype=bool).sum(axis=1).astype(float)
    if per_ran.sum() == 0:
        return float("nan"), float("nan")
    pick = np.random.default_rng(seed).integers(0, per_ran.size, size=(resamples, per_ran.size))
    with np.errstate(invalid="ignore", divide="ignore"):
        rates = per_hits[pick].sum(axis=1) / per_ran[pick].sum(axis=1)
    rates = rates[np.isfinite(rates)]
    tail = 50.0 * (1.0 - level)
    return float(np.percentile(rates, tail)), float(np.percentile(rates, 100.0 - tail))
