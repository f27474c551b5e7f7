"""Neighbour tables: who node k hears from (model.md E11, E12, E15; section 4 "neighbourhood selection").

A :class:`Table` is a padded, batched list of the *other* nodes of each neighbourhood:
``idx[r, k, j]`` is the j-th neighbour of node k in run r and ``valid[r, k, j]`` says whether the
slot is used (unused slots point at k itself, so a gather is always safe). Node k itself is never in
the table; combination weights carry it separately as ``a_kk``. Every stage (adapt, combine,
spacing, selective filter, metrics) works on this one structure, whichever backend built it.

Rules
- ``nearest``: G_{k,i} = {k} ∪ the n_nn nearest others with ||x_l - x_k|| <= R (the seed's ATC).
- ``radius``: G_{k,i} = {k} ∪ all others within R (the seed's eq. (ndef)).
- :func:`selective`: N^sel_{k,i} = {k} ∪ {j in G_{k,i}\\{k} : sig2_j <= sig2_k}, applied after the cap.

Backends: ``dense`` (batched pairwise distances, small N) and ``kdtree`` (scipy cKDTree per run,
no N x N array). ``auto`` takes dense up to :data:`DENSE_MAX_NODES` nodes.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.spatial import cKDTree

DENSE_MAX_NODES = 256


@dataclass(frozen=True)
class Table:
    """Padded neighbour table of shape (R, N, K); see the module docstring."""

    idx: np.ndarray  # (R, N, K) int64
    valid: np.ndarray  # (R, N, K) bool

    @property
    def shape(self):
        return self.idx.shape

    @cached_property
    def count(self) -> np.ndarray:
        """|N_k| - 1, the number of *other* nodes in each neighbourhood, shape (R, N)."""
        return self.valid.sum(axis=-1)

    @cached_property
    def flat_idx(self) -> np.ndarray:
        R, N, _ = self.idx.shape
        return self.idx + (np.arange(R) * N)[:, None, None]

    def gather(self, values: np.ndarray) -> np.ndarray:
        """values[r, l, ...] for every table slot: shape (R, N, K, ...)."""
        R, N = values.shape[:2]
        return values.reshape(R * N, *values.shape[2:])[self.flat_idx]

    def restrict(self, keep: np.ndarray) -> "Table":
        """The sub-table of slots where ``keep`` (R, N, K) holds; the padding is left in place."""
        valid = self.valid & keep
        idx = np.where(valid, self.idx, np.arange(self.idx.shape[1])[None, :, None])
        return Table(idx, valid)

    @classmethod
    def empty(cls, R: int, N: int) -> "Table":
        """No neighbours at all (A = C = I)."""
        return cls(np.broadcast_to(np.arange(N)[None, :, None], (R, N, 0)).copy(), np.zeros((R, N, 0), bool))


@dataclass(frozen=True)
class Geometry:
    """A geometric table with the displacements it was built from (for spacing, metrics)."""

    table: Table
    disp: np.ndarray  # (R, N, K, M): x_l - x_k, zero on unused slots
    dist: np.ndarray  # (R, N, K): ||x_l - x_k||, +inf on unused slots


def geometric(x: np.ndarray, rule: str, radius: float, n_nn: int, backend: str = "auto") -> Geometry:
    """The geometric neighbourhoods G_{k,i}\\{k} of positions ``x`` (R, N, M)."""
    R, N, _ = x.shape
    if backend == "auto":
        backend = "dense" if N <= DENSE_MAX_NODES else "kdtree"
    if backend == "dense":
        table = _dense(x, rule, radius, n_nn)
    elif backend == "kdtree":
        parts = [_kdtree(x[r], rule, radius, n_nn) for r in range(R)]
        K = max(p[0].shape[1] for p in parts)
        table = Table(np.stack([_pad(p[0], K, np.arange(N)[:, None]) for p in parts]),
                      np.stack([_pad(p[1], K, False) for p in parts]))
    else:
        raise ValueError(f"unknown neighbour backend {backend!r}")
    disp = table.gather(x) - x[:, :, None, :]
    disp[~table.valid] = 0.0
    dist = np.sqrt((disp * disp).sum(-1))
    dist[~table.valid] = np.inf
    return Geometry(table, disp, dist)


def selective(table: Table, sig2: np.ndarray) -> Table:
    """Keep neighbour j of node k only where sig2_j <= sig2_k (seed eq. (nnei), model.md E12)."""
    return table.restrict(table.gather(sig2) <= sig2[:, :, None])


# ----------------------------------------------------------------------------------------------
# backends


def _dense(x, rule, radius, n_nn) -> Table:
    R, N, M = x.shape
    d2 = np.zeros((R, N, N))
    for m in range(M):  # loop over the 2 or 3 coordinates keeps memory at (R, N, N)
        diff = x[:, None, :, m] - x[:, :, None, m]
        d2 += diff * diff
    inside = d2 <= radius * radius
    inside[:, np.arange(N), np.arange(N)] = False
    if rule == "nearest":
        K = min(n_nn, N - 1)
        d2 = np.where(inside, d2, np.inf)
        if K < N - 1:
            idx = np.argpartition(d2, K - 1, axis=-1)[..., :K]
        else:
            idx = np.argsort(d2, axis=-1)[..., :K]
        valid = np.isfinite(np.take_along_axis(d2, idx, -1))
    elif rule == "radius":
        K = int(inside.sum(-1).max()) if N > 1 else 0
        idx = np.argsort(~inside, axis=-1, kind="stable")[..., :K]
        valid = np.take_along_axis(inside, idx, -1)
    else:
        raise ValueError(f"unknown neighbour rule {rule!r}")
    idx = np.where(valid, idx, np.arange(N)[None, :, None])
    return Table(np.ascontiguousarray(idx), np.ascontiguousarray(valid))


def _kdtree(x, rule, radius, n_nn):
    """One run (N, M) -> (idx (N, K), valid (N, K))."""
    N = x.shape[0]
    tree = cKDTree(x)
    own = np.arange(N)[:, None]
    if rule == "nearest":
        K = min(n_nn, N - 1)
        if K == 0:
            return np.zeros((N, 0), np.int64), np.zeros((N, 0), bool)
        # nextafter: cKDTree's bound is strict; the dense rule (and model.md) include distance == R
        _, ii = tree.query(x, k=K + 1, distance_upper_bound=np.nextafter(radius, np.inf))
        keep = (ii < N) & (ii != own)
        order = np.argsort(~keep, axis=1, kind="stable")[:, :K]
        valid = np.take_along_axis(keep, order, 1)
        idx = np.where(valid, np.take_along_axis(ii, order, 1), own)
        return idx.astype(np.int64), valid
    if rule == "radius":
        pairs = tree.query_pairs(radius, output_type="ndarray")
        src = np.concatenate([pairs[:, 0], pairs[:, 1]])
        dst = np.concatenate([pairs[:, 1], pairs[:, 0]])
        order = np.lexsort((dst, src))
        src, dst = src[order], dst[order]
        counts = np.bincount(src, minlength=N)
        K = int(counts.max()) if N else 0
        start = np.concatenate([[0], np.cumsum(counts)[:-1]])
        slot = np.arange(src.size) - start[src]
        idx = np.repeat(own, K, axis=1).astype(np.int64)
        valid = np.zeros((N, K), bool)
        idx[src, slot] = dst
        valid[src, slot] = True
        return idx, valid
    raise ValueError(f"unknown neighbour rule {rule!r}")


def _pad(a, K, fill):
    if a.shape[1] == K:
        return a
    pad = np.empty((a.shape[0], K - a.shape[1]), a.dtype)
    pad[...] = fill
    return np.concatenate([a, pad], axis=1)
