"""Neighbour tables: who node k hears from (model.md E11, E12, E15; section 4 "neighbourhood selection").

A :class:`Table` lists the *other* nodes of each neighbourhood in compressed sparse rows (CSR) over
the flat rows b = r N + k of a batch (run or row r, node k): the slots of row b are
``start[b]:start[b+1]``, ``nbr[s]`` is the flat row r N + l of slot s's neighbour l and
``valid[s]`` says whether the slot is used this iteration. Memory is proportional to the number of
links, not to N x (largest degree). Node k itself is never in the table; combination weights
carry it separately as ``a_kk``. Per-slot values (distances, a_lk, c_lk) are flat arrays (L,)
aligned with the slots. Every stage (adapt, combine, spacing, selective filter, metrics) works on
this one structure, whichever backend built it; restricting a table (failures, the selective
rule) only clears ``valid``, so per-slot values stay aligned within an iteration.

Rules:

- ``nearest``: G_{k,i} = {k} ∪ the n_nn nearest others with ||x_l - x_k|| <= R (the seed's ATC).
- ``radius``: G_{k,i} = {k} ∪ all others within R (the seed's eq. (ndef)).
- :func:`selective`: N^sel_{k,i} = {k} ∪ {j in G_{k,i}\\{k} : sig2_j <= sig2_k}, applied after the cap.
- :func:`available`: drops links to and from nodes that are not alive and links that are down
  (the failure models' hook; the identity when nothing fails).
- fixed graphs (static networks) come from :mod:`diffswarm.stages.graph`.

Backends (all give the same table; order: nearest rule by (distance, index), radius rule by index):
``dense`` (pairwise scan per node, compiled; small N), ``cells`` (cell lists of side R/2, compiled,
linear in N) and ``kdtree`` (scipy cKDTree per run). None builds an N x N array. ``auto`` takes
dense up to :data:`DENSE_MAX_NODES` nodes and cells above. The nearest rule keeps n_nn slots per
node (a slot is unused when fewer others lie within R); the radius rule has exactly one slot per link.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numba import njit, prange
from scipy.spatial import cKDTree

from ..core.stage import writes
from ..core.vec import sq_norm
from . import _search as kernels

#: the largest N for which the ``auto`` backend takes ``dense`` (cell lists above)
DENSE_MAX_NODES = 256


@dataclass(frozen=True, eq=False)
class Table:
    """Neighbour table in compressed sparse rows over B x N flat rows; see the module docstring."""

    start: np.ndarray  # (B*N + 1,) int64: the slots of flat row b are start[b]:start[b+1]
    nbr: np.ndarray  # (L,) int64: flat row r N + l of each slot's neighbour
    valid: np.ndarray  # (L,) bool
    B: int
    N: int
    symmetric: bool = False  # l in N_k exactly when k in N_l (radius rule, graphs, and their failures)

    @property
    def n_slots(self) -> int:
        """The number of slots L, used or not."""
        return self.nbr.size

    @cached_property
    def sizes(self) -> np.ndarray:
        """Slots per flat row (B*N,), used or not.

        Returns
        -------
        numpy.ndarray
            (B*N,) int64, start[b+1] - start[b].
        """
        return np.diff(self.start)

    @cached_property
    def count(self) -> np.ndarray:
        """``|N_k| - 1``, the number of *other* nodes in each neighbourhood, shape (B, N).

        Returns
        -------
        numpy.ndarray
            (B, N) int64, the used slots of each node.
        """
        return row_count(self.start, self.valid).reshape(self.B, self.N)

    @cached_property
    def heard(self) -> np.ndarray:
        """The number of nodes that list each node as a neighbour (its receivers), shape (B, N).

        Returns
        -------
        numpy.ndarray
            (B, N) int64; equal to :attr:`count` on a symmetric table.
        """
        if self.symmetric:
            return self.count
        return receivers(self.nbr, self.valid, self.B * self.N).reshape(self.B, self.N)

    @cached_property
    def totals(self) -> tuple:
        """(unicast, broadcast) receptions per row (B,): used slots, and nodes someone hears.

        Returns
        -------
        tuple of numpy.ndarray
            ((B,), (B,)) int64.
        """
        return row_receptions(self.start, self.nbr, self.valid, np.zeros(0), self.B, self.N)

    def csr(self):
        """(start, nbr, valid): the arrays the compiled kernels take.

        Returns
        -------
        start : numpy.ndarray
            (B*N + 1,) int64 row offsets.
        nbr : numpy.ndarray
            (L,) int64 flat row of each slot's neighbour.
        valid : numpy.ndarray
            (L,) bool, whether each slot is used.
        """
        return self.start, self.nbr, self.valid

    def row_sum(self, values: np.ndarray) -> np.ndarray:
        """sum over each flat row's slots, in slot order (B*N,); ``values`` (L,) (zero where unused).

        A slot-order sum: a row's result does not depend on the other rows of its batch.

        Parameters
        ----------
        values : numpy.ndarray
            (L,) per-slot values, zero on unused slots.

        Returns
        -------
        numpy.ndarray
            (B*N,) the sum over each flat row's slots.
        """
        return row_sum(self.start, values)

    def own(self, values: np.ndarray, unused=None) -> np.ndarray:
        """values[r, k, ...] of each slot's owner k: shape (L, ...); with ``unused`` (a number),
        that number on the unused slots instead.

        Parameters
        ----------
        values : numpy.ndarray
            (B, N, ...) per-node values.
        unused : float, optional
            Value put on the unused slots; None keeps the owner's value.

        Returns
        -------
        numpy.ndarray
            (L, ...) the owner's value on each slot.
        """
        v = values.reshape(self.B * self.N, *values.shape[2:])
        if v.ndim == 1 and v.dtype == np.float64:
            return spread(self.start, v, self.valid, np.nan if unused is None else float(unused), unused is not None)
        out = np.repeat(v, self.sizes, axis=0)
        if unused is not None:
            out[~self.valid] = unused
        return out

    def gather(self, values: np.ndarray) -> np.ndarray:
        """values[r, l, ...] of each slot's neighbour l: shape (L, ...).

        Parameters
        ----------
        values : numpy.ndarray
            (B, N, ...) per-node values.

        Returns
        -------
        numpy.ndarray
            (L, ...) the neighbour's value on each slot.
        """
        return values.reshape(self.B * self.N, *values.shape[2:])[self.nbr]

    def of_rows(self, values: np.ndarray) -> np.ndarray:
        """A per-batch-row value (B,) on each slot: shape (L,).

        Parameters
        ----------
        values : numpy.ndarray
            (B,) one value per batch row (float or bool).

        Returns
        -------
        numpy.ndarray
            (L,) the row's value on each of its slots.
        """
        if values.dtype == np.float64:
            per_node = np.repeat(values, self.N)
            return spread(self.start, per_node, self.valid, 0.0, False)
        return np.repeat(values, np.diff(self.start[:: self.N]))

    def restrict(self, keep: np.ndarray, symmetric: bool = False) -> Table:
        """The sub-table of slots where ``keep`` (L,) holds; the slots stay where they are.
        ``symmetric``: keep decides a link the same way from both ends (the table stays symmetric).

        Parameters
        ----------
        keep : numpy.ndarray
            (L,) bool, the slots to keep valid.
        symmetric : bool, optional
            True when ``keep`` is symmetric in the link's two ends.

        Returns
        -------
        Table
            The same slots, with ``valid & keep``.
        """
        return Table(self.start, self.nbr, self.valid & keep, self.B, self.N, self.symmetric and symmetric)

    def slots(self, rows) -> np.ndarray:
        """Slot indices (in order) of some batch rows (a slice or an index array).

        Parameters
        ----------
        rows : slice or numpy.ndarray
            Batch rows, indexing ``range(B)``.

        Returns
        -------
        numpy.ndarray
            int64 indices of the rows' slots, in slot order.
        """
        r = np.arange(self.B)[rows]
        lo, hi = self.start[r * self.N], self.start[(r + 1) * self.N]
        if r.size and np.all(r[1:] == r[:-1] + 1):  # a contiguous block of rows
            return np.arange(lo[0], hi[-1])
        return np.concatenate([np.arange(a, b) for a, b in zip(lo, hi)]) if r.size else np.zeros(0, np.int64)

    def select(self, rows) -> Table:
        """The table of some batch rows (a slice or an index array), renumbered 0 .. len - 1.

        Parameters
        ----------
        rows : slice or numpy.ndarray
            Batch rows, indexing ``range(B)``.

        Returns
        -------
        Table
            The sub-table of those rows, with B = their number.
        """
        r = np.arange(self.B)[rows]
        s = self.slots(rows)
        sizes = self.sizes.reshape(self.B, self.N)[r].reshape(-1)
        start = np.zeros(sizes.size + 1, np.int64)
        np.cumsum(sizes, out=start[1:])
        shift = np.repeat((r - np.arange(r.size)) * self.N, sizes.reshape(r.size, self.N).sum(axis=1))
        return Table(start, self.nbr[s] - shift, self.valid[s], r.size, self.N, self.symmetric)

    def padded(self):
        """(idx (B, N, K), valid (B, N, K)) with K the largest row size and node indices l
        (unused slots point at k itself): the table as dense arrays, for inspection and tests.

        Returns
        -------
        idx : numpy.ndarray
            (B, N, K) int64 node index l of each slot (k itself on unused slots).
        valid : numpy.ndarray
            (B, N, K) bool, whether each slot is used.
        """
        B, N = self.B, self.N
        sizes = self.sizes
        K = int(sizes.max()) if sizes.size else 0
        if self.n_slots == B * N * K:  # every row has K slots (the nearest rule): a reshape
            idx = (self.nbr.reshape(B, N, K) - (np.arange(B) * N)[:, None, None])
            return idx, self.valid.reshape(B, N, K)
        idx = np.broadcast_to(np.arange(N)[None, :, None], (B, N, K)).copy().reshape(B * N, K)
        valid = np.zeros((B * N, K), bool)
        row = np.repeat(np.arange(B * N), sizes)
        col = np.arange(self.n_slots) - self.start[row]
        idx[row, col] = self.nbr - (row // N) * N
        valid[row, col] = self.valid
        return idx.reshape(B, N, K), valid.reshape(B, N, K)

    @classmethod
    def from_padded(cls, idx: np.ndarray, valid: np.ndarray) -> Table:
        """The table of dense arrays idx, valid (B, N, K) of node indices (K slots per node).

        Parameters
        ----------
        idx : numpy.ndarray
            (B, N, K) int node index l of each slot.
        valid : numpy.ndarray
            (B, N, K) bool, whether each slot is used.

        Returns
        -------
        Table
            A table with K slots per flat row (L = B N K).
        """
        B, N, K = idx.shape
        nbr = (idx + (np.arange(B) * N)[:, None, None]).reshape(-1)
        return cls(np.arange(B * N + 1, dtype=np.int64) * K, nbr, np.ascontiguousarray(valid).reshape(-1), B, N)

    @classmethod
    def from_rows(cls, sizes: np.ndarray, local: np.ndarray, B: int, N: int, symmetric: bool = False) -> Table:
        """All-valid table from slots per flat row (B*N,) and each slot's node index l (L,).

        Parameters
        ----------
        sizes : numpy.ndarray
            (B*N,) int, slots per flat row.
        local : numpy.ndarray
            (L,) int, node index l (within its batch row) of each slot.
        B : int
            Batch rows.
        N : int
            Nodes per row.
        symmetric : bool, optional
            Whether l in N_k exactly when k in N_l.

        Returns
        -------
        Table
            The table, every slot valid.
        """
        start = np.zeros(B * N + 1, np.int64)
        np.cumsum(sizes, out=start[1:])
        nbr = local.astype(np.int64, copy=False)
        if B > 1:
            nbr = nbr + np.repeat(np.arange(B) * N, np.diff(start[::N]))
        return cls(start, nbr, np.ones(nbr.size, bool), B, N, symmetric)

    @classmethod
    def empty(cls, B: int, N: int) -> Table:
        """No neighbours at all (A = C = I).

        Parameters
        ----------
        B : int
            Batch rows.
        N : int
            Nodes per row.

        Returns
        -------
        Table
            A table with no slots (L = 0).
        """
        return cls(np.zeros(B * N + 1, np.int64), np.zeros(0, np.int64), np.zeros(0, bool), B, N)


@njit(cache=True, nogil=True)  # the light per-slot kernels are serial: memory-bound, and 3x faster to compile
def row_sum(start, values):
    """out[b] = sum_{s in start[b]:start[b+1]} values[s], in slot order.

    Parameters
    ----------
    start : numpy.ndarray
        (B*N + 1,) int64 row offsets.
    values : numpy.ndarray
        (L,) per-slot values.

    Returns
    -------
    numpy.ndarray
        (B*N,) per-row sums, of ``values``' dtype.
    """
    n = start.size - 1
    out = np.zeros(n, values.dtype)
    for b in range(n):
        acc = out[b]
        for s in range(start[b], start[b + 1]):
            acc += values[s]
        out[b] = acc
    return out


@njit(parallel=True, cache=True, nogil=True)
def spread(start, values, valid, fill, use_fill):
    """out[s] = values[b] on the slots s of flat row b (``fill`` on unused slots if ``use_fill``).

    Parameters
    ----------
    start : numpy.ndarray
        (B*N + 1,) int64 row offsets.
    values : numpy.ndarray
        (B*N,) float per-row values.
    valid : numpy.ndarray
        (L,) bool, whether each slot is used.
    fill : float
        Value for the unused slots.
    use_fill : bool
        Put ``fill`` on the unused slots (else they get the row's value too).

    Returns
    -------
    numpy.ndarray
        (L,) float per-slot values.
    """
    out = np.empty(start[-1])
    for b in prange(start.size - 1):
        v = values[b]
        for s in range(start[b], start[b + 1]):
            out[s] = v if (valid[s] or not use_fill) else fill
    return out


@njit(parallel=True, cache=True, nogil=True)
def row_receptions(start, nbr, valid, weights, B, N):
    """Per batch row: the used slots (unicast receptions) and the nodes someone hears (broadcast
    senders), without the (B, N) receivers array; with ``weights`` (L,), only the slots whose weight
    is not zero (an exchange those weights carry).

    Parameters
    ----------
    start : numpy.ndarray
        (B*N + 1,) int64 row offsets.
    nbr : numpy.ndarray
        (L,) int64 flat row of each slot's neighbour.
    valid : numpy.ndarray
        (L,) bool, whether each slot is used.
    weights : numpy.ndarray
        (L,) per-slot weights, or empty (every used slot).
    B, N : int
        Batch rows and nodes.

    Returns
    -------
    unicast, broadcast : numpy.ndarray
        (B,) int64 each.
    """
    uni = np.zeros(B, np.int64)
    bro = np.zeros(B, np.int64)
    for r in prange(B):
        seen = np.zeros(N, np.bool_)
        u = 0
        b = 0
        for s in range(start[r * N], start[(r + 1) * N]):
            if valid[s] and (weights.size == 0 or weights[s] != 0.0):
                u += 1
                l = nbr[s] - r * N
                if not seen[l]:
                    seen[l] = True
                    b += 1
        uni[r] = u
        bro[r] = b
    return uni, bro


@njit(cache=True, nogil=True)
def receivers(nbr, valid, n):
    """out[b] = the number of used slots whose neighbour is flat row b (who hears b).

    Parameters
    ----------
    nbr : numpy.ndarray
        (L,) int64 flat row of each slot's neighbour.
    valid : numpy.ndarray
        (L,) bool, whether each slot is used.
    n : int
        The number of flat rows B*N.

    Returns
    -------
    numpy.ndarray
        (B*N,) int64 counts.
    """
    out = np.zeros(n, np.int64)
    for s in range(nbr.size):
        if valid[s]:
            out[nbr[s]] += 1
    return out


@njit(cache=True, nogil=True)
def row_count(start, valid):
    """out[b] = the number of used slots of flat row b.

    Parameters
    ----------
    start : numpy.ndarray
        (B*N + 1,) int64 row offsets.
    valid : numpy.ndarray
        (L,) bool, whether each slot is used.

    Returns
    -------
    numpy.ndarray
        (B*N,) int64 counts, ``|N_k| - 1``.
    """
    n = start.size - 1
    out = np.zeros(n, np.int64)
    for b in range(n):
        c = 0
        for s in range(start[b], start[b + 1]):
            c += valid[s]
        out[b] = c
    return out


@dataclass(frozen=True)
class Geometry:
    """A geometric table and its distances (for the spacing law and the metrics)."""

    table: Table
    dist: np.ndarray  # (L,): ||x_l - x_k|| per slot, +inf on unused slots


#: the neighbour search backends
BACKENDS = ("dense", "cells", "kdtree")
RULES = ("nearest", "radius")


def choose_backend(N: int, backend: str = "auto") -> str:
    """'auto': dense up to DENSE_MAX_NODES nodes, cell lists above.

    Parameters
    ----------
    N : int
        Nodes per row.
    backend : str, optional
        'auto' or one of :data:`BACKENDS`.

    Returns
    -------
    str
        The backend to use: 'dense', 'cells' or 'kdtree'.

    Raises
    ------
    ValueError
        For an unknown backend.
    """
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

    Parameters
    ----------
    x : numpy.ndarray
        (B, N, M) positions x_{k,i}.
    rule : str
        'nearest' (the n_nn nearest within R) or 'radius' (all within R).
    radius : float or numpy.ndarray
        R, a scalar or (B,) per row.
    n_nn : int
        Neighbours kept by the nearest rule (ignored by the radius rule).
    backend : str, optional
        'auto', 'dense', 'cells' or 'kdtree' (see :func:`choose_backend`).
    hint : Table, optional
        A previous table of the same (B, N), used as the nearest search's starting guess.

    Returns
    -------
    Geometry
        The table of G_{k,i}\\{k} and its per-slot distances ||x_l - x_k|| (L,).

    Raises
    ------
    ValueError
        For an unknown rule or backend.
    """
    B, N, _ = x.shape
    if rule not in RULES:
        raise ValueError(f"unknown neighbour rule {rule!r}")
    backend = choose_backend(N, backend)
    x = np.ascontiguousarray(x, dtype=np.float64)
    radius = np.full(B, float(radius)) if np.ndim(radius) == 0 else np.asarray(radius, float)
    R2 = radius * radius
    h = hint.padded()[0] if hint is not None and (hint.B, hint.N) == (B, N) else None
    if backend == "dense":
        if rule == "nearest":
            idx, d2 = kernels.dense_nearest(x, min(n_nn, N - 1), R2, np.zeros((B, N, 0), np.int64) if h is None else h)
            table = Table.from_padded(idx, np.isfinite(d2))
            d2 = d2.reshape(-1)
        else:
            start = np.zeros(B * N + 1, np.int64)
            np.cumsum(kernels.dense_radius(x, R2, np.zeros(0, np.int64))[0].reshape(-1), out=start[1:])  # count only
            _, nbr, d2 = kernels.dense_radius(x, R2, start)
            table = Table(start, nbr, np.ones(nbr.size, bool), B, N, symmetric=True)
    else:
        if backend == "cells":
            parts = [_cells(x[b], rule, radius[b], n_nn, None if h is None else h[b]) for b in range(B)]
        else:
            parts = [_kdtree(x[b], rule, radius[b], n_nn) for b in range(B)]
        if B == 1:  # no stacking copy for a single (large) run
            sizes, local, d2 = parts[0]
        else:
            sizes, local, d2 = (np.concatenate([p[j] for p in parts]) for j in range(3))
        del parts
        table = Table.from_rows(sizes, local, B, N, symmetric=rule == "radius")
        if rule == "nearest":  # n_nn slots per node; a slot is unused when fewer lie within R
            table = table.restrict(np.isfinite(d2))
    return Geometry(table, np.sqrt(d2, out=d2))  # d2 becomes the distances, in place


def selective(table: Table, sig2: np.ndarray, rows: np.ndarray | None = None, received: np.ndarray | None = None) -> Table:
    """Keep neighbour j of node k only where sig2_j <= sig2_k (seed eq. (nnei), model.md E12);
    ``rows`` (B,) bool limits the filter to those rows (the others keep their whole table).

    Parameters
    ----------
    table : Table
        The neighbourhoods to filter.
    sig2 : numpy.ndarray
        (B, N) the nodes' noise variances sigma^2_k (or their ranking proxy).
    rows : numpy.ndarray, optional
        (B,) bool, the rows the filter applies to; None: all rows.
    received : numpy.ndarray, optional
        (L,) the sig2_j each slot's node received through a noisy or quantised link (None: exact).

    Returns
    -------
    Table
        The restricted table N^sel_{k,i}\\{k}.
    """
    keep = (table.gather(sig2) if received is None else received) <= table.own(sig2)
    if rows is not None:
        keep |= table.of_rows(~rows)
    return table.restrict(keep)


def available(table: Table, alive: np.ndarray | None = None, link_up=None) -> Table:
    """The sub-table of links whose both ends are ``alive`` (B, N) and that are up; None means all.
    ``link_up(table) -> (L,) bool`` decides each slot's link from the node identities, the same
    from both ends (a link is up or down), so a link's state does not depend on where it sits in
    the table. A node that is not alive hears nobody and is heard by nobody.

    Parameters
    ----------
    table : Table
        The neighbourhoods.
    alive : numpy.ndarray, optional
        (B, N) bool, the nodes that work this iteration; None: all.
    link_up : callable, optional
        ``link_up(table) -> (L,) bool``, the links that are up; None: all.

    Returns
    -------
    Table
        The restricted (symmetric when ``table`` is) table; ``table`` itself when nothing fails.
    """
    if alive is None and link_up is None:
        return table
    keep = np.ones(table.n_slots, bool)
    if alive is not None:
        keep &= table.own(alive) & table.gather(alive)
    if link_up is not None:
        keep &= link_up(table)
    return table.restrict(keep, symmetric=True)


@writes('geom', 'links')
def geometric_neighbourhoods(x, geom, *, rule, radius, n_nn, backend):
    """Step 4a: G_{k,i} from the positions x_{k,i}; the previous ``geom`` is the nearest search's hint.

    Parameters
    ----------
    x : numpy.ndarray
        (B, N, M) positions x_{k,i}.
    geom : Geometry or None
        The previous iteration's geometry (None at the start).
    rule : str
        'nearest' or 'radius'.
    radius : float or numpy.ndarray
        R, a scalar or (B,) per row.
    n_nn : int
        Neighbours kept by the nearest rule.
    backend : str
        The search backend (see :func:`choose_backend`).

    Returns
    -------
    dict
        ``geom``: the new :class:`Geometry`; ``links``: its table.
    """
    hint = geom.table if geom is not None and rule == "nearest" else None
    g = geometric(x, rule, radius, n_nn, backend, hint)
    return {"geom": g, "links": g.table}


@writes('table', 'reachable', 'links_down')
def combining_neighbourhoods(links, rank_var, faults, channel, *, selective_rows, cooperative_rows):
    """Step 4b: N_{k,i} per row: the available links (``reachable``: who could talk this iteration),
    filtered by the selective rule on the rows of selective algorithms, and emptied on the rows of
    non-cooperative ones.

    Parameters
    ----------
    links : Table
        The geometric (or fixed-graph) links.
    rank_var : numpy.ndarray
        (B, N) the noise variances sigma^2_k the selective rule ranks by.
    faults : Availability
        The iteration's failures (``alive``, ``link_up``).
    channel : Link or None
        The iteration's communication link: the sigma^2-hat_j a node compares with its own arrive
        through it (:mod:`~diffswarm.stages.channel`; None: exact).
    selective_rows : numpy.ndarray
        (B,) bool, rows that apply the selective rule.
    cooperative_rows : numpy.ndarray
        (B,) bool, rows that cooperate (the others get no neighbours).

    Returns
    -------
    dict
        ``table``: N_{k,i}\\{k}; ``reachable``: the available links before the selection;
        ``links_down``: (B,) directed links between live nodes that are down this iteration (None:
        no link model), whose messages are lost.
    """
    reachable = table = available(links, faults.alive, faults.link_up)
    down = None
    if faults.link_up is not None:
        live = available(links, faults.alive)
        down = (live.count.sum(axis=1) - reachable.count.sum(axis=1)).astype(float)
    if selective_rows.any():
        got = None
        if channel is not None and channel.touches("sigma"):
            got = channel.receive(channel.send(rank_var, "sigma", 0), table, "sigma", 0)
        table = selective(table, rank_var, rows=selective_rows, received=got)
    if not cooperative_rows.all():
        table = table.restrict(table.of_rows(cooperative_rows))
    return {"table": table, "reachable": reachable, "links_down": down}


# ----------------------------------------------------------------------------------------------
# per-run backends for large N: (N, M) -> sizes (N,) slots per node, local (L,) node index of
# each slot, d2 (L,) squared distance (+inf on unused slots)


CELLS_PER_RADIUS = 2  # cell side R/2: a node scans only the cells that meet its search ball


def _none(N):
    return np.zeros(N, np.int64), np.zeros(0, np.int64), np.zeros(0)


def _cells(x, rule, radius, n_nn, hint=None):
    """Cell lists (compiled kernel); no N x N array, linear in N.

    A swarm spread over far more cells than it has nodes (a few escaped far away) is handed to the
    k-d tree instead, which needs no grid.
    """
    N, M = x.shape
    if N <= 1:
        return _none(N)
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
        K = min(n_nn, N - 1)
        h = hint if hint is not None and hint.shape[0] == N else np.zeros((N, 0), np.int64)
        sizes = np.full(N, K, np.int64)
        local, d2, _ = kernels.cells_query(*args, K, R2, 0, h, np.arange(N + 1, dtype=np.int64) * K)
        return sizes, local, d2
    none = np.zeros((N, 0), np.int64)
    _, _, sizes = kernels.cells_query(*args, 0, R2, 1, none, np.zeros(0, np.int64))  # count only
    slot = np.zeros(N + 1, np.int64)
    np.cumsum(sizes, out=slot[1:])
    local, d2, _ = kernels.cells_query(*args, 0, R2, 1, none, slot)
    return sizes, local, d2


def _kdtree(x, rule, radius, n_nn):
    """scipy cKDTree (nearest: query with a distance bound; radius: query_pairs)."""
    N = x.shape[0]
    if N <= 1:
        return _none(N)
    tree = cKDTree(x)
    own = np.arange(N)[:, None]
    if rule == "nearest":
        K = min(n_nn, N - 1)
        if K <= 0:
            return _none(N)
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
        return np.full(N, K, np.int64), np.where(np.isfinite(d2), idx, own).reshape(-1), d2.reshape(-1)
    pairs = tree.query_pairs(radius, output_type="ndarray")
    src = np.concatenate([pairs[:, 0], pairs[:, 1]])
    dst = np.concatenate([pairs[:, 1], pairs[:, 0]])
    o = np.lexsort((dst, src))  # canonical: index order within a row
    src, dst = src[o], dst[o].astype(np.int64)
    diff = x[dst] - x[src]  # exact d2, as the other backends compute it
    return np.bincount(src, minlength=N).astype(np.int64), dst, sq_norm(diff)


def _rank(d2, ii):
    """Per-row order by (d2, index)."""
    o = np.argsort(ii, axis=1, kind="stable")
    o2 = np.argsort(np.take_along_axis(d2, o, 1), axis=1, kind="stable")
    return np.take_along_axis(o, o2, 1)
