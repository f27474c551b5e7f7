"""Adapt and combine, the two halves of diffusion (model.md 1.2, 1.3, 3.3; section 2.2 steps 6-7),
and the stage that runs each algorithm's update order (:mod:`~diffswarm.stages.orders`) on its rows:

- adapt: psi_k = w_k + mu_k sum_{l in N_k} c_lk g_l u_l^T (d_l - u_l w_k) (g_l: the step rule's
  data gains, 1 unless it gives them);
- combine: w_k = sum_{l in N_k} a_lk psi_l (A left-stochastic), or a robust / learned combiner;
- the fusion centre: w <- w_c + mu-bar (1/N) sum_l g_l u_l^T (d_l - u_l w_c) at every node.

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
from ..core.stage import writes
from ..core.vec import rows
from . import channel as _channel
from . import draws as _draws
from .neighbors import row_receptions
from .orders import ORDERS, Estimates
from .weights import no_neighbour_weights


def adapt_lms(w, u, d, table, c_self, c_nbr, mu):
    """psi_k = w_k + mu_k sum_{l in N_k} c_lk u_l^T (d_l - u_l w_k)      (seed eq. (eqwup)).

    w (B, N, M) estimates w_{k,i-1}; u (B, N, M) row regressors; d (B, N); mu (B, N).

    Parameters
    ----------
    w : numpy.ndarray
        (B, N, M) estimates w_{k,i-1}.
    u : numpy.ndarray
        (B, N, M) row regressors u_{k,i}.
    d : numpy.ndarray
        (B, N) data d_k(i).
    table : Table
        The neighbourhoods ``N_k\\{k}``.
    c_self : numpy.ndarray
        (B, N) c_kk (times the gains g_k when the step rule gives them).
    c_nbr : numpy.ndarray
        (L,) c_lk on the slots (the zero view of C = I skips the neighbour sums).
    mu : numpy.ndarray
        (B, N) step sizes mu_k.

    Returns
    -------
    numpy.ndarray
        (B, N, M) psi_k.
    """
    B, N, M = w.shape
    out = adapt_lms_rows(rows(w), rows(u), rows(d), *table.csr(), rows(c_self), _slots(c_nbr), rows(mu))
    return out.reshape(B, N, M)


def adapt_identity(w, q, table, c_self, c_nbr, mu):
    """psi_k = w_k + mu_k sum_{l in N_k} c_lk (q_l - w_k)    (identity regressor: q-form, and v^g).

    For the centre-of-gravity velocity, w = v^g_{k,i-1}, q = v_{l,i} and mu = delta (model.md 1.3).

    Parameters
    ----------
    w : numpy.ndarray
        (B, N, M) estimates w_{k,i-1} (or v^g_{k,i-1}).
    q : numpy.ndarray
        (B, N, M) data q_{k,i} (or velocities v_{k,i}).
    table : Table
        The neighbourhoods ``N_k\\{k}``.
    c_self : numpy.ndarray
        (B, N) c_kk.
    c_nbr : numpy.ndarray
        (L,) c_lk on the slots.
    mu : float or numpy.ndarray
        Step sizes: (B, N), (B, 1) or one value.

    Returns
    -------
    numpy.ndarray
        (B, N, M) psi_k.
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
    psi'_l is what node l shares (``sent``: forged on adversaries; None: psi itself).

    Parameters
    ----------
    psi : numpy.ndarray
        (B, N, M) intermediate estimates psi_k.
    table : Table
        The neighbourhoods ``N_k\\{k}``.
    a_self : numpy.ndarray
        (B, N) a_kk.
    a_nbr : numpy.ndarray
        (L,) a_lk on the slots.
    sent : numpy.ndarray, optional
        (B, N, M) what the nodes share; None: ``psi``.

    Returns
    -------
    numpy.ndarray
        (B, N, M) w_k.
    """
    B, N, M = psi.shape
    own = rows(psi)
    return combine_rows(own, own if sent is None else rows(sent), *table.csr(), rows(a_self), _slots(a_nbr)).reshape(B, N, M)


def combine_both(psi, psi_v, table, a_self, a_nbr, sent=None):
    """:func:`combine` of w's psi (shared as ``sent``) and of v^g's with the same weights, in one
    pass over the table (the same numbers as two calls).

    w_k = a_kk psi_k + sum_l a_lk psi'_l,   v^g_k = a_kk psi^v_k + sum_l a_lk psi^v_l

    Parameters
    ----------
    psi : numpy.ndarray
        (B, N, M) w's intermediate estimates psi_k.
    psi_v : numpy.ndarray
        (B, N, M) v^g's intermediate estimates.
    table : Table
        The neighbourhoods ``N_k\\{k}``.
    a_self : numpy.ndarray
        (B, N) a_kk.
    a_nbr : numpy.ndarray
        (L,) a_lk on the slots.
    sent : numpy.ndarray, optional
        (B, N, M) what the nodes share of w's psi; None: ``psi``.

    Returns
    -------
    w : numpy.ndarray
        (B, N, M) combined w_k.
    vg : numpy.ndarray
        (B, N, M) combined v^g_k.
    """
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
    """Coordinate-wise over {psi_k} ∪ {psi'_l : l in N_k} (``n = |N_k|`` values per coordinate):

    median: the middle value (the mean of the two middle ones for even n);
    trimmed_mean: the mean after dropping the floor(trim n) smallest and largest values.

    Unweighted; cost O(M n log n) per node (a sort per coordinate) against O(M n) for weights.

    Parameters
    ----------
    psi : numpy.ndarray
        (B, N, M) intermediate estimates psi_k.
    table : Table
        The neighbourhoods ``N_k\\{k}``.
    combiner : str
        'median' or 'trimmed_mean'.
    trim : float
        Share trimmed from each end (trimmed_mean).
    sent : numpy.ndarray, optional
        (B, N, M) what the nodes share; None: ``psi``.

    Returns
    -------
    numpy.ndarray
        (B, N, M) w_k.
    """
    B, N, M = psi.shape
    own = rows(psi)
    t = 0.5 if combiner == "median" else float(trim)
    return robust_rows(own, own if sent is None else rows(sent), *table.csr(), t, combiner == "median").reshape(B, N, M)


def _centre(w):
    """The fusion centre's estimate (B, 1, M). The centre sends it to every node, a failed one too
    (which ignores it until it recovers), so node 0's copy always holds it."""
    return w[:, :1]


def centralized(w, obs, form, mu, alive=None, gain=None):
    """w <- w_c + mu-bar (1/N) sum_l g_l u_l^T (d_l - u_l w_c) for every node (w_c: the centre's
    estimate; ``gain`` g (B, N), None: 1); with ``alive`` (B, N) the centre hears, and averages
    over, the live nodes only.

    Parameters
    ----------
    w : numpy.ndarray
        (B, N, M) estimates; node 0's copy is the centre's w_c.
    obs : Observation
        This iteration's data.
    form : type
        The data form (u-form or q-form) giving the mean gradient.
    mu : numpy.ndarray
        (B, N) step sizes; mu-bar is their mean (over the live nodes).
    alive : numpy.ndarray, optional
        (B, N) bool, the nodes the centre hears; None: all.
    gain : numpy.ndarray, optional
        (B, N) data gains g_l; None: 1.

    Returns
    -------
    numpy.ndarray
        (B, N, M) the centre's new estimate at every node.
    """
    B, N, M = w.shape
    wc = _centre(w)
    if alive is None:
        mu_bar = mu.mean(axis=1)[:, None, None]
        return np.broadcast_to(wc + mu_bar * form.mean_gradient(obs, wc, gain=gain), (B, N, M)).copy()
    live = np.maximum(alive.sum(axis=1), 1)[:, None, None]
    mu_bar = (mu * alive).sum(axis=1)[:, None, None] / live
    grad = form.mean_gradient(obs, wc, alive, gain=gain)
    return np.broadcast_to(wc + mu_bar * grad, (B, N, M)).copy()


def centralized_identity(w, q, delta, alive=None):
    """v^g <- v^g_c + delta (1/N) sum_l (v_l - v^g_c) for every node (delta per row; live nodes only).

    Parameters
    ----------
    w : numpy.ndarray
        (B, N, M) v^g_{k,i-1}; node 0's copy is the centre's v^g_c.
    q : numpy.ndarray
        (B, N, M) velocities v_{l,i}.
    delta : float or numpy.ndarray
        Step delta, one value or (B,) per row.
    alive : numpy.ndarray, optional
        (B, N) bool, the nodes the centre hears; None: all.

    Returns
    -------
    numpy.ndarray
        (B, N, M) the centre's new v^g at every node.
    """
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

    Every sum here starts with node b's own term, then its neighbours in slot order.

    Parameters
    ----------
    psi : numpy.ndarray
        (B, M) psi_b of the flat rows (B = batch rows x N here).
    sent : numpy.ndarray
        (B, M) what each flat row shares.
    start : numpy.ndarray
        (B + 1,) int64 slot offsets of the flat rows.
    nbr : numpy.ndarray
        (L,) int64 flat row of each slot's neighbour.
    valid : numpy.ndarray
        (L,) bool, whether each slot is used.
    a_self : numpy.ndarray
        (B,) a_kk.
    a_nbr : numpy.ndarray
        (L,) a_lk, or empty for A = I.

    Returns
    -------
    numpy.ndarray
        (B, M) w_b.
    """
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
    """:func:`combine_rows` of (psi, sent) and of (psi_v, psi_v) at once: one pass over the slots.

    Parameters
    ----------
    psi : numpy.ndarray
        (B, M) w's psi_b of the flat rows.
    sent : numpy.ndarray
        (B, M) what each flat row shares of w's psi.
    psi_v : numpy.ndarray
        (B, M) v^g's intermediate estimates.
    start : numpy.ndarray
        (B + 1,) int64 slot offsets of the flat rows.
    nbr : numpy.ndarray
        (L,) int64 flat row of each slot's neighbour.
    valid : numpy.ndarray
        (L,) bool, whether each slot is used.
    a_self : numpy.ndarray
        (B,) a_kk.
    a_nbr : numpy.ndarray
        (L,) a_lk, or empty for A = I.

    Returns
    -------
    out : numpy.ndarray
        (B, M) combined w_b.
    out_v : numpy.ndarray
        (B, M) combined v^g_b.
    """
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
    """Coordinate-wise median or trimmed mean of {psi_b} ∪ {sent[nbr[s]] : valid} per flat row b.

    Parameters
    ----------
    psi : numpy.ndarray
        (B, M) psi_b of the flat rows.
    sent : numpy.ndarray
        (B, M) what each flat row shares.
    start : numpy.ndarray
        (B + 1,) int64 slot offsets of the flat rows.
    nbr : numpy.ndarray
        (L,) int64 flat row of each slot's neighbour.
    valid : numpy.ndarray
        (L,) bool, whether each slot is used.
    trim : float
        Share trimmed from each end (at most (n - 1)/2 values per end).
    median : bool
        Take the median instead of the trimmed mean.

    Returns
    -------
    numpy.ndarray
        (B, M) w_b.
    """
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
    """psi_b = w_b + mu_b [c_self[b] (q_b - w_b) + sum_s c_nbr[s] (q[nbr[s]] - w_b)].

    Parameters
    ----------
    w : numpy.ndarray
        (B, M) w_b of the flat rows.
    q : numpy.ndarray
        (B, M) data q_b (or more rows: slot s reads q[nbr[s]]).
    start : numpy.ndarray
        (B + 1,) int64 slot offsets of the flat rows.
    nbr : numpy.ndarray
        (L,) int64 flat row of each slot's neighbour.
    valid : numpy.ndarray
        (L,) bool, whether each slot is used.
    c_self : numpy.ndarray
        (B,) c_kk.
    c_nbr : numpy.ndarray
        (L,) c_lk, or empty for C = I.
    mu : numpy.ndarray
        (B,) step sizes mu_b.

    Returns
    -------
    numpy.ndarray
        (B, M) psi_b.
    """
    B, M = w.shape  # q may hold more rows (received values after the rows' own, channel.indexed)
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
    """psi_b = w_b + mu_b sum_{l in {b} + N_b} c_lb u_l^T (d_l - u_l w_b)   — the LMS adapt step.

    Parameters
    ----------
    w : numpy.ndarray
        (B, M) w_b of the flat rows.
    u : numpy.ndarray
        (B, M) row regressors u_b.
    d : numpy.ndarray
        (B,) data d_b.
    start : numpy.ndarray
        (B + 1,) int64 slot offsets of the flat rows.
    nbr : numpy.ndarray
        (L,) int64 flat row of each slot's neighbour.
    valid : numpy.ndarray
        (L,) bool, whether each slot is used.
    c_self : numpy.ndarray
        (B,) c_bb.
    c_nbr : numpy.ndarray
        (L,) c_lb, or empty for C = I.
    mu : numpy.ndarray
        (B,) step sizes mu_b.

    Returns
    -------
    numpy.ndarray
        (B, M) psi_b.
    """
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
# what an order sees, and the stage


class Operators:
    """The operators an update order composes (:mod:`~diffswarm.stages.orders`), for one row group.

    ``adapt(x)``, ``combine(x)`` and ``centralized(x)`` take and return
    :class:`~diffswarm.stages.orders.Estimates` (w, v^g). The learned weights of the adaptive
    rule are learned by the first ``combine`` of an iteration, from the psi it combines and
    w_{i-1}, and used for v^g too; ``memory`` is then the updated pair memory.

    Parameters
    ----------
    w_prev : numpy.ndarray
        (B, N, M) w_{k,i-1}.
    v : numpy.ndarray or None
        (B, N, M) velocities v_{k,i} (v^g's data; None on static networks).
    obs : Observation
        This iteration's data.
    table : Table
        The combining neighbourhoods N_{k,i}\\{k}.
    a, c : tuple of numpy.ndarray
        (self (B, N), slots (L,)) weights of A and C (a None for the adaptive rule).
    mu : numpy.ndarray
        (B, N) step sizes mu_{k,i}.
    gain : numpy.ndarray or None
        (B, N) data gains g_l (None: 1).
    memory : numpy.ndarray or None
        (B, N, N) the adaptive rule's pair memory.
    alive : numpy.ndarray or None
        (B, N) bool live nodes (None: all).
    forge : callable or None
        What adversaries share instead of their w.
    form : type
        The data form (u-form or q-form).
    delta : float or numpy.ndarray
        v^g's step delta.
    nu : numpy.ndarray or None
        (B, 1) the adaptive rule's forgetting factor.
    combiner : str
        'weights', 'adaptive', 'median' or 'trimmed_mean'.
    trim : float
        The trimmed mean's share.
    state : dict, optional
        The order's own state for these rows ({name: (B, ...) array}, from its ``init``); the order
        replaces entries to carry them to the next iteration.
    network : object, optional
        The static network the rows run on (:class:`diffswarm.static.Network`; None on mobile ones).
    channel : Link, optional
        The iteration's communication link (:mod:`~diffswarm.stages.channel`; None: exact and synchronous).
    draws : Draws, optional
        The rows' run keys and the iteration, for an order's own counter-based draws
        (:mod:`~diffswarm.stages.draws`; the channel's key, also when the channel is off).

    Attributes
    ----------
    traffic : Traffic
        What the rows' exchanges of this iteration cost (every adapt and combine counts itself; an
        order that exchanges something else counts it with :meth:`Traffic.exchange`).
    """

    def __init__(self, w_prev, v, obs, table, a, c, mu, gain, memory, alive, forge, form, delta, nu, combiner, trim,
                 state=None, network=None, channel=None, draws=None):
        self.w_prev, self.v, self.obs, self.table, self.a, self.c = w_prev, v, obs, table, a, c
        self.mu, self.gain, self.memory, self.alive, self.forge = mu, gain, memory, alive, forge
        self.form, self.delta, self.nu, self.combiner, self.trim = form, delta, nu, combiner, trim
        self.state, self.network = ({} if state is None else state), network
        self._learned = False
        self.channel, self.draws = channel, draws
        self.traffic = _channel.Traffic(w_prev.shape[0])
        self.count_by_weights = False  # count a combine only on slots with a nonzero a_lk (A restricted by the order)
        self._exchanges = 0
        if channel is not None and channel.step_on is not None:  # asynchronous steps: mu_k(i) = mu_k b_k(i)
            self.mu = np.where(channel.step_on, mu, 0.0)

    def next_exchange(self) -> int:
        """A new exchange number for this iteration's draws (each adapt or combine is one exchange).

        Returns
        -------
        int
        """
        self._exchanges += 1
        return self._exchanges

    @property
    def u(self):
        """(B, N, M) the regressors u_{k,i} (u-form; None in the q-form)."""
        return self.obs.u

    @property
    def d(self):
        """(B, N) the data d_k(i) (u-form; None in the q-form)."""
        return self.obs.d

    def _c_w(self):
        """C's weights for w's data terms, with the step rule's gains g_l on each sender's term."""
        c_self, c_nbr = self.c
        if self.gain is None:
            return c_self, c_nbr
        return c_self * self.gain, c_nbr if no_neighbour_weights(c_nbr) else c_nbr * self.table.gather(self.gain)

    def adapt(self, x: Estimates) -> Estimates:
        """psi = x + mu sum_l c_lk g_l u_l^T (d_l - u_l x); v^g: x + delta sum_l c_lk (v_l - x).

        Parameters
        ----------
        x : Estimates
            (w, v^g), each (B, N, M).

        Returns
        -------
        Estimates
            (psi, psi^v).
        """
        c_w = self._c_w()
        shares = self.count_data(0 if x.vg is None else x.w.shape[2])
        if self.channel is None or not shares:
            w = self.form.adapt(x.w, self.obs, self.table, *c_w, self.mu)
            vg = None if x.vg is None else adapt_identity(x.vg, self.v, self.table, *self.c, self.delta)
            return Estimates(w, vg)
        j = self.next_exchange()
        w = self._adapt_through(x.w, c_w, j)
        vg = None if x.vg is None else self._identity_through(x.vg, self.v, self.c, self.delta, "v", j)
        return Estimates(w, vg)

    def adapt_velocity(self, vg):
        """v^g's adapt step alone, psi^v = v^g + delta sum_l c_lk (v_l - v^g), with the data exchange
        it travels in counted (v_l beside d_l, u_l) as :meth:`adapt` does: for an order that adapts w
        its own way (diffusion RLS) and need not run w's LMS step.

        Parameters
        ----------
        vg : numpy.ndarray
            (B, N, M) v^g_{k,i-1}.

        Returns
        -------
        numpy.ndarray
            (B, N, M) psi^v.
        """
        shares = self.count_data(vg.shape[2])
        if self.channel is None or not shares:
            return adapt_identity(vg, self.v, self.table, *self.c, self.delta)
        return self._identity_through(vg, self.v, self.c, self.delta, "v", self.next_exchange())

    def count_data(self, extra: int = 0) -> bool:
        """Count the exchange of the rows' shared data (d_l and u_l, or q_l; plus ``extra`` scalars,
        v_l on a swarm) over the links whose c_lk is not zero; whether any link carries data.

        Parameters
        ----------
        extra : int, optional
            Further scalars in the same message (M for v_l on a mobile network).

        Returns
        -------
        bool
            Whether some row shares data (C has a nonzero neighbour weight on a used slot).
        """
        c_nbr, table = self.c[1], self.table
        if no_neighbour_weights(c_nbr):
            return False
        totals = None  # C = A's weights (a swarm sharing data): positive on every used slot
        if self.a is None or c_nbr is not self.a[1]:  # only the links with c_lk != 0 carry data
            totals = row_receptions(table.start, table.nbr, table.valid, np.ascontiguousarray(c_nbr, dtype=np.float64),
                                    table.B, table.N)
        elif not table.valid.any():
            return False
        if totals is not None and not totals[0].any():
            return False
        M = self.w_prev.shape[2]
        nd = self.form.data_scalars(M)
        parts = {"d": nd, "v": extra} if self.obs.u is None else {"d": 1, "u": M, "v": extra}
        bits = _channel.message_bits(self.channel, self.w_prev.shape[0], **parts)
        self.traffic.exchange(table, nd + extra, bits, totals=totals)
        return True

    def shared_data(self, j: int):
        """The neighbours' data as the compiled kernels read them, through the channel: ``(U, D,
        start, nbr', valid)`` in the u-form, ``(Q, None, start, nbr', valid)`` in the q-form, with the
        rows' own (exact) data first and what each slot received after them (:func:`channel.indexed`).

        Parameters
        ----------
        j : int
            The exchange's number (:meth:`next_exchange`).

        Returns
        -------
        tuple
        """
        ch, obs, table = self.channel, self.obs, self.table
        if obs.u is None:
            q_air = ch.send(obs.q, "d", j)
            per_slot = "d" in ch.noise
            got = ch.receive(q_air, table, "d", j) if per_slot else rows(q_air)
            Q, start, idx, valid = _channel.indexed(rows(obs.q), got, table, per_slot)
            return Q, None, start, idx, valid
        u_air, d_air = ch.send(obs.u, "u", j), ch.send(obs.d, "d", j)
        per_slot = "u" in ch.noise or "d" in ch.noise
        if per_slot:  # per-link values: the noise enters through u_l and d_l
            u_air, d_air = ch.receive(u_air, table, "u", j), ch.receive(d_air, table, "d", j)
        else:
            u_air, d_air = rows(u_air), rows(d_air)
        U, start, idx, valid = _channel.indexed(rows(obs.u), u_air, table, per_slot)
        D = np.ascontiguousarray(np.concatenate([rows(obs.d), d_air]))
        return U, D, start, idx, valid

    def _adapt_through(self, w, c_w, j):
        """The adapt step of w with the neighbours' data through the channel."""
        ch, obs = self.channel, self.obs
        if obs.u is None:  # q-form: q_l through the link
            return self._identity_through(w, obs.q, c_w, self.mu, "d", j)
        B, N, M = w.shape
        if not (ch.touches("u") or ch.touches("d")):
            return self.form.adapt(w, obs, self.table, *c_w, self.mu)
        U, D, start, idx, valid = self.shared_data(j)
        out = adapt_lms_rows(rows(w), U, D, start, idx, valid, rows(c_w[0]), _slots(c_w[1]), rows(self.mu))
        return out.reshape(B, N, M)

    def _identity_through(self, w, q, c, mu, quantity, j):
        """psi = w + mu sum_l c_lk (q'_l - w) with q'_l = Q(q_l) + n_lk (the noise drawn as its weighted sum)."""
        ch, table = self.channel, self.table
        B, N, M = w.shape
        if not ch.quantises(quantity):
            out = adapt_identity(w, q, table, *c, mu)
        else:
            Q, start, idx, valid = _channel.indexed(rows(q), rows(ch.send(q, quantity, j)), table, False)
            if np.shape(mu) != (B, N):
                full = np.empty((B, N))
                full[...] = mu
                mu = full
            out = adapt_identity_rows(rows(w), Q, start, idx, valid, rows(c[0]), _slots(c[1]), rows(mu)).reshape(B, N, M)
        noise = ch.noise_sum(table, c[1], quantity, j, M)
        if noise is None:
            return out
        step = np.reshape(mu, (B, -1))[..., None] if np.ndim(mu) else mu
        return out + step * noise

    def combine(self, x: Estimates) -> Estimates:
        """sum_l a_lk x_l (w: the algorithm's combiner; forged values from adversaries).

        w_k = a_kk x_k + sum_{l in N_k} a_lk x'_l (x'_l: what l shares), or the median / trimmed mean for w.

        Parameters
        ----------
        x : Estimates
            (w, v^g), each (B, N, M).

        Returns
        -------
        Estimates
            The combined (w, v^g).
        """
        sent = None if self.forge is None else self.forge(x.w)  # what the neighbours receive (forged by adversaries)
        M = x.w.shape[2]
        nv = 0 if x.vg is None else M
        totals = None
        if self.count_by_weights and self.a is not None and not no_neighbour_weights(self.a[1]):
            t = self.table
            totals = row_receptions(t.start, t.nbr, t.valid, np.ascontiguousarray(self.a[1], dtype=np.float64), t.B, t.N)
        self.traffic.exchange(self.table, M + nv, _channel.message_bits(self.channel, x.w.shape[0], w=M, v=nv), totals=totals)
        if self.channel is not None:
            return self._combine_through(x, x.w if sent is None else sent)
        if self.combiner == "adaptive" and not self._learned:
            self._learn(x, shared=x.w if sent is None else sent)
        if self.combiner in ("median", "trimmed_mean"):
            w = robust_combine(x.w, self.table, self.combiner, self.trim, sent)
            return Estimates(w, None if x.vg is None else combine(x.vg, self.table, *self.a))
        if x.vg is not None:  # w and v^g with the same A: one pass
            return Estimates(*combine_both(x.w, x.vg, self.table, *self.a, sent=sent))
        return Estimates(combine(x.w, self.table, *self.a, sent=sent))

    def _learn(self, x, shared=None, received=None):
        """The adaptive rule's A from this iteration's psi (once per iteration)."""
        from .weights import adaptive_relative_variance

        a_self, a_nbr, learned = adaptive_relative_variance(self.table, x.w, self.w_prev, self.memory, self.nu, shared,
                                                            received=received)
        # a failed node senses nothing, so it learns nothing: its own row of the pair memory stays
        self.memory = learned if self.alive is None else np.where(self.alive[:, :, None], learned, self.memory)
        self.a, self._learned = (a_self, a_nbr), True

    def _combine_through(self, x, sent):
        """The combine step with what the neighbours send through the channel: quantised by the
        sender, with the link's noise (drawn as its weighted sum for A's weights; per link for a
        median, a trimmed mean and learned weights, which depend on each received value)."""
        ch, table, combiner = self.channel, self.table, self.combiner
        j = self.next_exchange()
        B, N, M = x.w.shape
        air = ch.send(sent, "w", j)
        robust = combiner in ("median", "trimmed_mean")
        if combiner != "weights" and "w" in ch.noise:  # rules that look at each received value
            got = ch.receive(air, table, "w", j)
            if combiner == "adaptive" and not self._learned:
                self._learn(x, received=got)
            vals, start, idx, valid = _channel.indexed(rows(x.w), got, table, True)
            if robust:
                t = 0.5 if combiner == "median" else float(self.trim)
                w = robust_rows(rows(x.w), vals, start, idx, valid, t, combiner == "median").reshape(B, N, M)
            else:
                w = combine_rows(rows(x.w), vals, start, idx, valid, rows(self.a[0]), _slots(self.a[1])).reshape(B, N, M)
            return Estimates(w, None if x.vg is None else self._combine_vg(x.vg, j))
        if combiner == "adaptive" and not self._learned:
            self._learn(x, shared=air)
        if robust:
            w = robust_combine(x.w, table, combiner, self.trim, air)
            return Estimates(w, None if x.vg is None else self._combine_vg(x.vg, j))
        norm = _channel.weight_norm(table, self.a[1]) if ("w" in ch.noise or "v" in ch.noise) else None
        if x.vg is not None and not ch.quantises("v"):  # w and v^g in one pass, as without a channel
            w, vg = combine_both(x.w, x.vg, table, *self.a, sent=air)
            vg = self._plus_noise(vg, "v", j, norm)
        else:
            w = combine(x.w, table, *self.a, sent=air)
            vg = None if x.vg is None else self._combine_vg(x.vg, j, norm)
        return Estimates(self._plus_noise(w, "w", j, norm), vg)

    def _plus_noise(self, x, quantity, j, norm):
        """x plus the link noise of A's weighted sum of ``quantity`` (x itself when it is noiseless)."""
        noise = self.channel.noise_sum(self.table, self.a[1], quantity, j, x.shape[2], norm)
        return x if noise is None else x + noise

    def _combine_vg(self, vg, j, norm=None):
        """v^g's combine with A's weights, its psi^v_l through the channel."""
        if self.channel is None:
            return combine(vg, self.table, *self.a)
        out = combine(vg, self.table, *self.a, sent=self.channel.send(vg, "v", j))
        return self._plus_noise(out, "v", j, norm)

    def receive(self, values, quantity: str = "w"):
        """What each slot's receiver gets of the senders' ``values`` through the channel, in a new
        exchange (not counted: the caller counts what it sends with ``op.traffic.exchange``).

        x'_lk = Q(x_l) + n_lk on every slot (the exact x_l without a channel).

        Parameters
        ----------
        values : numpy.ndarray
            (B, N, ...) what the senders send.
        quantity : str, optional
            Which quantity it is (:data:`~diffswarm.stages.channel.QUANTITIES`), for its noise.

        Returns
        -------
        numpy.ndarray
            (L, ...) the received values, slot by slot.
        """
        if self.channel is None:
            return self.table.gather(values)
        j = self.next_exchange()
        return self.channel.receive(self.channel.send(values, quantity, j), self.table, quantity, j)

    def centralized(self, x: Estimates) -> Estimates:
        """The fusion centre's step for w and v^g (nodes send data, so forged estimates do not reach it).

        w <- w_c + mu-bar (1/N) sum_l g_l u_l^T (d_l - u_l w_c),   v^g <- v^g_c + delta (1/N) sum_l (v_l - v^g_c)

        Parameters
        ----------
        x : Estimates
            (w, v^g), each (B, N, M).

        Returns
        -------
        Estimates
            The centre's (w, v^g) at every node.
        """
        B, N, M = x.w.shape
        live = np.full(B, float(N)) if self.alive is None else self.alive.sum(axis=1).astype(float)
        up = self.form.data_scalars(M) + (0 if x.vg is None else M)  # each live node's data (and v_l) to the centre
        down = M if x.vg is None else 2 * M  # the centre's w (and v^g) back to every live node
        self.traffic.direct(live + 1, 2 * live, live * up + down, live * (up + down))
        w = centralized(x.w, self.obs, self.form, self.mu, self.alive, self.gain)
        return Estimates(w, None if x.vg is None else centralized_identity(x.vg, self.v, self.delta, self.alive))


@writes('w', 'vg', 'memory', 'order_state', 'traffic')
def diffuse(w, vg, v, obs, table, a, c, mu, gain, memory, order_state, faults, channel, links_down, i, rows, *, form, delta, nu,
            groups, trim=0.2, network=None):
    """Steps 6-7: every algorithm's update order on its rows.

    Parameters
    ----------
    w, vg : (B, N, M)
        w_{k,i-1} and v^g_{k,i-1} (vg None on static networks); v: v_{k,i} (mobile).
    obs, table, a, c, mu, gain
        This iteration's data, combining neighbourhoods, weights (self, slots) of A and C, steps
        mu_{k,i} and the step rule's data gains (None: 1).
    memory, faults
        The adaptive rule's pair memory; this iteration's availability (``faults.forge``:
        adversaries share forged w; their own update and their v^g stay honest).
    channel : Link or None
        The iteration's communication link (:mod:`~diffswarm.stages.channel`; None: exact, synchronous).
    links_down : numpy.ndarray or None
        (B,) directed links down between live nodes (their messages are counted as lost).
    i, rows : int, Rows
        The iteration and who each row is: the orders' own draws (``op.draws``, :mod:`~diffswarm.stages.draws`).
    order_state : dict
        {order: {name: (B, ...) array}}, the state of the orders that carry one.
    groups : list
        [((order, combiner), rows, params)]: a registered order, and 'weights' (A), 'adaptive' (A
        learned from psi), 'median' or 'trimmed_mean' (for w; v^g always combines with A), and the
        order's own parameters (:func:`~diffswarm.stages.orders.order_arguments`).
    v : (B, N, M) or None
        v_{k,i}, the data of v^g's adapt step (None on static networks).
    form : type
        The data form (u-form or q-form) whose adapt step w uses.
    delta : float or (B, 1)
        v^g's step delta.
    nu : (B, 1) or None
        The adaptive rule's forgetting factor nu.
    trim : float, optional
        The share the trimmed mean drops from each end.
    network : object, optional
        The static network (what an order's ``op.network`` is; None on mobile networks).

    Returns
    -------
    dict
        The new ``w``, ``vg``, ``memory`` and ``order_state``, and ``traffic`` ({name: (B,)} counts of
        :data:`~diffswarm.stages.channel.TRAFFIC`). A failed node's estimates (and its entries of an
        order's state) stay, except under a fusion centre, which sends its estimate to every node.
    """
    # the orders' own draws: from the run keys (None when the caller's state does not say who the rows are)
    draws = _draws.Draws(channel.key, i) if channel is not None else None if rows is None else _draws.Draws(_draws.run_keys(rows), i)
    if len(groups) == 1:
        how, rows, params = groups[0]
        out = _diffuse(how, params, w, vg, v, obs, table, a, c, mu, gain, memory, order_state.get(how[0]), faults.alive,
                       faults.forge, form, delta, nu, trim, network, channel, draws)
        st = out.pop("state")
        out["order_state"] = {**order_state, how[0]: st} if how[0] in order_state else order_state
        out["traffic"] = _channel.with_losses(out["traffic"].counts, out["traffic"].exchanges, links_down)
    else:
        out = _diffuse_groups(w, vg, v, obs, table, a, c, mu, gain, memory, order_state, faults, form, delta, nu, groups, trim,
                              network, channel, draws)
        out["traffic"] = _channel.with_losses(*out["traffic"], links_down)
    if faults.alive is not None:  # a failed node neither senses nor hears: its estimates stay
        keep = faults.alive.copy()
        for (name, _), rows, _ in groups:
            if ORDERS[name].fusion_centre:  # ... except the centre's copy (see _centre)
                keep[rows] = True
        out["order_state"] = {name: {k: _keep(keep, new, order_state[name][k]) for k, new in st.items()}
                              for name, st in out["order_state"].items()}
        keep = keep[..., None]
        out["w"] = np.where(keep, out["w"], w)
        if vg is not None:
            out["vg"] = np.where(keep, out["vg"], vg)
    return out


def _keep(alive, new, old):
    """An order's state entry with a failed node's values kept (entries shaped (B, N, ...))."""
    if new.ndim < 2 or new.shape[:2] != alive.shape:
        return new
    return np.where(alive.reshape(alive.shape + (1,) * (new.ndim - 2)), new, old)


def _diffuse_groups(w, vg, v, obs, table, a, c, mu, gain, memory, order_state, faults, form, delta, nu, groups, trim, network,
                    channel, draws=None):
    traffic = []
    out = {"w": np.empty_like(w), "vg": None if vg is None else np.empty_like(vg),
           "memory": None if memory is None else memory.copy(),
           "order_state": {name: {k: v.copy() for k, v in st.items()} for name, st in order_state.items()}}
    for how, sel, params in groups:
        pick = lambda x: take_rows(x, sel)  # noqa: E731
        forge = None if faults.forge is None else (lambda values, sel=sel: _forge_rows(faults.forge, values, sel, w.shape))
        slots = table.slots(sel)
        st = order_state.get(how[0])
        part = _diffuse(how, params, w[sel], pick(vg), pick(v), obs.select(sel), table.select(sel),
                        None if a is None else (a[0][sel], a[1][slots]), (c[0][sel], c[1][slots]), mu[sel], pick(gain),
                        pick(memory), None if st is None else {k: v[sel] for k, v in st.items()}, pick(faults.alive), forge,
                        form, pick(delta), pick(nu), trim, network, None if channel is None else channel.select(sel),
                        None if draws is None else draws.select(sel))
        traffic.append((sel, part["traffic"]))
        out["w"][sel] = part["w"]
        if vg is not None:
            out["vg"][sel] = part["vg"]
        if memory is not None and part["memory"] is not None:
            out["memory"][sel] = part["memory"]
        if st is not None:
            for k, new in part["state"].items():  # not ``v``: that name is the velocities of the next group
                out["order_state"][how[0]][k][sel] = new
    out["traffic"] = _channel.merge_traffic(traffic, w.shape[0])
    return out


def _forge_rows(forge, values, sel, shape):
    """Forge the values of some rows: the attack model forges whole batches (B, N, M)."""
    full = np.zeros(shape)
    full[sel] = values
    return forge(full)[sel]


def _diffuse(how, params, w, vg, v, obs, table, a, c, mu, gain, memory, state, alive, forge, form, delta, nu, trim, network,
             channel=None, draws=None):
    name, combiner = how
    order = ORDERS[name]
    if order.fusion_centre:
        forge = None  # nodes send data, not estimates
        channel = None  # the centre's links are exact (docs/design.md)
    op = Operators(w, v, obs, table, a, c, mu, gain, memory, alive, forge, form, delta, nu, combiner, trim,
                   None if state is None else dict(state), network, channel, draws)
    new = order.update(Estimates(w, vg), op, **params)
    return {"w": new.w, "vg": new.vg, "memory": op.memory, "state": op.state, "traffic": op.traffic}
