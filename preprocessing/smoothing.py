"""Position smoothers with their published defaults, vectorised over all trajectories at once.

* ``sema``: symmetric exponential moving average, Thiemann, Treiber & Kesting (2008), TRR 2088:
  kernel ``exp(-|t - t_k| / T)`` over ``|t - t_k| <= 3T``; ``T = 0.5 s`` for positions (their
  value, also sisl/NGSIM.jl's). At the trajectory ends the kernel is used in a local linear fit
  rather than shrunk (our change: shrinking leaves the end samples raw).
* ``savgol``: Savitzky-Golay, window 21, order 3 (as MCZhi/Driving-IRL-NGSIM), with scipy's
  ``mode="interp"`` edge handling (a polynomial fitted to the first/last window).
* ``butterworth``: first-order Butterworth low-pass at 1 Hz applied forwards and backwards
  (zero phase), the filter of Montanino & Punzo (2015), TR-B 80.
* ``local_quadratic``: a local quadratic regression with Gaussian weights (std 1.2 s), the
  pipeline's default. It is unbiased for constant acceleration, so it can smooth more strongly
  than the others for the same position error; on the synthetic data it gives the lowest
  position, speed and acceleration errors of the four (``benchmarks/bench_preprocessing_fidelity.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from ngsim_gail.base.errors import BadInputError
from ngsim_gail.base.schema import FRAME_S

from .grouped import Groups, local_polynomial_filter, symmetric_kernel_filter

SMOOTHERS: tuple[str, ...] = ("local_quadratic", "sema", "savgol", "butterworth", "none")


@dataclass(frozen=True)
class SmootherConfig:
    """Which smoother to apply to positions, and its parameters (published defaults)."""

    method: str = "local_quadratic"
    sema_width_s: float = 0.5
    """Thiemann et al.'s T for positions, seconds; the window reaches 3T on each side."""
    sema_passes: int = 1
    """How many times the sEMA is applied (1 = Thiemann et al.). Two passes give a kernel that is
    smooth at its centre, which suppresses the noise in the second derivative (acceleration)."""
    savgol_window: int = 21
    """Savitzky-Golay window, frames (odd)."""
    savgol_order: int = 3
    butter_cutoff_hz: float = 1.0
    butter_order: int = 1
    lq_width_s: float = 1.2
    """Standard deviation of the local quadratic fit's Gaussian weights, seconds (window 3 std)."""

    def __post_init__(self):
        if self.method not in SMOOTHERS:
            raise BadInputError(f"smoother {self.method!r}: expected one of {', '.join(SMOOTHERS)}")
        if self.savgol_window % 2 == 0 or self.savgol_window <= self.savgol_order:
            raise BadInputError("savgol_window must be odd and larger than savgol_order")


def smooth(values: np.ndarray, g: Groups, cfg: SmootherConfig) -> np.ndarray:
    """Smooth one column (e.g. ``x_m``) of back-to-back trajectories with ``cfg.method``."""
    if cfg.method == "sema":
        out = values
        for _ in range(cfg.sema_passes):
            out = sema(out, g, cfg.sema_width_s)
        return np.asarray(out, dtype=float)
    if cfg.method == "savgol":
        return savgol(values, g, cfg.savgol_window, cfg.savgol_order)
    if cfg.method == "local_quadratic":
        return local_quadratic(values, g, cfg.lq_width_s)
    if cfg.method == "butterworth":
        return butterworth(values, g, cfg.butter_cutoff_hz, cfg.butter_order)
    return np.asarray(values, dtype=float).copy()


def local_quadratic(values: np.ndarray, g: Groups, width_s: float = 1.2, dt_s: float = FRAME_S) -> np.ndarray:
    """Local quadratic regression with Gaussian weights of std ``width_s`` (window +-3 std)."""
    reach = max(2, int(round(3.0 * width_s / dt_s)))
    weights = np.exp(-0.5 * (np.arange(reach + 1) * dt_s / width_s) ** 2)
    return local_polynomial_filter(values, g, weights, degree=2)


def sema_weights(width_s: float, dt_s: float = FRAME_S) -> np.ndarray:
    """Kernel weights ``exp(-j dt / T)`` for offsets j = 0 .. 3T/dt."""
    reach = max(1, int(round(3.0 * width_s / dt_s)))
    return np.exp(-np.arange(reach + 1) * dt_s / width_s)


def sema(values: np.ndarray, g: Groups, width_s: float = 0.5) -> np.ndarray:
    """Symmetric exponential moving average (Thiemann et al. 2008) with width ``width_s``.

    Near the ends of a trajectory the same kernel is used in a local linear fit over the samples
    that exist (see :func:`~preprocessing.grouped.local_polynomial_filter`).
    """
    return local_polynomial_filter(values, g, sema_weights(width_s), degree=1)


def savgol(values: np.ndarray, g: Groups, window: int = 21, order: int = 3) -> np.ndarray:
    """Savitzky-Golay smoothing per trajectory, equal to ``scipy.signal.savgol_filter(mode="interp")``
    for trajectories of at least ``window`` frames; in a shorter one each frame gets the
    least-squares polynomial of the same order over the frames of its window that exist."""
    x = np.asarray(values, dtype=float)
    half = window // 2
    coeffs = signal.savgol_coeffs(window, order)
    out = symmetric_kernel_filter(x, g, coeffs[half:])
    # the first and last `half` samples: evaluate the polynomial fitted to the first/last window
    offsets = np.arange(window)
    vander = np.vander(offsets, order + 1, increasing=True)
    proj = vander @ np.linalg.pinv(vander)  # window x window hat matrix of the least-squares fit
    ok = g.length >= window
    starts, ends = g.start[ok], g.start[ok] + g.length[ok]
    if starts.size:
        head = x[starts[:, None] + offsets] @ proj[:half].T
        tail = x[(ends - window)[:, None] + offsets] @ proj[window - half:].T
        out[starts[:, None] + np.arange(half)] = head
        out[(ends - half)[:, None] + np.arange(half)] = tail
    short = g.size < window
    if short.any():
        out[short] = local_polynomial_filter(x[short], Groups.from_ids(g.code[short]),
                                             np.ones(half + 1), degree=order)
    return out


def butterworth(values: np.ndarray, g: Groups, cutoff_hz: float = 1.0, order: int = 1,
                dt_s: float = FRAME_S, batch: int = 256) -> np.ndarray:
    """Zero-phase Butterworth low-pass per trajectory.

    Trajectories of similar length are stacked into a 2-D array (one row each) and filtered along
    the rows in one call. Each row is extended at both ends by a straight line with the end's
    mean slope, so the filter's start-up transient falls outside the data and a moving vehicle's
    end positions are not pulled back.
    """
    x = np.asarray(values, dtype=float)
    out = np.empty_like(x)
    sos = signal.butter(order, cutoff_hz, fs=1.0 / dt_s, output="sos")
    pad = int(np.ceil(3.0 / (2.0 * np.pi * cutoff_hz * dt_s))) * 3 + 10
    fit = 10  # samples used for the end slopes
    order_by_len = np.argsort(g.length, kind="stable")
    for b in range(0, order_by_len.size, batch):
        grp = order_by_len[b:b + batch]
        n = g.length[grp]
        start = g.start[grp]
        width = int(n.max()) + 2 * pad
        col = np.arange(width)[None, :] - pad  # sample index relative to the trajectory's start
        inside = (col >= 0) & (col < n[:, None])
        src = start[:, None] + np.clip(col, 0, n[:, None] - 1)
        vals = x[src]
        k = np.minimum(fit, n - 1)
        k_safe = np.maximum(k, 1)
        slope0 = (x[start + k] - x[start]) / k_safe
        slope1 = (x[start + n - 1] - x[start + n - 1 - k]) / k_safe
        before = x[start][:, None] + slope0[:, None] * col
        after = x[start + n - 1][:, None] + slope1[:, None] * (col - (n[:, None] - 1))
        rows = np.where(col < 0, before, np.where(inside, vals, after))
        filt = signal.sosfiltfilt(sos, rows, axis=1, padtype=None)
        out[src[inside]] = filt[inside]
    return out
