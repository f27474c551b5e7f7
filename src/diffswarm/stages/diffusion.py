"""Adapt and combine, the two halves of diffusion (model.md 1.2, 1.3, 3.3; section 2.2 steps 6-7),
and the orders that compose them:

- ``atc``: psi_k = w_k + mu_k sum_{l in N_k} c_lk u_l^T (d_l - u_l w_k), then w_k = sum_l a_lk psi_l;
- ``cta``: phi_k = sum_l a_lk w_l, then w_k = phi_k + mu_k sum_l c_lk u_l^T (d_l - u_l phi_k);
- ``centralized``: w <- w + mu-bar (1/N) sum_l u_l^T (d_l - u_l w) at a fusion centre, every node
  holding the result (A = I, C = 11^T/N).

The centre-of-gravity velocity v^g diffuses the same way with identity regressor, data v_{l,i}
and step delta (model.md 1.3). Weights come as (self, neighbours) pairs: ``c_self`` (B, N) is
c_kk and ``c_nbr`` (L,) is c_lk on the table's slots. The sums over neighbours run in the
compiled kernels below, in slot order and skipping unused slots, so a row's numbers do not depend
on which rows share its batch.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..core.batch import take_rows
from ..core.vec import rows
from .weights import no_neighbour_weights

ORDERS = ("atc", "cta", "centralized")


def adapt_lms(w, u, d, table, c_self, c_nbr, mu):
    """psi_k = w_k + mu_k sum_{l in N_k} c_lk u_l^T (d_l - u_l w_k)      (seed eq. (eqwup)).

    w (B, N, M) estimates w_{k,i-1}; u (B, N, M) row regressors; d (B, N); mu (B, N).
    """
    B, N, M = w.shape
    out = adapt_lms_rows(rows(w), rows(u), rows(d), *table.csr(), rows(c_self), _slots(c_nbr), rows(mu))
    return out.reshape(B, N, M)


def adapt_identity(w, q, table, c_self, c_nbr, mu):
    """psi_k = w_k + mu_k sum_{l in N_k} c_lk (q_l - w_k)    (identity regressor: q-form, and v^g).

    For the centre-of-gravity velocity, w = v^g_{k,i-1}, q = v_{l,i} and mu = delta (model.md 1.3).
    """
    B, N, M = w.shape
    if np.shape(mu) != (B, N):  # a step per row (B, 1), or one for all
        full = np.empty((B, N))
        full[...] = mu
        mu = full
    out = adapt_identity_rows(rows(w), rows(q), *table.csr(), rows(c_self), _slots(c_nbr), rows(mu))
    return out.reshape(B, N, M)


def combine(psi, table, a_self, a_nbr, sent=None):
    """w_k = a_kk psi_k + sum_{l in N_k} a_lk psi'_l  (A left-stochastic: column k is node k's weights);
    psi'_l is what node l shares (``sent``: forged on adversaries; None: psi itself)."""
    B, N, M = psi.shape
    own = rows(psi)
    return combine_rows(own, own if sent is None else rows(sent), *table.csr(), rows(a_self), _slots(a_nbr)).reshape(B, N, M)


def combine_both(psi, psi_v, table, a_self, a_nbr, sent=None):
    """:func:`combine` of w's psi (shared as ``sent``) and of v^g's with the same weights, in one
    pass over the table (the same numbers as two calls)."""
    B, N, M = psi.shape
    own = rows(psi)
    w, vg = combine2_rows(own, own if sent is None else rows(sent), rows(psi_v), *table.csr(), rows(a_self), _slots(a_nbr))
    return w.reshape(B, N, M), vg.reshape(B, N, M)


def _slots(values):
    """Per-slot weights for a kernel; C = I's zero view becomes an empty array (the kernels then
    skip the neighbour sums, whose terms would all be zero)."""
    if no_neighbour_weights(values):
        return np.zeros(0)
    return np.ascontiguousarray(values, dtype=np.float64)


#: how a combine step merges the neighbourhood: with A's weights, or robustly (unweighted)
COMBINERS = ("weights", "median", "trimmed_mean")


def robust_combine(psi, table, combiner, trim, sent=None):
    """Coordinate-wise over {psi_k} ∪ {psi'_l : l in N_k} (n = |N_k| values per coordinate):

    median: the middle value (the mean of the two middle ones for even n);
    trimmed_mean: the mean after dropping the floor(trim n) smallest and largest values.

    Unweighted; cost O(M n log n) per node (a sort per coordinate) against O(M n) for weights."""
    B, N, M = psi.shape
    own = rows(psi)
    t = 0.5 if combiner == "median" else float(trim)
    return robust_rows(own, own if sent is None else rows(sent), *table.csr(), t, combiner == "median").reshape(B, N, M)


def _centre(w):
    """The fusion centre's estimate (B, 1, M). The centre sends it to every node, a failed one too
    (which ignores it until it recovers), so node 0's copy always holds it."""
    return w[:, :1]


def centralized(w, obs, form, mu, alive=None):
    """w <- w_c + mu-bar (1/N) sum_l u_l^T (d_l - u_l w_c) for every node (w_c: the centre's
    estimate); with ``alive`` (B, N) the centre hears, and averages over, the live nodes only."""
    B, N, M = w.shape
    wc = _centre(w)
    if alive is None:
        mu_bar = mu.mean(axis=1)[:, None, None]
        return np.broadcast_to(wc + mu_bar * form.mean_gradient(obs, wc), (B, N, M)).copy()
    live = np.maximum(alive.sum(axis=1), 1)[:, None, None]
    mu_bar = (mu * alive).sum(axis=1)[:, None, None] / live
    grad = form.mean_gradient(obs, wc, alive)
    return np.broadcast_to(wc + mu_bar * grad, (B, N, M)).copy()


def centralized_identity(w, q, delta, alive=None):
    """v^g <- v^g_c + delta (1/N) sum_l (v_l - v^g_c) for every node (delta per row; live nodes only)."""
    B, N, M = w.shape
    wc = _centre(w)
    delta = np.reshape(delta, (-1, 1, 1)) if np.ndim(delta) else delta
    if alive is None:
        step = (q - wc).mean(axis=1, keepdims=True)
    else:
        step = ((q - wc) * alive[..., None]).sum(axis=1, keepdims=True) / np.maximum(alive.sum(axis=1), 1)[:, None, None]
    return np.broadcast_to(wc + delta * step, (B, N, M)).copy()


# ----------------------------------------------------------------------------------------------
# compiled sums over neighbourhoods (flat rows b = r N + k; the slots of row b are
# start[b]:start[b+1], nbr holds flat row indices)


@njit(parallel=True, cache=True, nogil=True)
def combine_rows(psi, sent, start, nbr, valid, a_self, a_nbr):
    """w_b = a_self[b] psi_b + sum_s a_nbr[s] sent[nbr[s]]   (psi (B, M)) — the combine step.

    Every sum here starts with node b's own term, then its neighbours in slot order."""
    B, M = psi.shape
    out = np.empty((B, M))
    skip = a_nbr.size == 0  # A = I: no neighbour terms
    for b in prange(B):
        for m in range(M):
            acc = a_self[b] * psi[b, m]
            for s in range(start[b], start[b] if skip else start[b + 1]):
                if valid[s]:
                    acc += a_nbr[s] * sent[nbr[s], m]
            out[b, m] = acc
    return out


@njit(parallel=True, cache=True, nogil=True)
def combine2_rows(psi, sent, psi_v, start, nbr, valid, a_self, a_nbr):
    """:func:`combine_rows` of (psi, sent) and of (psi_v, psi_v) at once: one pass over the slots."""
    B, M = psi.shape
    out = np.empty((B, M))
    out_v = np.empty((B, M))
    skip = a_nbr.size == 0  # A = I: no neighbour terms
    for b in prange(B):
        for m in range(M):
            acc = a_self[b] * psi[b, m]
            acc_v = a_self[b] * psi_v[b, m]
            for s in range(start[b], start[b] if skip else start[b + 1]):
                if valid[s]:
                    l = nbr[s]
                    acc += a_nbr[s] * sent[l, m]
                    acc_v += a_nbr[s] * psi_v[l, m]
            out[b, m] = acc
            out_v[b, m] = acc_v
    return out, out_v


@njit(parallel=True, cache=True, nogil=True)
def robust_rows(psi, sent, start, nbr, valid, trim, median):
    """Coordinate-wise median or trimmed mean of {psi_b} ∪ {sent[nbr[s]] : valid} per flat row b."""
    B, M = psi.shape
    out = np.empty((B, M))
    for b in prange(B):
        buf = np.empty(start[b + 1] - start[b] + 1)
        for m in range(M):
            n = 1
            buf[0] = psi[b, m]
            for s in range(start[b], start[b + 1]):
                if valid[s]:
                    buf[n] = sent[nbr[s], m]
                    n += 1
            vals = np.sort(buf[:n])
            if median:
                h = n // 2
                out[b, m] = vals[h] if n % 2 == 1 else 0.5 * (vals[h - 1] + vals[h])
            else:
                cut = int(np.floor(trim * n))
                if 2 * cut >= n:
                    cut = (n - 1) // 2
                acc = 0.0
                for q in range(cut, n - cut):
                    acc += vals[q]
                out[b, m] = acc / (n - 2 * cut)
    return out


@njit(parallel=True, cache=True, nogil=True)
def adapt_identity_rows(w, q, start, nbr, valid, c_self, c_nbr, mu):
    """psi_b = w_b + mu_b [c_self[b] (q_b - w_b) + sum_s c_nbr[s] (q[nbr[s]] - w_b)]."""
    B, M = q.shape
    out = np.empty((B, M))
    skip = c_nbr.size == 0  # C = I: no neighbour terms
    for b in prange(B):
        for m in range(M):
            acc = c_self[b] * (q[b, m] - w[b, m])
            for s in range(start[b], start[b] if skip else start[b + 1]):
                if valid[s]:
                    acc += c_nbr[s] * (q[nbr[s], m] - w[b, m])
            out[b, m] = w[b, m] + mu[b] * acc
    return out


@njit(parallel=True, cache=True, nogil=True)
def adapt_lms_rows(w, u, d, start, nbr, valid, c_self, c_nbr, mu):
    """psi_b = w_b + mu_b sum_{l in {b} + N_b} c_lb u_l^T (d_l - u_l w_b)   — the LMS adapt step."""
    B, M = w.shape
    out = np.empty((B, M))
    skip = c_nbr.size == 0  # C = I: no neighbour terms
    for b in prange(B):
        e = d[b]
        for m in range(M):
            e -= u[b, m] * w[b, m]
        for m in range(M):
            out[b, m] = c_self[b] * e * u[b, m]  # out accumulates the gradient, own term first
        for s in range(start[b], start[b] if skip else start[b + 1]):
            if valid[s]:
                l = nbr[s]
                e = d[l]
                for m in range(M):
                    e -= u[l, m] * w[b, m]
                for m in range(M):
                    out[b, m] += c_nbr[s] * e * u[l, m]
        for m in range(M):
            out[b, m] = w[b, m] + mu[b] * out[b, m]
    return out


# ----------------------------------------------------------------------------------------------
# the stage


def diffuse(w, vg, v, obs, table, a, c, mu, memory, faults, *, form, delta, nu, groups, trim=0.2):
    """Steps 6-7: adapt and combine w (and v^g on mobile networks) in each row group's way.

    ``groups``: [((order, combiner), rows)] with order 'atc', 'cta' or 'centralized' and combiner
    'weights' (A), 'adaptive' (A learned from psi: adaptive relative variance, ATC only, its pair
    memory in ``memory``), 'median' or 'trimmed_mean' (:func:`robust_combine`, for w; v^g always
    combines with A). Adversaries (``faults.forge``) share forged psi (w in CTA); their own
    update and their v^g stay honest. Returns the new w, v^g and memory.
    """
    if len(groups) == 1:
        how, rows = groups[0]
        out = _diffuse(how, w, vg, v, obs, table, a, c, mu, memory, faults.alive, faults.forge, form, delta, nu, trim)
    else:
        out = _diffuse_groups(w, vg, v, obs, table, a, c, mu, memory, faults, form, delta, nu, groups, trim)
    if faults.alive is not None:  # a failed node neither senses nor hears: its estimates stay
        keep = faults.alive.copy()
        for (order, _), rows in groups:
            if order == "centralized":  # ... except the centre's copy (see _centre)
                keep[rows] = True
        keep = keep[..., None]
        out["w"] = np.where(keep, out["w"], w)
        if vg is not None:
            out["vg"] = np.where(keep, out["vg"], vg)
    return out


def _diffuse_groups(w, vg, v, obs, table, a, c, mu, memory, faults, form, delta, nu, groups, trim):
    out = {"w": np.empty_like(w), "vg": None if vg is None else np.empty_like(vg),
           "memory": None if memory is None else memory.copy()}
    for how, sel in groups:
        pick = lambda x: take_rows(x, sel)  # noqa: E731
        forge = None if faults.forge is None else (lambda values, sel=sel: _forge_rows(faults.forge, values, sel, w.shape))
        slots = table.slots(sel)
        part = _diffuse(how, w[sel], pick(vg), pick(v), obs.select(sel), table.select(sel),
                        None if a is None else (a[0][sel], a[1][slots]), (c[0][sel], c[1][slots]), mu[sel],
                        pick(memory), pick(faults.alive), forge, form, pick(delta), pick(nu), trim)
        out["w"][sel] = part["w"]
        if vg is not None:
            out["vg"][sel] = part["vg"]
        if memory is not None and part["memory"] is not None:
            out["memory"][sel] = part["memory"]
    return out


def _forge_rows(forge, values, sel, shape):
    """Forge the values of some rows: the attack model forges whole batches (B, N, M)."""
    full = np.zeros(shape)
    full[sel] = values
    return forge(full)[sel]


def _diffuse(how, w, vg, v, obs, table, a, c, mu, memory, alive, forge, form, delta, nu, trim):
    order, combiner = how
    mobile = vg is not None
    if order == "centralized":  # nodes send data, not estimates: forged estimates do not reach the centre
        return {"w": centralized(w, obs, form, mu, alive), "vg": centralized_identity(vg, v, delta, alive) if mobile else None,
                "memory": memory}

    def merge(values, weights):
        sent = None if forge is None else forge(values)
        if combiner in ("median", "trimmed_mean"):
            return robust_combine(values, table, combiner, trim, sent)
        return combine(values, table, *weights, sent=sent)

    if order == "cta":
        w_new = form.adapt(merge(w, a), obs, table, *c, mu)
        vg_new = adapt_identity(combine(vg, table, *a), v, table, *c, delta) if mobile else None
        return {"w": w_new, "vg": vg_new, "memory": memory}
    psi = form.adapt(w, obs, table, *c, mu)
    if combiner == "adaptive":
        from .weights import adaptive_relative_variance

        shared = psi if forge is None else forge(psi)
        a_self, a_nbr, learned = adaptive_relative_variance(table, psi, w, memory, nu, shared)
        # a failed node senses nothing, so it learns nothing: its own row of the pair memory stays
        memory = learned if alive is None else np.where(alive[:, :, None], learned, memory)
        a = (a_self, a_nbr)
    if mobile and combiner not in ("median", "trimmed_mean"):  # w and v^g with the same A: one pass
        psi_v = adapt_identity(vg, v, table, *c, delta)
        w_new, vg_new = combine_both(psi, psi_v, table, *a, sent=None if forge is None else forge(psi))
        return {"w": w_new, "vg": vg_new, "memory": memory}
    w_new = merge(psi, a)
    vg_new = combine(adapt_identity(vg, v, table, *c, delta), table, *a) if mobile else None
    return {"w": w_new, "vg": vg_new, "memory": memory}
