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
- :func:`available`: drops links to and from nodes that are not alive and links that are down
  (the failure models' hook; the identity when nothing fails).
- fixed graphs (static networks) come from :mod:`diffswarm.stages.graph`.

Backends (all give the same table; order: nearest rule by (distance, index), radius rule by index):
``dense`` (pairwise scan per node, compiled; small N), ``cells`` (cell lists of side R/2, compiled,
linear in N) and ``kdtree`` (scipy cKDTree per run). None builds an N x N array. ``auto`` takes
dense up to :data:`DENSE_MAX_NODES` nodes and cells above.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.spatial import cKDTree

from . import _search as kernels
from ..core.vec import slot_sum, sq_norm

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
        return slot_sum(self.valid.astype(np.int64))

    @cached_property
    def flat_idx(self) -> np.ndarray:
        R, N, _ = self.idx.shape
        return self.idx + (np.arange(R) * N)[:, None, None]

    def flat(self):
        """(flat_idx, valid) as (R*N, K) arrays for the compiled kernels."""
        R, N, K = self.idx.shape
        return self.flat_idx.reshape(R * N, K), self.valid.reshape(R * N, K)

    def gather(self, values: np.ndarray) -> np.ndarray:
        """values[r, l, ...] for every table slot: shape (R, N, K, ...)."""
        R, N = values.shape[:2]
        return values.reshape(R * N, *values.shape[2:])[self.flat_idx]

    def restrict(self, keep: np.ndarray) -> "Table":
        """The sub-table of slots where ``keep`` (R, N, K) holds; the padding is left in place."""
        valid = self.valid & keep
        idx = np.where(valid, self.idx, np.arange(self.idx.shape[1])[None, :, None])
        return Table(idx, valid)

    def select(self, rows) -> "Table":
        """The table of some batch rows (a slice or an index array)."""
        return Table(self.idx[rows], self.valid[rows])

    @classmethod
    def empty(cls, R: int, N: int) -> "Table":
        """No neighbours at all (A = C = I)."""
        return cls(np.broadcast_to(np.arange(N)[None, :, None], (R, N, 0)).copy(), np.zeros((R, N, 0), bool))


@dataclass(frozen=True)
class Geometry:
    """A geometric table and its distances (for the spacing law and the metrics)."""

    table: Table
    dist: np.ndarray  # (R, N, K): ||x_l - x_k||, +inf on unused slots


BACKENDS = ("dense", "cells", "kdtree")
RULES = ("nearest", "radius")


def choose_backend(N: int, backend: str = "auto") -> str:
    """'auto': dense up to DENSE_MAX_NODES nodes, cell lists above."""
    if backend == "auto":
        return "dense" if N <= DENSE_MAX_NODES else "cells"
    if backend not in BACKENDS:
        raise ValueError(f"unknown neighbour backend {backend!r}")
    return backend


def geometric(x: np.ndarray, rule: str, radius, n_nn: int, backend: str = "auto", hint: Table | None = None) -> Geometry:
    """The geometric neighbourhoods G_{k,i}\\{k} of positions ``x`` (B, N, M); ``radius`` is R,
    one value or one per row (B,).

    ``hint``, e.g. the previous iteration's table, only speeds up the nearest search (dense and
    cells); the result does not depend on it.
    """
    B, N, _ = x.shape
    if rule not in RULES:
        raise ValueError(f"unknown neighbour rule {rule!r}")
    backend = choose_backend(N, backend)
    x = np.ascontiguousarray(x, dtype=np.float64)
    radius = np.full(B, float(radius)) if np.ndim(radius) == 0 else np.asarray(radius, float)
    R2 = radius * radius
    h = hint.idx if hint is not None and hint.idx.shape[:2] == (B, N) else None
    if backend == "dense":
        if rule == "nearest":
            idx, d2 = kernels.dense_nearest(x, min(n_nn, N - 1), R2, np.zeros((B, N, 0), np.int64) if h is None else h)
        else:
            K = int(kernels.dense_radius(x, R2, 0)[2].max()) if N > 1 else 0
            idx, d2, _ = kernels.dense_radius(x, R2, K)
    else:
        if backend == "cells":
            parts = [_cells(x[b], rule, radius[b], n_nn, None if h is None else h[b]) for b in range(B)]
        else:
            parts = [_kdtree(x[b], rule, radius[b], n_nn) for b in range(B)]
        if B == 1:  # no stacking copy for a single (large) run
            idx, d2 = parts[0][0][None], parts[0][1][None]
        else:
            K = max(p[0].shape[1] for p in parts)
            idx = np.stack([_pad(p[0], K, np.arange(N)[:, None]) for p in parts])
            d2 = np.stack([_pad(p[1], K, np.inf) for p in parts])
        del parts
    valid = np.isfinite(d2)
    return Geometry(Table(idx, valid), np.sqrt(d2, out=d2))  # d2 becomes the distances, in place


def selective(table: Table, sig2: np.ndarray, rows: np.ndarray | None = None) -> Table:
    """Keep neighbour j of node k only where sig2_j <= sig2_k (seed eq. (nnei), model.md E12);
    ``rows`` (R,) bool limits the filter to those rows (the others keep their whole table)."""
    keep = table.gather(sig2) <= sig2[:, :, None]
    if rows is not None:
        keep |= ~rows[:, None, None]
    return table.restrict(keep)


def available(table: Table, alive: np.ndarray | None = None, link_up=None) -> Table:
    """The sub-table of links whose both ends are ``alive`` (B, N) and that are up; None means all.
    ``link_up(table) -> (B, N, K) bool`` decides each slot's link from the node identities
    (``table.idx``), so a link's state does not depend on where it sits in a padded table. A node
    that is not alive hears nobody and is heard by nobody."""
    if alive is None and link_up is None:
        return table
    keep = np.ones(table.shape, bool)
    if alive is not None:
        keep &= alive[:, :, None] & table.gather(alive)
    if link_up is not None:
        keep &= link_up(table)
    return table.restrict(keep)


def geometric_neighbourhoods(x, geom, *, rule, radius, n_nn, backend):
    """Step 4a: G_{k,i} from the positions x_{k,i}; the previous ``geom`` is the nearest search's hint."""
    hint = geom.table if geom is not None and rule == "nearest" else None
    g = geometric(x, rule, radius, n_nn, backend, hint)
    return {"geom": g, "links": g.table}


def combining_neighbourhoods(links, rank_var, faults, *, selective_rows, cooperative_rows):
    """Step 4b: N_{k,i} per row: the available links (``reachable``: who could talk this iteration),
    filtered by the selective rule on the rows of selective algorithms, and emptied on the rows of
    non-cooperative ones."""
    reachable = table = available(links, faults.alive, faults.link_up)
    if selective_rows.any():
        table = selective(table, rank_var, rows=selective_rows)
    if not cooperative_rows.all():
        table = table.restrict(cooperative_rows[:, None, None])
    return {"table": table, "reachable": reachable}


# ----------------------------------------------------------------------------------------------
# per-run backends for large N: (N, M) -> idx (N, K), d2 (N, K) (+inf on unused slots)


CELLS_PER_RADIUS = 2  # cell side R/2: a node scans only the cells that meet its search ball


def _cells(x, rule, radius, n_nn, hint=None):
    """Cell lists (compiled kernel); no N x N array, linear in N.

    A swarm spread over far more cells than it has nodes (a few escaped far away) is handed to the
    k-d tree instead, which needs no grid.
    """
    N, M = x.shape
    if N <= 1:
        return np.zeros((N, 0), np.int64), np.zeros((N, 0))
    side = radius / CELLS_PER_RADIUS
    pad = CELLS_PER_RADIUS + 1
    origin = x.min(axis=0)
    ext = np.floor((x.max(axis=0) - origin) / side).astype(np.int64) + 2 * pad + 1  # the padding cells stay empty
    if np.prod(ext.astype(float)) > 8.0 * N + 4096:
        return _kdtree(x, rule, radius, n_nn)
    strides = np.ones(M, np.int64)
    for m in range(M - 2, -1, -1):
        strides[m] = strides[m + 1] * ext[m + 1]
    order, start, xs, cells = kernels.cell_grid(x, origin, side, pad, ext, strides)
    args = (xs, order, cells, start, strides, origin, side)
    R2 = radius * radius
    if rule == "nearest":
        h = hint if hint is not None and hint.shape[0] == N else np.zeros((N, 0), np.int64)
        idx, d2, _ = kernels.cells_query(*args, min(n_nn, N - 1), R2, 0, h)
        return idx, d2
    none = np.zeros((N, 0), np.int64)
    _, _, counts = kernels.cells_query(*args, 0, R2, 1, none)
    idx, d2, _ = kernels.cells_query(*args, int(counts.max()), R2, 1, none)
    return idx, d2


def _kdtree(x, rule, radius, n_nn):
    """scipy cKDTree (nearest: query with a distance bound; radius: query_pairs)."""
    N = x.shape[0]
    tree = cKDTree(x)
    own = np.arange(N)[:, None]
    if rule == "nearest":
        K = min(n_nn, N - 1)
        if K <= 0:
            return np.zeros((N, 0), np.int64), np.zeros((N, 0))
        # nextafter: cKDTree's bound is strict; the dense rule (and model.md) include distance == R.
        # Three spare candidates, re-ranked by exact (d2, index), make ties canonical as in the other backends.
        k = min(K + 4, N)
        _, ii = tree.query(x, k=k, distance_upper_bound=np.nextafter(radius, np.inf), workers=-1)
        ii = ii.reshape(N, k)
        keep = (ii < N) & (ii != own)
        ii = np.where(keep, ii, own)
        diff = x[ii] - x[:, None, :]
        d2 = np.where(keep, sq_norm(diff), np.inf)
        order = _rank(d2, ii)[:, :K]
        idx = np.take_along_axis(ii, order, 1).astype(np.int64)
        d2 = np.take_along_axis(d2, order, 1)
        return np.where(np.isfinite(d2), idx, own), d2
    else:
        pairs = tree.query_pairs(radius, output_type="ndarray")
        src = np.concatenate([pairs[:, 0], pairs[:, 1]])
        dst = np.concatenate([pairs[:, 1], pairs[:, 0]])
        o = np.lexsort((dst, src))  # canonical: index order within a row
        src, dst = src[o], dst[o]
        counts = np.bincount(src, minlength=N)
        K = int(counts.max()) if N else 0
        start = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
        slot = np.arange(src.size) - start[src]
        idx = np.repeat(own, K, axis=1).astype(np.int64)
        valid = np.zeros((N, K), bool)
        idx[src, slot] = dst
        valid[src, slot] = True
    diff = x[idx] - x[:, None, :]  # exact d2, as the other backends compute it
    d2 = np.where(valid, sq_norm(diff), np.inf)
    return idx, d2


def _rank(d2, ii):
    """Per-row order by (d2, index)."""
    o = np.argsort(ii, axis=1, kind="stable")
    o2 = np.argsort(np.take_along_axis(d2, o, 1), axis=1, kind="stable")
    return np.take_along_axis(o, o2, 1)


def _pad(a, K, fill):
    if a.shape[1] == K:
        return a
    pad = np.empty((a.shape[0], K - a.shape[1]), a.dtype)
    pad[...] = fill
    return np.concatenate([a, pad], axis=1)
