"""Compiled inner loops (numba), one per sum over a neighbourhood.

Every kernel works on flattened rows b = r*N + k (run r, node k) and neighbour tables whose
entries ``idx[b, j]`` are flat row indices too, so the run axis needs no special handling. Each row
is computed by one thread and in slot order j = 0, 1, ...; unused slots are skipped. A row's result
is therefore the same bit for bit whatever else is in the batch (and however many threads run).
No fastmath: sums keep IEEE order, so the naive reference agrees to round-off.

Neighbour order in a table is canonical: nearest rule by (squared distance, index), radius rule by
index. All backends (dense, cells, kdtree) build the same tables.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

_OPTS = dict(cache=True, nogil=True)


# ----------------------------------------------------------------------------------------------
# sums over neighbourhoods


@njit(parallel=True, **_OPTS)
def combine_rows(psi, idx, valid, a_self, a_nbr):
    """w_b = a_self[b] psi_b + sum_j a_nbr[b, j] psi[idx[b, j]]   (psi (B, M)) — the combine step.

    Every sum here starts with node b's own term, then its neighbours in slot order."""
    B, K = idx.shape
    M = psi.shape[1]
    out = np.empty((B, M))
    for b in prange(B):
        for m in range(M):
            acc = a_self[b] * psi[b, m]
            for j in range(K):
                if valid[b, j]:
                    acc += a_nbr[b, j] * psi[idx[b, j], m]
            out[b, m] = acc
    return out


@njit(parallel=True, **_OPTS)
def adapt_identity_rows(w, q, idx, valid, c_self, c_nbr, mu):
    """psi_b = w_b + mu_b [c_self[b] (q_b - w_b) + sum_j c_nbr[b, j] (q[idx[b, j]] - w_b)]."""
    B, K = idx.shape
    M = q.shape[1]
    out = np.empty((B, M))
    for b in prange(B):
        for m in range(M):
            acc = c_self[b] * (q[b, m] - w[b, m])
            for j in range(K):
                if valid[b, j]:
                    acc += c_nbr[b, j] * (q[idx[b, j], m] - w[b, m])
            out[b, m] = w[b, m] + mu[b] * acc
    return out


@njit(parallel=True, **_OPTS)
def adapt_lms_rows(w, u, d, idx, valid, c_self, c_nbr, mu):
    """psi_b = w_b + mu_b sum_{l in {b} + N_b} c_lb u_l^T (d_l - u_l w_b)   — the LMS adapt step."""
    B, K = idx.shape
    M = w.shape[1]
    out = np.empty((B, M))
    for b in prange(B):
        e = d[b]
        for m in range(M):
            e -= u[b, m] * w[b, m]
        for m in range(M):
            out[b, m] = c_self[b] * e * u[b, m]  # out accumulates the gradient, own term first
        for j in range(K):
            if valid[b, j]:
                l = idx[b, j]
                e = d[l]
                for m in range(M):
                    e -= u[l, m] * w[b, m]
                for m in range(M):
                    out[b, m] += c_nbr[b, j] * e * u[l, m]
        for m in range(M):
            out[b, m] = w[b, m] + mu[b] * out[b, m]
    return out


@njit(parallel=True, **_OPTS)
def motion_rows(w, x, vg, idx, valid, dist, sig2, xi1, xi2, xi3, xi_g, r, saturate, s_h, normalize, dt):
    """The motion law for every row b (model.md 1.4, 2.2 step 8):

    v_b = xi1 h(w_b - x_b) + xi2 v^g_b + xi3 delta_b [+ xi_g g_b/||g_b||],   x_b <- x_b + dt v_b
    h(y) = y/||y|| (unit) or y if ||y|| <= s_h else s_h y/||y|| (saturated); h(0) = 0
    delta_b = sum_l (||x_l - x_b|| - r)(x_l - x_b)/||x_l - x_b||  (optionally / |G_b|)
    g_b = -sum_l (sig2_l - sig2_b)(x_l - x_b)/||x_l - x_b||;  coincident neighbours are skipped.
    ``dist`` (B, K) holds ||x_l - x_b|| from the neighbour search. Returns (v_new, x_new)."""
    B, K = idx.shape
    M = x.shape[1]
    v = np.empty((B, M))
    xn = np.empty((B, M))
    for b in prange(B):
        ny = 0.0
        for m in range(M):
            y = w[b, m] - x[b, m]
            ny += y * y
        ny = np.sqrt(ny)
        if ny == 0.0:
            ph = 0.0
        elif saturate and ny <= s_h:
            ph = 1.0
        elif saturate:
            ph = s_h / ny
        else:
            ph = 1.0 / ny
        cnt = 0
        gn = 0.0
        for m in range(M):
            v[b, m] = 0.0
            xn[b, m] = 0.0  # holds g until the end
        for j in range(K):
            if valid[b, j]:
                cnt += 1
                l = idx[b, j]
                dl = dist[b, j]
                if dl > 0:
                    for m in range(M):
                        v[b, m] += (dl - r) * (x[l, m] - x[b, m]) / dl
                        if xi_g > 0:
                            xn[b, m] += -(sig2[l] - sig2[b]) * (x[l, m] - x[b, m]) / dl
        scale = xi3 / max(cnt, 1) if normalize else xi3
        for m in range(M):
            gn += xn[b, m] * xn[b, m]
        gn = np.sqrt(gn)
        for m in range(M):
            vm = xi1 * ((w[b, m] - x[b, m]) * ph) + xi2 * vg[b, m] + scale * v[b, m]
            if xi_g > 0 and gn > 0:
                vm += xi_g * (xn[b, m] / gn)
            v[b, m] = vm
            xn[b, m] = x[b, m] + dt * vm
    return v, xn


@njit(parallel=True, **_OPTS)
def range_observe(x, w_o, z, sqrt_kappa, sigma_theta, eps):
    """The seed's measurement for every row b (model.md 1.1, E9, 2.2 step 1):

    rho = ||w° - x||, u = (w° - x)^T/rho [angle noise sigma_theta z_1 (, z_2) on azimuth (, elevation)],
    d^n = rho + sqrt(kappa) rho z_0, d = d^n + u x. Nodes closer than eps to w° get u = 0, d = 0.
    Returns u (B, M), d, dn, rho (B,)."""
    B, M = x.shape
    u = np.empty((B, M))
    d = np.empty(B)
    dn = np.empty(B)
    rho = np.empty(B)
    for b in prange(B):
        s = 0.0
        for m in range(M):
            rm = w_o[m] - x[b, m]
            s += rm * rm
        rr = np.sqrt(s)
        rho[b] = rr
        dn[b] = rr + sqrt_kappa * rr * z[b, 0]
        if rr < eps:
            for m in range(M):
                u[b, m] = 0.0
            d[b] = 0.0
            continue
        for m in range(M):
            u[b, m] = (w_o[m] - x[b, m]) / rr
        if sigma_theta > 0:
            th = np.arctan2(u[b, 1], u[b, 0]) + sigma_theta * z[b, 1]
            if M == 2:
                u[b, 0] = np.cos(th)
                u[b, 1] = np.sin(th)
            else:
                ph = np.arcsin(min(1.0, max(-1.0, u[b, 2]))) + sigma_theta * z[b, 2]
                u[b, 0] = np.cos(th) * np.cos(ph)
                u[b, 1] = np.sin(th) * np.cos(ph)
                u[b, 2] = np.sin(ph)
        acc = dn[b]
        for m in range(M):
            acc += u[b, m] * x[b, m]
        d[b] = acc
    return u, d, dn, rho


@njit(parallel=True, **_OPTS)
def row_metrics(w, w_o, x, v, vg, mu, n_comb, dist):
    """Per-row (run) metrics, one pass: columns
    0 msd = (1/N) sum_k ||w° - w_k||^2     1 mean mu_k        2 mean (|N_k| - 1)   3 sum (|N_k| - 1)
    4 ||x-bar - w°||                       5 ||v-bar||        6 mean ||v_k||       7 min dist (+inf: none)
    8 (1/N) sum_k ||v-bar - v^g_k||^2      9 (1/N) sum_k ||v-bar - v_k||^2
    Arrays (R, N, M) / (R, N) / dist (R, N*K)."""
    R, N, M = x.shape
    out = np.empty((R, 10))
    for r in prange(R):
        vbar = np.zeros(M)
        xbar = np.zeros(M)
        msd = 0.0
        smu = 0.0
        links = 0.0
        speed = 0.0
        for k in range(N):
            s = 0.0
            sp = 0.0
            for m in range(M):
                e = w_o[m] - w[r, k, m]
                s += e * e
                sp += v[r, k, m] * v[r, k, m]
                vbar[m] += v[r, k, m]
                xbar[m] += x[r, k, m]
            msd += s
            speed += np.sqrt(sp)
            smu += mu[r, k]
            links += n_comb[r, k]
        cd = 0.0
        cs = 0.0
        for m in range(M):
            vbar[m] /= N
            c = xbar[m] / N - w_o[m]
            cd += c * c
            cs += vbar[m] * vbar[m]
        vm = 0.0
        dg = 0.0
        for k in range(N):
            for m in range(M):
                a = vbar[m] - vg[r, k, m]
                vm += a * a
                b = vbar[m] - v[r, k, m]
                dg += b * b
        mind = np.inf
        for j in range(dist.shape[1]):
            mind = min(mind, dist[r, j])
        out[r, 0] = msd / N
        out[r, 1] = smu / N
        out[r, 2] = links / N
        out[r, 3] = links
        out[r, 4] = np.sqrt(cd)
        out[r, 5] = np.sqrt(cs)
        out[r, 6] = speed / N
        out[r, 7] = mind
        out[r, 8] = vm / N
        out[r, 9] = dg / N
    return out


# ----------------------------------------------------------------------------------------------
# neighbour search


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
    """For each run and node, the K nearest others with squared distance <= R2 (O(N^2) per run).

    x (R, N, M) -> idx (R, N, K) node indices, d2 (R, N, K) (+inf on unused slots).
    ``hint`` (R, N, Kh), e.g. last iteration's neighbours (Kh may be 0), only prunes: when K
    distinct hinted nodes lie within R, the largest of their d2 bounds the K-th smallest, and only
    candidates under that bound are ranked. The result is the same for any hint, since
    (d2, index) orders the candidates uniquely.
    """
    R, N, M = x.shape
    Kh = hint.shape[2]
    idx = np.empty((R, N, K), np.int64)
    d2o = np.empty((R, N, K))
    for r in prange(R):  # scratch per run: heap allocation per node would dominate
        D = np.empty((N, N))  # squared distances, each pair computed once
        best_d = np.empty(K)
        best_i = np.empty(K, np.int64)
        for k in range(N):
            D[k, k] = np.inf
            for l in range(k + 1, N):
                s = 0.0
                for m in range(M):
                    dx = x[r, l, m] - x[r, k, m]
                    s += dx * dx
                D[k, l] = s
                D[l, k] = s
        for k in range(N):
            tau = R2
            if Kh >= K:
                t = 0.0
                n_ok = 0
                for h in range(Kh):
                    l = hint[r, k, h]
                    if l != k and D[k, l] <= R2:
                        n_ok += 1
                        t = max(t, D[k, l])
                if n_ok >= K:
                    tau = t
            for j in range(K):
                best_d[j] = np.inf
                best_i[j] = k
            for l in range(N):
                s = D[k, l]
                if s <= tau and (s < best_d[K - 1] or (s == best_d[K - 1] and l < best_i[K - 1])):
                    _insert(best_d, best_i, s, l, K)
            for j in range(K):
                idx[r, k, j] = best_i[j]
                d2o[r, k, j] = best_d[j]
    return idx, d2o


@njit(parallel=True, **_OPTS)
def dense_radius(x, R2, K):
    """All others within sqrt(R2), in index order: idx (R, N, K), d2 (R, N, K) (+inf on unused
    slots) and the count found per node (R, N). K is the capacity; K = 0 only counts."""
    R, N, M = x.shape
    idx = np.empty((R, N, K), np.int64)
    d2o = np.full((R, N, K), np.inf)
    count = np.zeros((R, N), np.int64)
    for t in prange(R * N):
        r = t // N
        k = t - r * N
        c = 0
        for l in range(N):
            if l != k:
                s = 0.0
                for m in range(M):
                    dx = x[r, l, m] - x[r, k, m]
                    s += dx * dx
                if s <= R2:
                    if c < K:
                        idx[r, k, c] = l
                        d2o[r, k, c] = s
                    c += 1
        count[r, k] = c
        for j in range(min(c, K), K):
            idx[r, k, j] = k
    return idx, d2o, count


@njit(**_OPTS)
def cell_grid(x, origin, side, pad, ext, strides):
    """Bin positions into cells: cell_m = floor((x_m - origin_m)/side) + pad, key = cell . strides,
    then a stable counting sort. Returns (order, start, xs, cells): order (N,) node ids by key,
    start (n_cells + 1,) first sorted position of each key, xs and cells in sorted order."""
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
def cells_query(xs, order, cell, start, strides, origin, side, K, R2, mode, hint):
    """Cell-list search in one run.

    xs (N, M): positions sorted by cell key; order (N,): node id of each sorted position; cell
    (N, M): integer cell coordinates of each sorted position (the grid is padded by ``pad`` cells on
    every side); start (n_cells + 1,): first sorted position of each cell key
    key = sum_m cell_m strides_m; origin (M,) and side: cell_m = floor((x_m - origin_m)/side) + pad.
    Each node scans only the cells that meet its search ball: radius R, or, in mode 0 with a
    ``hint`` (N, Kh) of node ids, the largest hinted distance when K distinct hinted nodes lie
    within R (a bound on the K-th nearest, as in :func:`dense_nearest`).
    mode 0: the K nearest within R by (d2, index); mode 1: all within R in index order (K is the
    capacity; K = 0 only counts). Returns idx (N, K), d2 (N, K) by node id, and counts (N,).
    """
    N, M = xs.shape
    Kc = max(K, 1)
    Kh = hint.shape[1]
    pos = np.empty(N, np.int64)  # sorted position of each node id
    for p in range(N):
        pos[order[p]] = p
    idx = np.empty((N, Kc), np.int64)
    d2o = np.full((N, Kc), np.inf)
    counts = np.zeros(N, np.int64)
    n_blocks = min(N, 256)
    for blk in prange(n_blocks):  # scratch per block of nodes, not per node
        best_d = np.empty(Kc)
        best_i = np.empty(Kc, np.int64)
        lo = np.empty(3, np.int64)
        hi = np.zeros(3, np.int64)
        st = np.zeros(3, np.int64)
        for p in range(blk * N // n_blocks, (blk + 1) * N // n_blocks):
            k = order[p]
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
                                    if c < K:
                                        idx[k, c] = l
                                        d2o[k, c] = s
                                    c += 1
            if mode == 0:
                for j in range(K):
                    idx[k, j] = best_i[j]
                    d2o[k, j] = best_d[j]
            else:
                counts[k] = c
                n = min(c, K)
                for a in range(1, n):  # index order (canonical): insertion sort on the few found
                    vi = idx[k, a]
                    vd = d2o[k, a]
                    b = a - 1
                    while b >= 0 and idx[k, b] > vi:
                        idx[k, b + 1] = idx[k, b]
                        d2o[k, b + 1] = d2o[k, b]
                        b -= 1
                    idx[k, b + 1] = vi
                    d2o[k, b + 1] = vd
                for j in range(n, K):
                    idx[k, j] = k
    return idx[:, :K], d2o[:, :K], counts
