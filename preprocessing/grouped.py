"""Vectorised signal operations over many trajectories stored back to back.

Rows are sorted by trajectory, then frame. A :class:`Groups` describes that layout once; the
functions below then work on whole columns at a time (numpy, no Python loop over rows or
vehicles), never mixing samples of two trajectories.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Groups:
    """Back-to-back layout of trajectories: ``start``/``length`` per group, ``pos``/``size`` per row."""

    start: np.ndarray
    length: np.ndarray
    pos: np.ndarray
    size: np.ndarray
    code: np.ndarray

    @classmethod
    def from_ids(cls, ids: np.ndarray) -> Groups:
        """Groups from a per-row id column in which each trajectory's rows are contiguous."""
        ids = np.asarray(ids)
        n = ids.size
        if n == 0:
            e = np.zeros(0, dtype=np.int64)
            return cls(e, e, e, e, e)
        starts = np.concatenate([[0], np.flatnonzero(ids[1:] != ids[:-1]) + 1])
        length = np.diff(np.concatenate([starts, [n]]))
        code = np.repeat(np.arange(starts.size), length)
        pos = np.arange(n) - starts[code]
        return cls(starts, length, pos, length[code], code)

    @property
    def n_rows(self) -> int:
        return int(self.pos.size)

    @property
    def first(self) -> np.ndarray:
        return self.pos == 0

    @property
    def last(self) -> np.ndarray:
        return self.pos == self.size - 1


def shifted(values: np.ndarray, k: int, fill=np.nan) -> np.ndarray:
    """``values[i + k]`` (``fill`` outside the array); callers mask rows that leave their group."""
    out = np.full_like(values, fill, dtype=np.result_type(values, np.asarray(fill)))
    if k > 0:
        out[:-k] = values[k:]
    elif k < 0:
        out[-k:] = values[:k]
    else:
        out[:] = values
    return out


def gradient(values: np.ndarray, time_s: np.ndarray, g: Groups) -> np.ndarray:
    """d values / d t per trajectory: central differences inside, one-sided at the ends.

    A one-row trajectory gets 0. ``time_s`` gives the actual sample times, so gaps are respected.
    """
    v = np.asarray(values, dtype=float)
    t = np.asarray(time_s, dtype=float)
    nxt_v, prv_v = shifted(v, 1), shifted(v, -1)
    nxt_t, prv_t = shifted(t, 1), shifted(t, -1)
    first, last = g.first, g.last
    hi_v = np.where(last, v, nxt_v)
    lo_v = np.where(first, v, prv_v)
    hi_t = np.where(last, t, nxt_t)
    lo_t = np.where(first, t, prv_t)
    dt = hi_t - lo_t
    with np.errstate(invalid="ignore", divide="ignore"):
        out = (hi_v - lo_v) / dt
    return np.where(dt > 0, out, 0.0)


def angle_gradient(angle_rad: np.ndarray, time_s: np.ndarray, g: Groups) -> np.ndarray:
    """Like :func:`gradient` for an angle: differences are wrapped to (-pi, pi] first."""
    a = np.asarray(angle_rad, dtype=float)
    t = np.asarray(time_s, dtype=float)
    first, last = g.first, g.last
    hi = np.where(last, a, shifted(a, 1))
    lo = np.where(first, a, shifted(a, -1))
    dt = np.where(last, t, shifted(t, 1)) - np.where(first, t, shifted(t, -1))
    d = np.angle(np.exp(1j * (hi - lo)))
    with np.errstate(invalid="ignore", divide="ignore"):
        out = d / dt
    return np.where(dt > 0, out, 0.0)


def backward_difference(values: np.ndarray, time_s: np.ndarray, g: Groups) -> np.ndarray:
    """(v[i] - v[i-1]) / dt within each trajectory; NaN on each trajectory's first row."""
    v = np.asarray(values, dtype=float)
    t = np.asarray(time_s, dtype=float)
    dt = t - shifted(t, -1)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = (v - shifted(v, -1)) / dt
    return np.where(g.first | ~(dt > 0), np.nan, out)


def symmetric_kernel_filter(values: np.ndarray, g: Groups, weights: np.ndarray) -> np.ndarray:
    """Weighted moving average with weight ``weights[j]`` at offsets ``±j`` (j = 0..W).

    Near a trajectory's ends the window shrinks *symmetrically* to the samples available on both
    sides (Thiemann, Treiber & Kesting 2008, eq. 3), so a steadily moving vehicle's position is
    not pulled towards its interior at the first and last frames.
    """
    x = np.asarray(values, dtype=float)
    w = np.asarray(weights, dtype=float)
    half = np.minimum(np.minimum(g.pos, g.size - 1 - g.pos), w.size - 1)
    num = w[0] * x
    den = np.full_like(x, w[0])
    for j in range(1, w.size):
        inside = half >= j
        num += np.where(inside, w[j] * (shifted(x, j, 0.0) + shifted(x, -j, 0.0)), 0.0)
        den += np.where(inside, 2.0 * w[j], 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):  # den = 0 only for an all-zero window
        return num / den


def local_polynomial_filter(values: np.ndarray, g: Groups, weights: np.ndarray, degree: int = 1,
                            chunk: int = 50_000) -> np.ndarray:
    """Kernel-weighted local polynomial fit of ``degree``, evaluated at each row.

    Offset ``j`` (frames) gets weight ``weights[|j|]``; the window is cut to the samples of the
    same trajectory. Degree 1 in the interior equals the weighted moving average; near the ends
    the fit keeps a steadily moving vehicle unbiased with the full smoothing strength (shrinking
    the window instead, as Thiemann et al. 2008 do, leaves the end samples nearly raw, which
    explodes when differentiated). Degree 2 is also unbiased for constant acceleration.

    Rows with the whole window inside their trajectory share one equivalent kernel (a single
    vectorised convolution); only the rows near the ends solve their own small normal equations.
    Where a trajectory has too few samples for ``degree`` (a 3-frame track and a cubic), the fit
    takes the highest degree its samples allow.
    """
    x = np.asarray(values, dtype=float)
    w = np.asarray(weights, dtype=float)
    reach = w.size - 1
    offsets = np.arange(-reach, reach + 1)
    kernel_w = w[np.abs(offsets)]
    vander = np.vander(offsets, degree + 1, increasing=True).astype(float)
    normal = vander.T @ (kernel_w[:, None] * vander)
    equivalent = np.linalg.solve(normal, vander.T * kernel_w)[0]  # fit at offset 0 = sum e_j x_j
    out = symmetric_kernel_filter(x, g, equivalent[reach:])
    edge = np.flatnonzero((g.pos < reach) | (g.size - 1 - g.pos < reach))
    for lo in range(0, edge.size, chunk):
        rows = edge[lo:lo + chunk]
        idx = rows[:, None] + offsets[None, :]
        inside = (g.pos[rows, None] + offsets >= 0) & (g.pos[rows, None] + offsets < g.size[rows, None])
        wk = np.where(inside, kernel_w, 0.0)
        xk = x[np.clip(idx, 0, x.size - 1)]
        a = np.einsum("rk,kp,kq->rpq", wk, vander, vander)
        b = np.einsum("rk,kp,rk->rp", wk, vander, xk)
        fit = x[rows].copy()
        todo = np.ones(rows.size, dtype=bool)
        for deg in range(degree, -1, -1):  # too few samples for the fit: the highest degree they allow
            p = deg + 1
            sub_a, sub_b = a[todo][:, :p, :p], b[todo][:, :p]
            scale = sub_a[:, 0, 0]  # the window's weight sum
            with np.errstate(under="ignore"):
                ok = (scale > 0) & (np.abs(np.linalg.det(sub_a)) > 1e-9 * scale ** p)
            if ok.any():
                idx = np.flatnonzero(todo)[ok]
                fit[idx] = np.linalg.solve(sub_a[ok], sub_b[ok][..., None])[:, 0, 0]
                todo[idx] = False
            if not todo.any():
                break
        out[rows] = fit
    return out


def dilate(mask: np.ndarray, g: Groups, radius: int) -> np.ndarray:
    """Grow a boolean mask by ``radius`` rows on each side, within each trajectory."""
    m = np.asarray(mask, dtype=bool)
    out = m.copy()
    for j in range(1, radius + 1):
        out |= (shifted(m, j, False) & (g.pos + j < g.size))
        out |= (shifted(m, -j, False) & (g.pos - j >= 0))
    return out


def forward_fill(values: np.ndarray, valid: np.ndarray, g: Groups) -> np.ndarray:
    """Replace invalid rows by the last valid value of the same trajectory (then the next valid one
    for leading invalid rows). Rows of a trajectory with no valid row keep their own value."""
    v = np.asarray(values)
    valid = np.asarray(valid, dtype=bool)
    idx = np.where(valid, np.arange(v.size), -1)
    # the running maximum of valid row indices, restarted per trajectory
    base = g.start[g.code]
    idx = np.where(idx >= base, idx, -1)
    ff = _segment_running_max(idx, g)
    # leading rows: take the first valid row of the trajectory instead
    rows = np.flatnonzero(valid)
    fv = np.full(g.start.size, np.iinfo(np.int64).max, dtype=np.int64)
    np.minimum.at(fv, g.code[rows], rows)
    lead = ff < 0
    has_valid = fv[g.code] != np.iinfo(np.int64).max
    ff = np.where(lead & has_valid, fv[g.code], ff)
    ff = np.where(ff < 0, np.arange(v.size), ff)
    return v[ff]


def interpolate_rows(values: np.ndarray, bad: np.ndarray, g: Groups) -> np.ndarray:
    """Replace ``bad`` rows by linear interpolation between the nearest good rows of the same
    trajectory; bad rows before the first or after the last good row take that row's value."""
    v = np.asarray(values, dtype=float)
    good = ~np.asarray(bad, dtype=bool)
    if good.all() or not good.any():
        return v.copy()
    rows = np.arange(v.size)
    prev = _segment_running_max(np.where(good, rows, -1), g)
    rev = Groups.from_ids(g.code[::-1])
    nxt = _segment_running_max(np.where(good[::-1], rows, -1), rev)[::-1]
    nxt = np.where(nxt >= 0, v.size - 1 - nxt, -1)
    both = (prev >= 0) & (nxt >= 0)
    p, n = np.where(both, prev, 0), np.where(both, nxt, 0)
    span = np.where(both, n - p, 1)
    frac = np.where(both, (rows - p) / np.maximum(span, 1), 0.0)
    interp = v[p] + frac * (v[n] - v[p])
    held = forward_fill(v, good, g)
    return np.where(good, v, np.where(both, interp, held))


def _segment_running_max(idx: np.ndarray, g: Groups) -> np.ndarray:
    """Running maximum of ``idx`` restarted at each trajectory (values are -1 or row indices)."""
    # row indices increase with the row, so offsetting by the group's code keeps groups separate
    big = np.int64(idx.size + 1)
    shifted_idx = np.where(idx >= 0, idx + g.code * big, g.code * big - 1)
    run = np.maximum.accumulate(shifted_idx)
    out = run - g.code * big
    return np.where(out >= 0, out, -1)


def count_changes(values: np.ndarray, g: Groups) -> int:
    """How often ``values`` changes from one row to the next inside a trajectory."""
    v = np.asarray(values)
    return int(((v[1:] != v[:-1]) & ~g.first[1:]).sum()) if v.size else 0


def segment_sum(values: np.ndarray, g: Groups) -> np.ndarray:
    """Sum of ``values`` per trajectory."""
    return np.add.reduceat(np.asarray(values, dtype=float), g.start) if g.start.size else np.zeros(0)
