"""Compiled neighbour searches (numba) behind :func:`diffswarm.stages.neighbors.geometric`.

Neighbour order is canonical: nearest rule by (squared distance, index), radius rule by index, so
every backend builds the same tables. Each node's result is computed by one thread; no fastmath.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

_OPTS = dict(cache=True, nogil=True)


@njit(inline="always")
def _insert(best_d, best_i, d2, l, K):
    """Insert (d2, l) into the K-best list sorted by (d2, index)."""
    j = K - 1
    if d2 > best_d[j] or (d2 == best_d[j] and l > best_i[j]):
        return
    while j > 0 and (d2 < best_d[j - 1] or (d2 == best_d[j - 1] and l < best_i[j - 1])):
        best_d[j] = best_d[j - 1]
        best_i[j] = best_i[j - 1]
        j -= 1
    best_d[j] = d2
    best_i[j] = l


@njit(parallel=True, **_OPTS)
def dense_nearest(x, K, R2, hint):
    """For each run and node, the K nearest others with squared distance <= R2[r] (O(N^2) per run).

    x (B, N, M) -> idx (B, N, K) node indices, d2 (B, N, K) (+inf on unused slots).
    ``hint`` (B, N, Kh), e.g. last iteration's neighbours (Kh may be 0), only prunes: when K
    distinct hinted nodes lie within R, the largest of their d2 bounds the K-th smallest, and only
    candidates under that bound are ranked. The result is the same for any hint, since
    (d2, index) orders the candidates uniquely.

    Parameters
    ----------
    x : numpy.ndarray
        (B, N, M) float64 positions, B batch rows.
    K : int
        Neighbours per node, at most N - 1.
    R2 : numpy.ndarray
        (B,) squared search radius R^2 per run.
    hint : numpy.ndarray
        (B, N, Kh) int64 candidate node indices (Kh may be 0).

    Returns
    -------
    idx : numpy.ndarray
        (B, N, K) int64 neighbour node indices l (k itself on unused slots).
    d2 : numpy.ndarray
        (B, N, K) squared distances ||x_l - x_k||^2, +inf on unused slots.
    """
    B, N, M = x.shape
    Kh = hint.shape[2]
    idx = np.empty((B, N, K), np.int64)
    d2o = np.empty((B, N, K))
    for r in prange(B):  # scratch per run: heap allocation per node would dominate
        dk = np.empty(N)  # squared distances from node k (a row at a time: the loop vectorises)
        best_d = np.empty(K)
        best_i = np.empty(K, np.int64)
        R2r = R2[r]
        X0 = np.empty(N)  # the coordinates as contiguous columns (2-D)
        X1 = np.empty(N)
        if M == 2:
            for l in range(N):
                X0[l] = x[r, l, 0]
                X1[l] = x[r, l, 1]
        for k in range(N):
            if M == 2:  # unrolled: the same operations in the same order as the loop (0 + a == a)
                xk, yk = X0[k], X1[k]
                for l in range(N):
                    dx = X0[l] - xk
                    dy = X1[l] - yk
                    dk[l] = dx * dx + dy * dy
            else:
                for l in range(N):
                    s = 0.0
                    for m in range(M):
                        dx = x[r, l, m] - x[r, k, m]
                        s += dx * dx
                    dk[l] = s
            dk[k] = np.inf
            tau = R2r
            if Kh >= K:
                t = 0.0
                n_ok = 0
                for h in range(Kh):
                    l = hint[r, k, h]
                    if l != k and dk[l] <= R2r:
                        n_ok += 1
                        t = max(t, dk[l])
                if n_ok >= K:
                    tau = t
            for j in range(K):
                best_d[j] = np.inf
                best_i[j] = k
            for l in range(N):
                s = dk[l]
                if s <= tau and (s < best_d[K - 1] or (s == best_d[K - 1] and l < best_i[K - 1])):
                    _insert(best_d, best_i, s, l, K)
            for j in range(K):
                idx[r, k, j] = best_i[j]
                d2o[r, k, j] = best_d[j]
    return idx, d2o


@njit(parallel=True, **_OPTS)
def dense_radius(x, R2, start):
    """All others within sqrt(R2[r]) of each node, in index order (O(N^2) per run).

    With an empty ``start``, only counts: returns the count per node (B, N). Else fills the slots
    start[b]:start[b+1] of flat row b = r N + k (a prefix sum of those counts): nbr (L,) flat rows
    r N + l and d2 (L,). Returns (count, nbr, d2).

    Parameters
    ----------
    x : numpy.ndarray
        (B, N, M) float64 positions, B batch rows.
    R2 : numpy.ndarray
        (B,) squared search radius R^2 per run.
    start : numpy.ndarray
        (B*N + 1,) int64 slot offsets (prefix sum of the counts), or empty to count only.

    Returns
    -------
    count : numpy.ndarray
        (B, N) int64 others within R of each node.
    nbr : numpy.ndarray
        (L,) int64 flat row r N + l of each slot (empty when counting only).
    d2 : numpy.ndarray
        (L,) squared distances ||x_l - x_k||^2 (empty when counting only).
    """
    B, N, M = x.shape
    fill = start.size > 0
    L = start[-1] if fill else 0
    count = np.zeros((B, N), np.int64)
    nbr = np.empty(L, np.int64)
    d2o = np.empty(L)
    for t in prange(B * N):
        r = t // N
        k = t - r * N
        c = 0
        for l in range(N):
            if l != k:
                s = 0.0
                for m in range(M):
                    dx = x[r, l, m] - x[r, k, m]
                    s += dx * dx
                if s <= R2[r]:
                    if fill:
                        nbr[start[t] + c] = r * N + l
                        d2o[start[t] + c] = s
                    c += 1
        count[r, k] = c
    return count, nbr, d2o


@njit(**_OPTS)
def cell_grid(x, origin, side, pad, ext, strides):
    """Bin positions into cells: cell_m = floor((x_m - origin_m)/side) + pad, key = cell . strides,
    then a stable counting sort. Returns (order, start, xs, cells): order (N,) node ids by key,
    start (n_cells + 1,) first sorted position of each key, xs and cells in sorted order.

    Parameters
    ----------
    x : numpy.ndarray
        (N, M) positions of one run.
    origin : numpy.ndarray
        (M,) the grid's lower corner.
    side : float
        Cell side length.
    pad : int
        Empty padding cells on every side.
    ext : numpy.ndarray
        (M,) int64 cells per axis, padding included.
    strides : numpy.ndarray
        (M,) int64 key strides (row-major over ``ext``).

    Returns
    -------
    order : numpy.ndarray
        (N,) int64 node ids sorted by cell key.
    start : numpy.ndarray
        (n_cells + 1,) int64 first sorted position of each key.
    xs : numpy.ndarray
        (N, M) positions in sorted order.
    cells : numpy.ndarray
        (N, M) int64 cell coordinates in sorted order.
    """
    N, M = x.shape
    n_cells = 1
    for m in range(M):
        n_cells *= ext[m]
    cell = np.empty((N, M), np.int64)
    key = np.empty(N, np.int64)
    start = np.zeros(n_cells + 1, np.int64)
    for i in range(N):
        kk = 0
        for m in range(M):
            c = int(np.floor((x[i, m] - origin[m]) / side)) + pad
            cell[i, m] = c
            kk += c * strides[m]
        key[i] = kk
        start[kk + 1] += 1
    for c in range(n_cells):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(N, np.int64)
    xs = np.empty((N, M))
    cells = np.empty((N, M), np.int64)
    for i in range(N):
        p = fill[key[i]]
        fill[key[i]] += 1
        order[p] = i
        for m in range(M):
            xs[p, m] = x[i, m]
            cells[p, m] = cell[i, m]
    return order, start, xs, cells


@njit(parallel=True, **_OPTS)
def cells_query(xs, order, cell, start, strides, origin, side, K, R2, mode, hint, slot):
    """Cell-list search in one run.

    xs (N, M): positions sorted by cell key; order (N,): node id of each sorted position; cell
    (N, M): integer cell coordinates of each sorted position (the grid is padded by ``pad`` cells on
    every side); start (n_cells + 1,): first sorted position of each cell key
    key = sum_m cell_m strides_m; origin (M,) and side: cell_m = floor((x_m - origin_m)/side) + pad.
    Each node scans only the cells that meet its search ball: radius R, or, in mode 0 with a
    ``hint`` (N, Kh) of node ids, the largest hinted distance when K distinct hinted nodes lie
    within R (a bound on the K-th nearest, as in :func:`dense_nearest`).
    Results go into the slots slot[k]:slot[k+1] of node id k (L = slot[-1]).
    mode 0: the K nearest within R by (d2, index), K slots per node (+inf on unused slots);
    mode 1: all within R in index order; an empty ``slot`` only counts.
    Returns idx (L,) node ids, d2 (L,) and counts (N,) (mode 1).

    Parameters
    ----------
    xs : numpy.ndarray
        (N, M) positions sorted by cell key.
    order : numpy.ndarray
        (N,) int64 node id of each sorted position.
    cell : numpy.ndarray
        (N, M) int64 cell coordinates of each sorted position.
    start : numpy.ndarray
        (n_cells + 1,) int64 first sorted position of each cell key.
    strides : numpy.ndarray
        (M,) int64 key strides.
    origin : numpy.ndarray
        (M,) the grid's lower corner.
    side : float
        Cell side length.
    K : int
        Neighbours per node (mode 0).
    R2 : float
        Squared search radius R^2.
    mode : int
        0: K nearest; 1: all within R.
    hint : numpy.ndarray
        (N, Kh) int64 candidate node ids (mode 0; Kh may be 0).
    slot : numpy.ndarray
        (N + 1,) int64 slot offsets per node id, or empty to count only (mode 1).

    Returns
    -------
    idx : numpy.ndarray
        (L,) int64 neighbour node ids.
    d2 : numpy.ndarray
        (L,) squared distances (+inf on unused slots, mode 0).
    counts : numpy.ndarray
        (N,) int64 others within R of each node id (mode 1; zeros in mode 0).
    """
    N, M = xs.shape
    Kc = max(K, 1)
    Kh = hint.shape[1]
    pos = np.empty(N, np.int64)  # sorted position of each node id
    for p in range(N):
        pos[order[p]] = p
    fill = slot.size > 0
    L = slot[-1] if fill else 0
    cap = 0  # the largest row: the size of the sorting scratch (mode 1)
    if fill and mode == 1:
        for k in range(N):
            cap = max(cap, slot[k + 1] - slot[k])
    idx = np.empty(L, np.int64)
    d2o = np.empty(L)
    counts = np.zeros(N, np.int64)
    n_blocks = min(N, 256)
    for blk in prange(n_blocks):  # scratch per block of nodes, not per node
        best_d = np.empty(Kc)
        best_i = np.empty(Kc, np.int64)
        found = np.empty(cap, np.int64)
        lo = np.empty(3, np.int64)
        hi = np.zeros(3, np.int64)
        st = np.zeros(3, np.int64)
        for p in range(blk * N // n_blocks, (blk + 1) * N // n_blocks):
            k = order[p]
            x0 = xs[p, 0]
            x1 = xs[p, 1] if M > 1 else 0.0
            tau = R2
            if mode == 0 and Kh >= K:
                t = 0.0
                n_ok = 0
                for h in range(Kh):
                    q = pos[hint[k, h]]
                    if q != p:
                        s = 0.0
                        for m in range(M):
                            dx = xs[q, m] - xs[p, m]
                            s += dx * dx
                        if s <= R2:
                            n_ok += 1
                            t = max(t, s)
                if n_ok >= K:
                    tau = t
            reach = np.sqrt(tau) / side
            for m in range(3):  # the box of cells meeting the search ball (a third axis of size 1 in 2-D)
                if m < M:
                    frac = (xs[p, m] - origin[m]) / side
                    lo[m] = cell[p, m] + int(np.floor(frac - reach)) - int(np.floor(frac))
                    hi[m] = cell[p, m] + int(np.floor(frac + reach)) - int(np.floor(frac))
                    st[m] = strides[m]
                else:
                    lo[m] = 0
                    hi[m] = 0
                    st[m] = 0
            for j in range(Kc):
                best_d[j] = np.inf
                best_i[j] = k
            c = 0
            for c0 in range(lo[0], hi[0] + 1):
                for c1 in range(lo[1], hi[1] + 1):
                    for c2 in range(lo[2], hi[2] + 1):
                        key = c0 * st[0] + c1 * st[1] + c2 * st[2]
                        for q in range(start[key], start[key + 1]):
                            if q == p:
                                continue
                            if M == 2:  # unrolled: the same operations in the same order (0 + a == a)
                                dx = xs[q, 0] - x0
                                dy = xs[q, 1] - x1
                                s = dx * dx + dy * dy
                            else:
                                s = 0.0
                                for m in range(M):
                                    dx = xs[q, m] - xs[p, m]
                                    s += dx * dx
                            if s <= tau:
                                l = order[q]
                                if mode == 0:
                                    if s < best_d[K - 1] or (s == best_d[K - 1] and l < best_i[K - 1]):
                                        _insert(best_d, best_i, s, l, K)
                                else:
                                    if fill:
                                        found[c] = l
                                    c += 1
            if mode == 0:
                for j in range(K):
                    idx[slot[k] + j] = best_i[j]
                    d2o[slot[k] + j] = best_d[j]
            else:
                counts[k] = c
                if fill:
                    # index order (canonical): sort the ids found in cache-resident scratch (each
                    # cell's ids arrive ascending), then write them and their d2 once; d2 is
                    # recomputed in the same operation order, so it is the same number
                    for a in range(1, c):
                        vi = found[a]
                        b = a - 1
                        while b >= 0 and found[b] > vi:
                            found[b + 1] = found[b]
                            b -= 1
                        found[b + 1] = vi
                    o = slot[k]
                    for a in range(c):
                        l = found[a]
                        q = pos[l]
                        s = 0.0
                        for m in range(M):
                            dx = xs[q, m] - xs[p, m]
                            s += dx * dx
                        idx[o + a] = l
                        d2o[o + a] = s
    return idx, d2o, counts
