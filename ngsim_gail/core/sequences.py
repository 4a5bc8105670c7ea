"""The sequence layout of a batch, for recurrent policies.

A batch's rows (``T × N``, row ``t·N + n`` is step t of env column n) form *segments*: the runs of
consecutive steps of one episode within one column. A recurrent policy processes each segment in time
order from its initial state ``h0``:

* a segment that begins an episode starts from the policy's initial state (zeros);
* the first segment of a column, when its episode began in an earlier batch, starts from the state
  the sampler carried over the batch cut. That state is an input of the batch, like an observation:
  it was computed with the sampling-time weights, and TRPO's surrogate, KL and Fisher-vector product
  hold it fixed (no gradient flows into the previous batch). Nothing is burnt in and no step is lost.

:class:`Segments` pads the segments into an ``(L, S)`` grid (L the longest, S the number of segments)
so that one unrolled loop of L steps serves all of them, and maps the grid back to the batch's rows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch


@dataclass(frozen=True)
class Segments:
    """Rows grouped into segments, padded into an ``(L, S)`` grid (see the module doc)."""

    index: torch.Tensor
    """(L, S) long: the batch row of step l of segment s (0 in the padding)."""
    mask: torch.Tensor
    """(L, S) bool: True where step l of segment s exists."""
    order: torch.Tensor
    """(rows,) long: ``grid[mask][order]`` lists the grid's entries in batch-row order."""
    h0: torch.Tensor
    """(S, H): each segment's initial state."""

    @property
    def num_rows(self) -> int:
        return int(self.order.numel())

    def pad(self, rows: torch.Tensor) -> torch.Tensor:
        """(rows, ...) -> (L, S, ...): the rows of each segment in time order (padding repeats row 0)."""
        return rows[self.index]

    def unpad(self, grid: torch.Tensor) -> torch.Tensor:
        """(L, S, ...) -> (rows, ...) in batch-row order (the padding dropped)."""
        return grid[self.mask][self.order]

    def subset(self, segment_ids: np.ndarray) -> tuple[Segments, np.ndarray]:
        """The layout of some segments alone, and the batch rows it covers (in the new layout's row
        order): for minibatches of whole sequences."""
        ids = torch.as_tensor(np.asarray(segment_ids, np.int64))
        mask = self.mask[:, ids]
        rows = self.index[:, ids][mask]                   # grid order; renumber them 0..n-1
        length = int(mask.sum(0).max()) if len(ids) else 0
        grid = torch.zeros(mask.shape, dtype=torch.long)
        grid[mask] = torch.arange(len(rows))
        sub = Segments(grid[:length], mask[:length], torch.arange(len(rows)), self.h0[ids])
        return sub, rows.numpy()


def segments_of(starts: np.ndarray, h0: np.ndarray | torch.Tensor) -> Segments:
    """The layout of a ``(T, N)`` batch whose row ``(t, n)`` begins a segment where ``starts[t, n]``
    (row 0 of every column always does). Segments are numbered column by column, in time order
    within a column; ``h0`` (S, H) holds their initial states in that order."""
    starts = np.array(starts, dtype=bool, copy=True)
    if starts.ndim != 2:
        raise ValueError(f"starts must be (T, N), got shape {starts.shape}")
    T, N = starts.shape
    starts[0] = True
    by_column = starts.T.reshape(-1)                        # (N·T): column n, then time t
    first = np.flatnonzero(by_column)
    seg = np.cumsum(by_column) - 1
    pos = np.arange(N * T) - first[seg]                     # step within its segment
    t, n = np.arange(N * T) % T, np.arange(N * T) // T
    h0 = torch.as_tensor(h0, dtype=torch.float32)
    if h0.shape[0] != len(first):
        raise ValueError(f"h0 has {h0.shape[0]} initial states for {len(first)} segments")
    L = int(pos.max()) + 1 if pos.size else 0
    index = torch.zeros((L, len(first)), dtype=torch.long)
    mask = torch.zeros((L, len(first)), dtype=torch.bool)
    index[pos, seg] = torch.as_tensor(t * N + n)
    mask[pos, seg] = True
    order = torch.argsort(index[mask])
    return Segments(index, mask, order, h0)


def episode_segments(episode_lengths: np.ndarray, hidden_size: int) -> Segments:
    """The layout of whole episodes stored one after another (expert data): one column, a segment
    per episode, each from the zero state."""
    lengths = np.asarray(episode_lengths, np.int64)
    starts = np.zeros((int(lengths.sum()), 1), bool)
    starts[np.r_[0, np.cumsum(lengths)[:-1]], 0] = True
    return segments_of(starts, np.zeros((len(lengths), hidden_size), np.float32))
