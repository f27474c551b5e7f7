"""Communication-saving diffusion: update orders that send less than ATC (docs/design.md,
'Imperfect and economical communication'). Each is ATC (psi = adapt(w), then a combination) with
a cheaper exchange; what a node does not receive it replaces by its own value, so the combination
stays convex (A's weights; an unreceived neighbour's weight acts as the node's own):

    partial             w_k = a_kk psi_k + sum_{l != k} a_lk [H_l psi_l + (I - H_l) psi_k]        (L entries per sender)
    compressed          w_{k,i-1} compressed once: the neighbours' gradients at it, and the combination with it
    doubly_compressed   compressed, the gradients compressed too
    reduced             w_k = a_kk psi_k + sum_{l != k} a_lk [h_lk psi_l + (1 - h_lk) psi_k]     (m random neighbours)
    single              reduced with one neighbour chosen by a criterion
    censored            psi_l sent only when it moved more than a threshold; receivers hold the last copy

(H_l = diag(h_l), h_l the 0/1 entries l sends; h_lk = 1 when k takes l's psi.) The exchanged values
pass through the channel (:mod:`~diffswarm.stages.channel`: quantised by the sender, noisy per
link), a node's own terms never; adversaries send forged estimates (``op.forge``). On mobile
networks the centre-of-gravity velocity v^g is adapted and combined as in ATC (A's weights): from
every neighbour, except in reduced and single-neighbour diffusion, where psi^v travels with psi on
the links taken; the savings are on w's exchanges.

Accounting (``op.traffic``, per iteration): each order counts what it sends, per sender; a sender
that sends nothing is not a transmission. Every scheme's random choice (entries, neighbours) is a
counter-based draw from the run's key (:mod:`~diffswarm.stages.draws`), so schemes and points of a
run draw the same: partial and compressed diffusion pick the same entries for the same count,
reduced diffusion with m = 1 and single-neighbour diffusion with the random criterion the same
neighbour.

No theory is declared here (partial diffusion's exact recursion is in :mod:`diffswarm.channel_theory`).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..core.constraints import Choice, Int, Real, param
from ..core.vec import rows, sq_norm
from ..errors import ConfigError
from . import channel as _channel
from .diffusion import adapt_identity, adapt_identity_rows, combine_rows
from .draws import ENTRIES_TAG, GRADIENT_TAG, NEIGHBOURS_TAG
from .orders import Estimates, Prediction, order
from .weights import no_neighbour_weights

BOTH = ("static", "mobile")


# ----------------------------------------------------------------------------------------------
# helpers shared by the orders


def _per_row(value, B: int) -> np.ndarray:
    """A declared parameter (a number, or (B, 1) per row) as (B,) values."""
    return np.broadcast_to(np.asarray(value, float).reshape(-1), (B,))


def _check_entries(value, M: int, path: str) -> None:
    """An entry count must not exceed M (the constraint checked L >= 1)."""
    top = float(np.max(value))
    if top > M:
        raise ConfigError(path, f"must be <= M = {M} (the entries of an estimate), got {top:g}")


def _require_draws(op):
    if op.draws is None:
        raise RuntimeError("this update order draws at random from the run keys: the state needs ``rows`` (who each batch "
                           "row is; mobile.run_points and static.run_points set it)")
    return op.draws


def _sent(op, values):
    """What the nodes share of ``values`` (adversaries: forged)."""
    return values if op.forge is None else op.forge(values)


def _weighted(op, own, per_slot):
    """a_kk own_k + sum_{s in slots of k} a_s per_slot_s with A's weights (nothing counted).

    Parameters
    ----------
    op : Operators
        The iteration's operators (``op.a``, ``op.table``).
    own : numpy.ndarray
        (B, N, M) the nodes' own terms.
    per_slot : numpy.ndarray
        (L, M) what each slot contributes.

    Returns
    -------
    numpy.ndarray
        (B, N, M) the combination.
    """
    a_self, a_nbr = op.a
    vals, start, idx, valid = _channel.indexed(rows(own), np.ascontiguousarray(per_slot, dtype=float), op.table, True)
    slots = np.zeros(0) if no_neighbour_weights(a_nbr) else np.ascontiguousarray(a_nbr, dtype=float)
    return combine_rows(rows(own), vals, start, idx, valid, rows(a_self), slots).reshape(own.shape)


def _combine_vg(op, vg):
    """v^g_k = a_kk psi^v_k + sum_l a_lk psi^v'_l, every neighbour, psi^v through the channel (not counted)."""
    if vg is None:
        return None
    return _weighted(op, vg, op.receive(vg, "v"))


def _adapt_vg(op, vg):
    """v^g's adapt step as ATC's: psi^v_k = v^g_k + delta sum_l c_lk (v'_l - v^g_k) (not counted)."""
    if vg is None:
        return None
    c_self, c_nbr = op.c
    if op.channel is None or no_neighbour_weights(c_nbr):
        return adapt_identity(vg, op.v, op.table, c_self, c_nbr, op.delta)
    B, N, M = vg.shape
    V, start, idx, valid = _channel.indexed(rows(op.v), op.receive(op.v, "v"), op.table, True)
    delta = np.empty((B, N))
    delta[...] = op.delta
    return adapt_identity_rows(rows(vg), V, start, idx, valid, rows(c_self), np.ascontiguousarray(c_nbr, dtype=float),
                               rows(delta)).reshape(B, N, M)


def _data_weights(op):
    """C's weights with the step rule's data gains g_l on each sender's term: (c_kk g_k, c_lk g_l)."""
    c_self, c_nbr = op.c
    if op.gain is None:
        return c_self, c_nbr
    return c_self * op.gain, c_nbr if no_neighbour_weights(c_nbr) else c_nbr * op.table.gather(op.gain)


def _count(op, table, **scalars) -> None:
    """Count one exchange over ``table`` of ``quantity=scalars`` per sender (a number, (B, 1) or
    (B, N)), each quantity at its width on the channel (64 bits per scalar unquantised)."""
    B = op.table.B
    op.traffic.exchange(table, sum(np.asarray(n, float) for n in scalars.values()),
                        _channel.message_bits(op.channel, B, **scalars))


def _count_links(op, links, scalars, quantity: str) -> None:
    """Count per-link messages (a reply of node l to node k): ``links`` (B,) of them with ``scalars``
    (B,) each; one transmission per link on broadcast links too (each has its own receiver)."""
    width = np.full(op.table.B, float(_channel.FLOAT_BITS)) if op.channel is None else op.channel.width(quantity)
    c = op.traffic.counts
    for kind in ("broadcast", "unicast"):
        c[f"transmissions_{kind}"] += links
        c[f"scalars_{kind}"] += links * scalars
        c[f"bits_{kind}"] += links * scalars * width
    op.traffic.exchanges += links > 0


def _shares(op) -> bool:
    """Do the rows' adapt steps use neighbours' data (C with a nonzero neighbour weight)?"""
    c_nbr = op.c[1]
    return not no_neighbour_weights(c_nbr) and bool(np.any(np.asarray(c_nbr)[op.table.valid] != 0))


def random_entries(draws, tag: int, B: int, N: int, M: int, L) -> np.ndarray:
    """h_{k,i}: a uniformly random L-subset of the M entries per node and iteration, (B, N, M) bool:
    the L entries with the smallest of M counter-based uniforms.

    Parameters
    ----------
    draws : Draws
        The rows' draws of this iteration.
    tag : int
        What is drawn (:data:`~diffswarm.stages.draws.ENTRIES_TAG` for an estimate's entries).
    B, N, M : int
        Rows, nodes and entries.
    L : numpy.ndarray
        (B,) entries per node, 1 <= L <= M.

    Returns
    -------
    numpy.ndarray
        (B, N, M) bool, L ones per node.
    """
    u = draws.node_uniforms(tag, N, M)
    rank = np.argsort(np.argsort(u, axis=2, kind="stable"), axis=2, kind="stable")
    return rank < np.asarray(L).reshape(-1, 1, 1)


def sequential_entries(i: int, B: int, N: int, M: int, L) -> np.ndarray:
    """h_i: the entries (i L .. i L + L - 1) mod M at iteration i, the same at every node, (B, N, M) bool.

    Parameters
    ----------
    i : int
        The iteration.
    B, N, M : int
        Rows, nodes and entries.
    L : numpy.ndarray
        (B,) entries per node, 1 <= L <= M.

    Returns
    -------
    numpy.ndarray
        (B, N, M) bool.
    """
    L = np.asarray(L, np.int64).reshape(-1, 1)
    h = (np.arange(M)[None, :] - i * L) % M < L
    return np.broadcast_to(h[:, None, :], (B, N, M))


def _through_links(op, per_slot, quantity: str):
    """Per-link messages (a reply of node l to node k, on slot s of k) through the channel:
    Q(x_s) + n_s, quantised with the row's quantiser and noisy per link (exact without a channel).

    Parameters
    ----------
    op : Operators
        The iteration's operators.
    per_slot : numpy.ndarray
        (L, M) one message per slot.
    quantity : str
        The channel's quantity whose noise (and quantisation) they get.

    Returns
    -------
    numpy.ndarray
        (L, M) what the slots' nodes receive.
    """
    ch, table = op.channel, op.table
    if ch is None:
        return per_slot
    j = op.next_exchange()
    B, N, M = table.B, table.N, per_slot.shape[1]
    pos = np.arange(table.n_slots) - np.repeat(table.start[:-1], table.sizes)  # slot's place in its row
    owner = np.repeat(np.arange(B * N), table.sizes)
    S = int(table.sizes.max()) if table.n_slots else 0
    laid = np.zeros((B * N, max(S, 1), M))  # laid out per receiving node, so that send() quantises (and dithers) each row
    laid[owner, pos] = per_slot
    sent = ch.send(laid.reshape(B, N, -1), quantity, j).reshape(B * N, max(S, 1), M)[owner, pos]
    return sent + ch.receive(np.zeros((B, N, M)), table, quantity, j)  # the link noise of each slot


def _broadcast(op, values, quantity: str):
    """One broadcast of ``values`` (B, N, M), quantised once per sender, as received on both ends
    of every slot s (node k hears neighbour l):

    - ``got`` (L, M): what k received of l's values (link l -> k);
    - ``back`` (L, M): what l received of k's values (link k -> l): the copy on l's own slot for k
      (the same reception), when l's table has a used slot for k; else l heard nothing of k (a
      directed neighbourhood, an inactive link) and ``back`` is l's own value, so that l evaluates
      its gradient for k at its own estimate.

    Exact values without a channel.

    Parameters
    ----------
    op : Operators
        The iteration's operators.
    values : numpy.ndarray
        (B, N, M) what each node broadcasts.
    quantity : str
        The channel's quantity.

    Returns
    -------
    got, back : numpy.ndarray
        (L, M) each.
    """
    ch, table = op.channel, op.table
    if ch is None:
        got = table.gather(values)
    else:
        j = op.next_exchange()
        got = ch.receive(ch.send(values, quantity, j), table, quantity, j)
    back = table.gather(values)  # l's own value, where l heard nothing of k
    if not table.n_slots:
        return got, back
    owner = np.repeat(np.arange(table.B * table.N, dtype=np.int64), table.sizes)
    BN = table.B * table.N
    pair = owner * BN + table.nbr
    by_pair = np.argsort(pair, kind="stable")
    want = table.nbr * BN + owner  # slot (l, k) of slot (k, l)
    rev = by_pair[np.minimum(np.searchsorted(pair[by_pair], want), pair.size - 1)]
    found = (pair[rev] == want) & table.valid[rev]
    back[found] = got[rev[found]]
    return got, back


# ----------------------------------------------------------------------------------------------
# compiled kernels


@njit(parallel=True, cache=True, nogil=True)
def _smallest(start, valid, u, m):
    """keep[s]: slot s is one of the m[b] used slots of its row b with the smallest u (all of them
    when the row has <= m[b]); ties go to the earlier slot.

    Parameters
    ----------
    start : numpy.ndarray
        (R + 1,) int64 row offsets.
    valid : numpy.ndarray
        (L,) bool, whether each slot is used.
    u : numpy.ndarray
        (L,) the slots' uniforms.
    m : numpy.ndarray
        (R,) int64 slots to keep per row.

    Returns
    -------
    numpy.ndarray
        (L,) bool.
    """
    keep = np.zeros(u.size, np.bool_)
    for b in prange(start.size - 1):
        for s in range(start[b], start[b + 1]):
            if valid[s]:
                rank = 0
                for t in range(start[b], start[b + 1]):
                    if valid[t] and (u[t] < u[s] or (u[t] == u[s] and t < s)):
                        rank += 1
                keep[s] = rank < m[b]
    return keep


@njit(parallel=True, cache=True, nogil=True)
def _largest(start, valid, a):
    """keep[s]: slot s is the used slot of its row with the largest a (the first on ties).

    Parameters
    ----------
    start : numpy.ndarray
        (R + 1,) int64 row offsets.
    valid : numpy.ndarray
        (L,) bool, whether each slot is used.
    a : numpy.ndarray
        (L,) the slots' weights.

    Returns
    -------
    numpy.ndarray
        (L,) bool, at most one per row.
    """
    keep = np.zeros(a.size, np.bool_)
    for b in prange(start.size - 1):
        best = -1
        for s in range(start[b], start[b + 1]):
            if valid[s] and (best < 0 or a[s] > a[best]):
                best = s
        if best >= 0:
            keep[best] = True
    return keep


@njit(parallel=True, cache=True, nogil=True)
def _adapt_from_gradients(w, g_own, g, start, valid, c_self, c_nbr, mu):
    """psi_b = w_b + mu_b [c_self[b] g_own[b] + sum_s c_nbr[s] g[s]]: the adapt step from gradients
    already evaluated (own first, then the slots in order).

    Parameters
    ----------
    w : numpy.ndarray
        (R, M) w_b of the flat rows.
    g_own : numpy.ndarray
        (R, M) each row's own gradient u_b^T (d_b - u_b w_b).
    g : numpy.ndarray
        (L, M) the gradient each slot's neighbour returned.
    start : numpy.ndarray
        (R + 1,) int64 row offsets.
    valid : numpy.ndarray
        (L,) bool, whether each slot is used.
    c_self : numpy.ndarray
        (R,) c_kk.
    c_nbr : numpy.ndarray
        (L,) c_lk.
    mu : numpy.ndarray
        (R,) steps.

    Returns
    -------
    numpy.ndarray
        (R, M) psi_b.
    """
    R, M = w.shape
    out = np.empty((R, M))
    for b in prange(R):
        for m in range(M):
            acc = c_self[b] * g_own[b, m]
            for s in range(start[b], start[b + 1]):
                if valid[s]:
                    acc += c_nbr[s] * g[s, m]
            out[b, m] = w[b, m] + mu[b] * acc
    return out


# ----------------------------------------------------------------------------------------------
# partial diffusion (Arablouei, Werner, Huang & Dogancay 2014)


def _partial_init(B, N, M, network, *, entries, selection):
    """No state; refuses L > M (ConfigError naming ``orders.partial.entries``).

    Parameters
    ----------
    B, N, M : int
        Rows, nodes and taps.
    network : object or None
        The static network (unused).
    entries : float or numpy.ndarray
        L, one value or (B, 1) per row.
    selection : str
        'sequential' or 'random'.

    Returns
    -------
    dict
        {} (partial diffusion carries no state).
    """
    _check_entries(entries, M, "orders.partial.entries")
    return {}


def _partial_theory(cfg, net, alg, lms=None):
    """Partial diffusion's exact theory on a static network (:func:`diffswarm.channel_theory.partial_msd`),
    over the scenario's channel where it is derived: link noise and quantisation of the sent entries,
    step activation (exact with dither, or without quantisation; an approximation quantised without
    dither). Not derived (a ValueError the Dataset reports in ``theory_not_computed``): random link
    activation, noise or quantisation of shared data, clustered data, the q-form.
    """
    from .. import channel_theory

    if not alg.cooperative:
        return lms("noncooperative")
    com, shares = cfg.communication, cfg.diffusion.share_data
    if com.link_activation < 1 or (shares and (com.noise_d > 0 or com.noise_u > 0 or (com.bits > 0 and
                                                                                     {"d", "u"} & set(com.quantise)))):
        raise ValueError("partial diffusion's theory does not model random links or a channel on the shared data")
    if net.w_o_k is not None or cfg.data.regressors == "identity" or cfg.data.change_at >= 0 or cfg.data.q2 > 0:
        raise ValueError("partial diffusion's theory assumes one fixed w° and Gaussian or sphere regressors")
    tables = cfg.orders.rules
    A, C, mu = net.A, net.C, net.mu  # cooperative (the nodes alone are LMS's theory, above)
    kw, exact, note = channel_theory.channel_settings(cfg, alg, C)
    res = channel_theory.partial_msd(A, C, mu, sigma_u2=net.sigma_u2, sigma_v2=net.sigma_v2, M=cfg.data.taps,
                                     L=int(tables.get("partial", "entries")), selection=tables.get("partial", "selection"),
                                     regressor=cfg.data.regressors, order="atc", iterations=cfg.simulation.iterations,
                                     w_o=net.w_o, noise_w=kw["noise_w"], sigma_q2=kw["sigma_q2"],
                                     step_activation=kw["step_activation"])
    channel_theory.check_quantiser(cfg, net, kw, res.network)
    return Prediction(res.transient, res.network, exact=exact, note=note)


@order("partial", kinds=BOTH, init=_partial_init, theory=_partial_theory, models_channel=True,
       entries=param(1, Int(1), "L, the entries of psi_l each node sends per iteration (1 <= L <= M)", row=True, units="1"),
       selection=param("sequential", Choice(("sequential", "random")),
                       "which entries: 'sequential' (i L .. i L + L - 1 mod M at iteration i, every node the same) or "
                       "'random' (a uniformly random L-subset per node and iteration)"))
def partial(x, op, *, entries, selection):
    """Partial diffusion LMS (Arablouei, Werner, Huang & Dogancay 2014, "Distributed least
    mean-square estimation with partial diffusion", IEEE TSP 62(2)), ATC form:

        psi_k = w_k + mu_k sum_l c_lk u_l^T (d_l - u_l w_k)
        w_k   = a_kk psi_k + sum_{l in ``N_k \\ k``} a_lk [H_l psi_l + (I - H_l) psi_k]

    H_{l,i} = diag(h_{l,i}) selects the L entries node l sends (the receiver uses its own psi_k for
    the others): sequentially h_i = entries (i L .. i L + L - 1) mod M at every node, or a uniformly
    random L-subset per node and iteration. Sends L scalars of psi_l per sender (+ psi^v's M on
    mobile networks), through the channel.

    Parameters
    ----------
    x : Estimates
        (w_{k,i-1}, v^g_{k,i-1}), each (B, N, M).
    op : Operators
        This iteration's operators (and ``op.draws`` for the random selection).
    entries : float or numpy.ndarray
        L (one value, or (B, 1) per row).
    selection : str
        'sequential' or 'random'.

    Returns
    -------
    Estimates
        (w_{k,i}, v^g_{k,i}).
    """
    psi = op.adapt(x)
    B, N, M = psi.w.shape
    L = _per_row(entries, B).astype(np.int64)
    draws = _require_draws(op)
    h = random_entries(draws, ENTRIES_TAG, B, N, M, L) if selection == "random" else sequential_entries(draws.i, B, N, M, L)
    table = op.table
    got = op.receive(_sent(op, psi.w), "w")
    w = _weighted(op, psi.w, np.where(table.gather(h), got, table.own(psi.w)))
    _count(op, table, w=L[:, None], v=0 if psi.vg is None else M)
    return Estimates(w, _combine_vg(op, psi.vg))


# ----------------------------------------------------------------------------------------------
# compressed and doubly compressed diffusion (Harrane, Flamary & Richard)


def _compressed_init(B, N, M, network, *, entries):
    """No state; refuses more entries than M (ConfigError naming ``orders.compressed.entries``).

    Parameters
    ----------
    B, N, M : int
        Rows, nodes and taps.
    network : object or None
        The static network (unused).
    entries : float or numpy.ndarray
        M_w, the entries of w_{k,i-1} sent, one value or (B, 1) per row.

    Returns
    -------
    dict
        {} (no state).
    """
    _check_entries(entries, M, "orders.compressed.entries")
    return {}


def _doubly_init(B, N, M, network, *, entries, gradient_entries):
    """No state; refuses more entries than M (ConfigError naming the field).

    Parameters
    ----------
    B, N, M : int
        Rows, nodes and taps.
    network : object or None
        The static network (unused).
    entries, gradient_entries : float or numpy.ndarray
        M_w and M_grad, one value or (B, 1) per row.

    Returns
    -------
    dict
        {} (no state).
    """
    _check_entries(entries, M, "orders.doubly_compressed.entries")
    _check_entries(gradient_entries, M, "orders.doubly_compressed.gradient_entries")
    return {}


def _gradients(op, at, per_slot: bool):
    """The data's gradients u^T (d - u w) (u-form) or q - w (q-form): each node's own at ``at``
    (B, N, M), or each slot's neighbour's at the slot's ``at`` (L, M)."""
    obs, table = op.obs, op.table
    if obs.u is None:
        q = table.gather(obs.q) if per_slot else obs.q
        return q - at
    u = table.gather(obs.u) if per_slot else obs.u
    d = table.gather(obs.d) if per_slot else obs.d
    return u * (d - np.sum(u * at, axis=-1))[..., None]


def _compressed(x, op, entries, gradient_entries=None):
    """Compressed (``gradient_entries`` None) or doubly compressed diffusion: see :func:`compressed`."""
    B, N, M = x.w.shape
    table, draws = op.table, _require_draws(op)
    Mw = _per_row(entries, B).astype(np.int64)
    h = random_entries(draws, ENTRIES_TAG, B, N, M, Mw)  # h_k: the entries of w_{k,i-1} node k broadcasts
    got, back = _broadcast(op, _sent(op, x.w), "w")  # the iteration's one message: H_k w_{k,i-1}
    c_self, c_nbr = _data_weights(op)
    shares = _shares(op)
    vg_data = 0 if (x.vg is None or not shares) else M  # v_l for v^g's adapt step, in the same broadcast
    _count(op, table, w=Mw[:, None], v=vg_data)
    if not shares:  # C = I: the adapt step is local (ATC's, with nothing exchanged)
        psi = Estimates(op.form.adapt(x.w, op.obs, table, c_self, c_nbr, op.mu), _adapt_vg(op, x.vg))
    else:
        at_l = np.where(table.own(h), back, table.gather(x.w))  # H_k w_k + (I - H_k) w_l, at l
        g = _through_links(op, _gradients(op, at_l, True), "d")  # l's gradient for k, returned to k
        g_own = _gradients(op, x.w, False)
        replies = table.valid & (np.asarray(c_nbr) != 0)
        scalars = np.full(B, float(M))
        if gradient_entries is not None:  # only Q_l's entries come back; k fills the others with its own gradient
            Mg = _per_row(gradient_entries, B).astype(np.int64)
            hg = random_entries(draws, GRADIENT_TAG, B, N, M, Mg)
            g = np.where(table.gather(hg), g, table.own(g_own))
            scalars = Mg.astype(float)
        _count_links(op, table.row_sum(replies.astype(float)).reshape(B, N).sum(axis=1), scalars, "d")
        start, _, valid = table.csr()
        w = _adapt_from_gradients(rows(x.w), rows(g_own), np.ascontiguousarray(g), start, valid, rows(c_self),
                                  np.ascontiguousarray(c_nbr, dtype=float), rows(op.mu)).reshape(B, N, M)
        psi = Estimates(w, _adapt_vg(op, x.vg))
    w = _weighted(op, psi.w, np.where(table.gather(h), got, table.own(psi.w)))
    if psi.vg is not None:
        _count(op, table, v=M)  # psi^v_l for v^g's combination
    return Estimates(w, _combine_vg(op, psi.vg))


_MW_DOC = "M_w, the entries of its estimate w_{k,i-1} each node sends per iteration (1 <= M_w <= M), chosen at random"


@order("compressed", kinds=BOTH, init=_compressed_init, entries=param(1, Int(1), _MW_DOC, row=True, units="1"))
def compressed(x, op, *, entries):
    """Compressed diffusion LMS (Harrane, Flamary & Richard, "On reducing the communication cost of
    the diffusion LMS algorithm", IEEE TSIPN 5(1) 2019, arXiv 1711.11423; as in the authors'
    reference code, hbkhalil/C-accelerated-Diffusion-LMS ``compressed_diffusion``):

        psi_k = w_k + mu_k sum_{l in N_k} c_lk u_l^T [d_l - u_l (H_k w_k + (I - H_k) w_l)]
        w_k   = a_kk psi_k + sum_{l in ``N_k \\ k``} a_lk [H_l w_l + (I - H_l) psi_k]        (w_l = w_{l,i-1})

    Each node broadcasts once per iteration the M_w entries H_{k,i} w_{k,i-1} (H_{k,i} = diag(h),
    h a uniformly random M_w-subset per node and iteration). A neighbour l fills the missing
    entries with its own w_{l,i-1}, evaluates its gradient there and returns it (M scalars, on
    every link with c_lk != 0); the combination uses the same broadcast, filled with psi_k. With
    C = I the adapt step is the node's own (no gradients travel). Counts M_w per sender (+ v_l's M
    on mobile networks when data are shared) and M per returned gradient (a per-link message: one
    transmission per link on broadcast links too), + psi^v's M per sender on mobile networks.

    Through the channel: the broadcast as "w" (a neighbour evaluates its gradient at the copy it
    received, the one it combines with), the returned gradients as "d" (the adapt step's neighbour
    terms), each on its own link.

    Parameters
    ----------
    x : Estimates
        (w_{k,i-1}, v^g_{k,i-1}), each (B, N, M).
    op : Operators
        This iteration's operators (and ``op.draws``).
    entries : float or numpy.ndarray
        M_w (one value, or (B, 1) per row).

    Returns
    -------
    Estimates
        (w_{k,i}, v^g_{k,i}).
    """
    return _compressed(x, op, entries)


@order("doubly_compressed", kinds=BOTH, init=_doubly_init, entries=param(1, Int(1), _MW_DOC, row=True, units="1"),
       gradient_entries=param(1, Int(1), "M_grad, the entries of its gradient a neighbour returns (1 <= M_grad <= M), "
                              "chosen at random; the receiver fills the others with its own gradient", row=True, units="1"))
def doubly_compressed(x, op, *, entries, gradient_entries):
    """Doubly compressed diffusion LMS (Harrane, Flamary & Richard, "Doubly compressed diffusion LMS
    over adaptive networks", Asilomar 2016; TSIPN 2019; the authors' ``doubly_compressed_diffusion``):
    compressed diffusion (:func:`compressed`) whose returned gradients are compressed too,

        q_lk  = u_l^T [d_l - u_l (H_k w_k + (I - H_k) w_l)]                        (at node l)
        psi_k = w_k + mu_k sum_{l in N_k} c_lk [Q_l q_lk + (I - Q_l) u_k^T (d_k - u_k w_k)]
        w_k   = a_kk psi_k + sum_{l in ``N_k \\ k``} a_lk [H_l w_l + (I - H_l) psi_k]

    Q_{l,i} = diag(h'), h' a uniformly random M_grad-subset per sender and iteration (drawn apart
    from H). Counts M_w per sender and M_grad per returned gradient (see :func:`compressed`).

    Parameters
    ----------
    x : Estimates
        (w_{k,i-1}, v^g_{k,i-1}), each (B, N, M).
    op : Operators
        This iteration's operators (and ``op.draws``).
    entries, gradient_entries : float or numpy.ndarray
        M_w and M_grad (one value, or (B, 1) per row).

    Returns
    -------
    Estimates
        (w_{k,i}, v^g_{k,i}).
    """
    return _compressed(x, op, entries, gradient_entries)


# ----------------------------------------------------------------------------------------------
# reduced-communication and single-neighbour diffusion


def _combine_links(op, psi, keep):
    """w_k = a_kk psi_k + sum_s a_s [h_s psi'_l + (1 - h_s) psi_k] over the slots, h_s = keep[s]; v^g likewise;
    counts M (+ M for psi^v) per directed link kept, and per sender chosen by at least one node."""
    table = op.table
    got = op.receive(_sent(op, psi.w), "w")
    w = _weighted(op, psi.w, np.where(keep[:, None], got, table.own(psi.w)))
    vg = None
    if psi.vg is not None:
        vg = _weighted(op, psi.vg, np.where(keep[:, None], op.receive(psi.vg, "v"), table.own(psi.vg)))
    M = psi.w.shape[2]
    _count(op, table.restrict(keep), w=M, v=0 if psi.vg is None else M)
    return Estimates(w, vg)


def chosen_neighbours(draws, table, m) -> np.ndarray:
    """Which directed links l -> k node k takes this iteration: m of its neighbours uniformly at
    random without replacement (all when it has <= m), (L,) bool.

    Parameters
    ----------
    draws : Draws
        The rows' draws of this iteration.
    table : Table
        The neighbourhoods.
    m : numpy.ndarray
        (B,) neighbours per node.

    Returns
    -------
    numpy.ndarray
        (L,) bool.
    """
    u = draws.slot_uniforms(table, NEIGHBOURS_TAG)
    per_node = np.repeat(np.asarray(m, np.int64), table.N)
    return _smallest(table.start, table.valid, u, per_node)


@order("reduced", kinds=BOTH, neighbours=param(1, Int(1), "m, the neighbours each node takes psi_l from per iteration, "
                                                  "chosen at random (all when it has <= m)", row=True, units="1"))
def reduced(x, op, *, neighbours):
    """Reduced-communication diffusion LMS (Arablouei, Werner, Dogancay & Huang 2015, "Analysis of a
    reduced-communication diffusion LMS algorithm", Signal Processing 117), ATC form:

        psi_k = w_k + mu_k sum_l c_lk u_l^T (d_l - u_l w_k)
        w_k   = a_kk psi_k + sum_{l in ``N_k \\ k``} a_lk [h_lk psi_l + (1 - h_lk) psi_k]

    h_{lk,i} = 1 for m neighbours of k drawn uniformly without replacement per node and iteration
    (all of them when ``|N_k| - 1 <= m``): the weights of the others go to a_kk, as for an inactive
    link. Unicast links carry psi_l on the m chosen links per node (M scalars each, 2M with psi^v);
    on broadcast links a sender transmits when at least one node chose it.

    Parameters
    ----------
    x : Estimates
        (w_{k,i-1}, v^g_{k,i-1}), each (B, N, M).
    op : Operators
        This iteration's operators (and ``op.draws``).
    neighbours : float or numpy.ndarray
        m (one value, or (B, 1) per row).

    Returns
    -------
    Estimates
        (w_{k,i}, v^g_{k,i}).
    """
    psi = op.adapt(x)
    keep = chosen_neighbours(_require_draws(op), op.table, _per_row(neighbours, psi.w.shape[0]))
    return _combine_links(op, psi, keep)


#: the single-neighbour rule's criteria
CRITERIA = ("random", "weight")


@order("single", kinds=BOTH, criterion=param("random", Choice(CRITERIA), "which neighbour each node consults per "
                                              "iteration: 'random' (uniform) or 'weight' (the largest a_lk)"))
def single(x, op, *, criterion):
    """Single-neighbour (single-link) diffusion: each node consults one neighbour per iteration
    (Zhao & Sayed, "Single-link diffusion strategies over adaptive networks", ICASSP 2012),

        w_k = a_kk psi_k + sum_{l in ``N_k \\ k``} a_lk [h_lk psi_l + (1 - h_lk) psi_k],   sum_l h_lk = 1

    A's weight a_lk on the consulted neighbour, the others' on psi_k. Criteria: 'random', a
    uniformly random neighbour (Zhao & Sayed's random-consultation baseline; the same draws as
    :func:`reduced` with m = 1, so the two are the same algorithm); 'weight', the neighbour with the
    largest a_lk (the first in table order on ties), a fixed choice that needs nothing from the
    neighbours. Zhao & Sayed's own informed selection is not reproduced here. Counts like
    :func:`reduced` with m = 1.

    Parameters
    ----------
    x : Estimates
        (w_{k,i-1}, v^g_{k,i-1}), each (B, N, M).
    op : Operators
        This iteration's operators (and ``op.draws``).
    criterion : str
        'random' or 'weight'.

    Returns
    -------
    Estimates
        (w_{k,i}, v^g_{k,i}).
    """
    psi = op.adapt(x)
    table = op.table
    if criterion == "weight":
        keep = _largest(table.start, table.valid, np.ascontiguousarray(op.a[1], dtype=float))
    else:
        keep = chosen_neighbours(_require_draws(op), table, np.ones(psi.w.shape[0]))
    return _combine_links(op, psi, keep)


# ----------------------------------------------------------------------------------------------
# event-triggered (censored) diffusion


def _censored_init(B, N, M, network, *, threshold):
    """Nothing sent yet: ``last`` (B, N, M), what each node last sent, and ``held`` (B, N, N, M),
    the copy node k holds of node l's last message (as it received it), both NaN.

    Parameters
    ----------
    B, N, M : int
        Rows, nodes and taps.
    network : object or None
        The static network (unused).
    threshold : float or numpy.ndarray
        The trigger's threshold (unused here).

    Returns
    -------
    dict
        ``last`` and ``held``.
    """
    return {"last": np.full((B, N, M), np.nan), "held": np.full((B, N, N, M), np.nan)}


@order("censored", kinds=BOTH, init=_censored_init,
       threshold=param(0.0, Real(0), "tau: node l sends psi_l only when ||psi_l - its last message||^2 > tau "
                       "(0: whenever psi_l changed)", row=True, units="estimate unit^2"))
def censored(x, op, *, threshold):
    """Event-triggered (censored, send-on-delta) ATC: node l broadcasts psi_l only when

        ||psi_l - s_l||^2 > tau     (s_l: its last message; always at its first iteration),

    and each receiver k combines with its copy of l's last message:

        w_k = a_kk psi_k + sum_{l in ``N_k \\ k``} a_lk s'_lk,   s'_lk = what k received at l's last message

    (psi_k in place of s'_lk when k has never heard l: a neighbour that joined since l's last
    message on a mobile network). The copy is per link and kept as received: through a noisy or
    quantised channel it carries the noise of the exchange it arrived in, until l sends again.
    tau = 0 is ATC (a node whose psi did not move sends nothing, and its neighbours' copies are
    psi itself); a large tau sends only at the first iteration, after which the nodes combine
    their psi with the neighbours' first messages. Counts M per sending node (+ psi^v's M per
    node on mobile networks, sent every iteration; v^g is combined as in ATC).

    Parameters
    ----------
    x : Estimates
        (w_{k,i-1}, v^g_{k,i-1}), each (B, N, M).
    op : Operators
        This iteration's operators; ``op.state``: ``last`` and ``held``.
    threshold : float or numpy.ndarray
        tau >= 0 (one value, or (B, 1) per row).

    Returns
    -------
    Estimates
        (w_{k,i}, v^g_{k,i}).
    """
    psi = op.adapt(x)
    B, N, M = psi.w.shape
    table = op.table
    sent = _sent(op, psi.w)
    last, held = op.state["last"], op.state["held"].copy()
    send = ~(sq_norm(sent - last) <= _per_row(threshold, B)[:, None])  # NaN (nothing sent yet): send
    got = op.receive(sent, "w")
    owner = np.repeat(np.arange(B * N), table.sizes)
    r, k, l = owner // N, owner % N, table.nbr % N
    arrived = table.valid & table.gather(send)
    held[r[arrived], k[arrived], l[arrived]] = got[arrived]
    copy = held[r, k, l]
    w = _weighted(op, psi.w, np.where(np.isnan(copy), table.own(psi.w), copy))
    op.state["last"] = np.where(send[..., None], sent, last)
    op.state["held"] = held
    if psi.vg is None:  # a silent node transmits nothing
        _count(op, table.restrict(table.gather(send)), w=M)
    else:  # every node sends psi^v, and psi when triggered
        _count(op, table, w=M * send, v=M)
    return Estimates(w, _combine_vg(op, psi.vg))
