"""The communication link: what a node receives of what its neighbours send, and what it costs
(docs/design.md, 'Imperfect and economical communication'; the scenario's ``[communication]``).

Every exchanged quantity passes through it: estimates (psi_l in ATC, w_l in CTA: ``"w"``), shared
data (d_l or q_l: ``"d"``; u_l: ``"u"``), the swarm's v_l and psi^v_l (``"v"``) and sigma^2-hat_l
(``"sigma"``). Per exchange, in this order:

- quantisation at the sender (``bits`` b >= 1): Q(x) = clip(Delta (floor(x / Delta) + 1/2),
  -range + Delta/2, range - Delta/2), Delta = 2 range / 2^b, once per sender (a broadcast: every
  receiver gets the same value); with subtractive dither, Q(x + delta) - delta, delta ~ U(-Delta/2,
  Delta/2) known to the receivers. A node's own term is never quantised;
- additive Gaussian noise on the link: x'_lk = Q(x_l) + n_lk, n_lk ~ N(0, sigma^2 I), independent
  per directed link, exchange, entry and iteration.

In a weighted sum, sum_l a_lk (x_l + n_lk) = sum_l a_lk x_l + (sigma^2 sum_l a_lk^2)^(1/2) z_k with
z_k ~ N(0, I): the channel draws that sum directly (one normal per node and entry instead of one per
link; the same distribution), and per-link values only where a rule needs them (a median, learned
weights, the noise on regressors).

Asynchrony (Zhao & Sayed 2015): node k adapts with mu_k b_k(i), b_k(i) ~ Bernoulli(step_activation);
each directed link l -> k is active with probability link_activation, an inactive link's a_lk and
c_lk moving to a_kk and c_kk (:func:`activate`).

The draws are counter-based (splitmix64, as :func:`~diffswarm.stages.faults.link_uniforms`): a
64-bit key per run, drawn from its input stream, hashed with the iteration, the exchange, the
quantity and the node (and link) identities. Every algorithm and point of a run sees the same
draws (common random numbers), and a run's draws do not depend on its batch.

Accounting (:class:`Traffic`): every exchange is counted as transmissions, scalars and bits, for
broadcast links (one transmission reaches every receiver) and unicast links (one per receiver).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from numba import njit, prange

from ..core.inputs import InputContext, purpose_of
from ..core.stage import writes
from .faults import _GOLD, _mix, _unit
from .weights import _keep_mass, no_neighbour_weights

#: the exchanged quantities and their stream tags
QUANTITIES = {"w": 1, "d": 2, "u": 3, "v": 4, "sigma": 5}
#: the bits of an unquantised scalar (IEEE double)
FLOAT_BITS = 64
_STEP_TAG, _LINK_TAG, _DITHER_TAG = 11, 12, 13


# ----------------------------------------------------------------------------------------------
# counter-based draws


@njit(cache=True, inline="always")
def _open_unit(h):
    """A uniform on (0, 1) (never 0 or 1) from 53 bits of a hash: the midpoints of 2^53 cells."""
    return ((h >> np.uint64(11)) + 0.5) * (1.0 / 9007199254740992.0)


@njit(cache=True, inline="always")
def ppnd16(p):
    """The standard normal quantile Phi^-1(p), p in (0, 1), to double precision (Wichura 1988, AS 241).

    One uniform per normal and no rejection, so a counter-based draw stays one hash per value.

    Parameters
    ----------
    p : float
        A probability in (0, 1).

    Returns
    -------
    float
        x with Phi(x) = p.
    """
    q = p - 0.5
    if abs(q) <= 0.425:
        r = 0.180625 - q * q
        return q * (((((((2.5090809287301226727e3 * r + 3.3430575583588128105e4) * r + 6.7265770927008700853e4) * r
                        + 4.5921953931549871457e4) * r + 1.3731693765509461125e4) * r + 1.9715909503065514427e3) * r
                     + 1.3314166789178437745e2) * r + 3.3871328727963666080e0) / \
            (((((((5.2264952788528545610e3 * r + 2.8729085735721942674e4) * r + 3.9307895800092710610e4) * r
                 + 2.1213794301586595867e4) * r + 5.3941960214247511077e3) * r + 6.8718700749205790830e2) * r
              + 4.2313330701600911252e1) * r + 1.0)
    r = p if q < 0 else 1.0 - p
    r = np.sqrt(-np.log(r))
    if r <= 5.0:
        r -= 1.6
        x = (((((((7.74545014278341407640e-4 * r + 2.27238449892691845833e-2) * r + 2.41780725177450611770e-1) * r
                 + 1.27045825245236838258e0) * r + 3.64784832476320460504e0) * r + 5.76949722146069140550e0) * r
              + 4.63033784615654529590e0) * r + 1.42343711074968357734e0) / \
            (((((((1.05075007164441684324e-9 * r + 5.47593808499534494600e-4) * r + 1.51986665636164571966e-2) * r
                 + 1.48103976427480074590e-1) * r + 6.89767334985100004550e-1) * r + 1.67638483018380384940e0) * r
              + 2.05319162663775882187e0) * r + 1.0)
    else:
        r -= 5.0
        x = (((((((2.01033439929228813265e-7 * r + 2.71155556874348757815e-5) * r + 1.24266094738807843860e-3) * r
                 + 2.65321895265761230930e-2) * r + 2.96560571828504891230e-1) * r + 1.78482653991729133580e0) * r
              + 5.46378491116411436990e0) * r + 6.65790464350110377720e0) / \
            (((((((2.04426310338993978564e-15 * r + 1.42151175831644588870e-7) * r + 1.84631831751005468180e-5) * r
                 + 7.86869131145613259100e-4) * r + 1.48753612908506148525e-2) * r + 1.36929880922735805310e-1) * r
              + 5.99832206555887937690e-1) * r + 1.0)
    return -x if q < 0 else x


@njit(parallel=True, cache=True, nogil=True)
def node_normals(key, base, N, M):
    """Standard normals (B, N, M), one per (row, node, entry): Phi^-1 of a uniform hashed from (key[r], base, k, m).

    Parameters
    ----------
    key : numpy.ndarray
        (B,) uint64 key of each row's run.
    base : numpy.uint64
        The draw's counter (iteration, exchange, quantity).
    N, M : int
        Nodes and entries.

    Returns
    -------
    numpy.ndarray
        (B, N, M) standard normals.
    """
    B = key.size
    out = np.empty((B, N, M))
    for t in prange(B * N):
        r = t // N
        k = t - r * N
        h0 = _mix(key[r] ^ _mix(base ^ _mix(np.uint64(k) * _GOLD)))
        for m in range(M):
            out[r, k, m] = ppnd16(_open_unit(_mix(h0 ^ np.uint64(m + 1))))
    return out


@njit(parallel=True, cache=True, nogil=True)
def slot_normals(start, nbr, N, key, base, M):
    """Standard normals (L, M), one per directed link l -> k (slot s of k with neighbour l) and entry,
    Phi^-1 of a uniform hashed from (key[r], base, k, l, m).

    Parameters
    ----------
    start : numpy.ndarray
        (B*N + 1,) int64 row offsets of the table.
    nbr : numpy.ndarray
        (L,) int64 flat row r N + l of each slot's neighbour.
    N : int
        Nodes per row.
    key : numpy.ndarray
        (B,) uint64 key of each row's run.
    base : numpy.uint64
        The draw's counter.
    M : int
        Entries per link.

    Returns
    -------
    numpy.ndarray
        (L, M) standard normals.
    """
    out = np.empty((nbr.size, M))
    for t in prange(start.size - 1):
        r = t // N
        k = t - r * N
        for s in range(start[t], start[t + 1]):
            l = nbr[s] - r * N
            h0 = _mix(key[r] ^ _mix(base ^ _mix(np.uint64(k) * _GOLD + np.uint64(l) + np.uint64(1))))
            for m in range(M):
                out[s, m] = ppnd16(_open_unit(_mix(h0 ^ np.uint64(m + 1))))
    return out


@njit(parallel=True, cache=True, nogil=True)
def node_uniforms(key, base, N, M):
    """Uniforms on [0, 1) (B, N, M) from (key[r], base, k, m).

    Parameters
    ----------
    key : numpy.ndarray
        (B,) uint64 key of each row's run.
    base : numpy.uint64
        The draw's counter.
    N, M : int
        Nodes and entries.

    Returns
    -------
    numpy.ndarray
        (B, N, M) uniforms.
    """
    B = key.size
    out = np.empty((B, N, M))
    for t in prange(B * N):
        r = t // N
        k = t - r * N
        h0 = _mix(key[r] ^ _mix(base ^ _mix(np.uint64(k) * _GOLD)))
        for m in range(M):
            out[r, k, m] = _unit(_mix(h0 ^ np.uint64(m + 1)))
    return out


@njit(parallel=True, cache=True, nogil=True)
def slot_uniforms(start, nbr, N, key, base):
    """Uniforms on [0, 1) (L,), one per directed link l -> k (not symmetric: k -> l draws its own).

    Parameters
    ----------
    start : numpy.ndarray
        (B*N + 1,) int64 row offsets of the table.
    nbr : numpy.ndarray
        (L,) int64 flat row of each slot's neighbour.
    N : int
        Nodes per row.
    key : numpy.ndarray
        (B,) uint64 key of each row's run.
    base : numpy.uint64
        The draw's counter.

    Returns
    -------
    numpy.ndarray
        (L,) uniforms.
    """
    out = np.empty(nbr.size)
    for t in prange(start.size - 1):
        r = t // N
        k = t - r * N
        for s in range(start[t], start[t + 1]):
            l = nbr[s] - r * N
            out[s] = _unit(_mix(key[r] ^ _mix(base ^ _mix(np.uint64(k) * _GOLD + np.uint64(l) + np.uint64(1)))))
    return out


#: tags live in [0, TAGS): the channel's 1-37 and 209-213, the orders' own (stages/draws.py) 48-50
TAGS = 1024


def _counter(i: int, exchange: int, tag: int) -> np.uint64:
    """The draw counter of (iteration, exchange < 1024, quantity tag < :data:`TAGS`)."""
    if not (0 <= tag < TAGS and 0 <= exchange < 1024):
        raise ValueError(f"draw counter: tag {tag} or exchange {exchange} out of range")
    return np.uint64(((int(i) * 1024 + int(exchange)) * TAGS + int(tag)) & 0xFFFFFFFFFFFFFFFF)


# ----------------------------------------------------------------------------------------------
# quantisation


def quantise(x, delta, limit):
    """Q(x) = clip(Delta (floor(x / Delta) + 1/2), -range + Delta/2, range - Delta/2), a uniform
    mid-rise quantiser of 2^b levels on [-range, range] (Delta = 2 range / 2^b); Delta = 0: x.

    Parameters
    ----------
    x : numpy.ndarray
        (B, ...) values.
    delta : numpy.ndarray
        (B,) the step Delta of each row (0: no quantisation).
    limit : numpy.ndarray
        (B,) the range of each row.

    Returns
    -------
    numpy.ndarray
        The quantised values.
    """
    shape = (-1,) + (1,) * (np.ndim(x) - 1)
    d, r = np.reshape(delta, shape), np.reshape(limit, shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        q = np.clip(d * (np.floor(x / np.where(d > 0, d, 1.0)) + 0.5), -r + d / 2, r - d / 2)
    return np.where(d > 0, q, x)


def step(bits, limit):
    """Delta = 2 range / 2^b (0 where b = 0: no quantisation).

    Parameters
    ----------
    bits : numpy.ndarray
        (B,) bits per scalar.
    limit : numpy.ndarray
        (B,) ranges.

    Returns
    -------
    numpy.ndarray
        (B,) steps Delta.
    """
    bits = np.asarray(bits, float)
    return np.where(bits > 0, 2.0 * np.asarray(limit, float) / np.exp2(bits), 0.0)


# ----------------------------------------------------------------------------------------------
# the iteration's link


@dataclass(frozen=True)
class Link:
    """This iteration's channel for a batch's rows (see the module docstring); None in a field: off.

    Parameters
    ----------
    key : numpy.ndarray
        (B,) uint64 key of each row's run.
    i : int
        The iteration.
    noise : dict
        quantity -> (B,) variance per row (quantities whose noise is 0 on every row are left out).
    delta, limit : numpy.ndarray or None
        (B,) quantiser step Delta (0: not quantised) and range; None: no row quantises.
    dither : bool
        Subtractive dither.
    step_on : numpy.ndarray or None
        (B, N) bool, the nodes that adapt this iteration (None: all).
    link_p : numpy.ndarray or None
        (B,) link activation probability (None: every link active).
    bits : numpy.ndarray
        (B,) bits per quantised scalar (64 where a row does not quantise), for the accounting.
    quantised : tuple of str
        The quantities the quantiser acts on (the others travel as 64-bit floats).
    """

    key: np.ndarray
    i: int
    noise: dict = field(default_factory=dict)
    delta: np.ndarray | None = None
    limit: np.ndarray | None = None
    dither: bool = False
    step_on: np.ndarray | None = None
    link_p: np.ndarray | None = None
    bits: np.ndarray | None = None
    quantised: tuple = ("w",)

    def select(self, rows) -> Link:
        """The link of some batch rows (a slice or an index array).

        Parameters
        ----------
        rows : slice or numpy.ndarray
            The rows.

        Returns
        -------
        Link
        """
        pick = lambda a: None if a is None else a[rows]  # noqa: E731
        return replace(self, key=self.key[rows], noise={q: v[rows] for q, v in self.noise.items()}, delta=pick(self.delta),
                       limit=pick(self.limit), step_on=pick(self.step_on), link_p=pick(self.link_p), bits=pick(self.bits))

    def touches(self, quantity: str) -> bool:
        """Does the link change ``quantity`` on some row (noise on it or quantisation)?

        Parameters
        ----------
        quantity : str
            A key of :data:`QUANTITIES`.

        Returns
        -------
        bool
        """
        return quantity in self.noise or self.quantises(quantity)

    def quantises(self, quantity: str) -> bool:
        """Does some row quantise ``quantity``?

        Parameters
        ----------
        quantity : str
            A key of :data:`QUANTITIES`.

        Returns
        -------
        bool
        """
        return self.delta is not None and quantity in self.quantised

    def width(self, quantity: str) -> np.ndarray:
        """(B,) bits per scalar of ``quantity`` on each row: b where it is quantised, 64 otherwise.

        Parameters
        ----------
        quantity : str
            A key of :data:`QUANTITIES`.

        Returns
        -------
        numpy.ndarray
        """
        if not self.quantises(quantity):
            return np.full(len(self.key), float(FLOAT_BITS))
        return self.bits

    def send(self, values, quantity: str, exchange: int):
        """What the senders put on the air: Q(values) (sender-level; ``values`` unchanged without bits).

        With dither, Q(x + delta) - delta: the receivers know delta (drawn from the run's key).

        Parameters
        ----------
        values : numpy.ndarray
            (B, N, ...) the senders' values.
        quantity : str
            A key of :data:`QUANTITIES`.
        exchange : int
            The exchange's number in this iteration.

        Returns
        -------
        numpy.ndarray
            (B, N, ...) the values as received before the link's noise.
        """
        if not self.quantises(quantity):
            return values
        if not self.dither:
            return quantise(values, self.delta, self.limit)
        B, N = values.shape[:2]
        M = int(np.prod(values.shape[2:], dtype=np.int64))
        u = node_uniforms(self.key, _counter(self.i, exchange, QUANTITIES[quantity] + 16 * _DITHER_TAG), N, M)
        dith = (u - 0.5).reshape(values.shape) * self.delta.reshape((-1,) + (1,) * (values.ndim - 1))
        return quantise(values + dith, self.delta, self.limit) - dith

    def noise_sum(self, table, weights, quantity: str, exchange: int, M: int, norm=None):
        """(sigma^2 sum_{l in N_k} w_lk^2)^(1/2) z_k (B, N, M): the link noise of a weighted sum, drawn as one
        normal per node and entry (None when the quantity is noiseless).

        Parameters
        ----------
        table : Table
            The neighbourhoods of the sum.
        weights : numpy.ndarray
            (L,) the sum's weights on the slots.
        quantity : str
            A key of :data:`QUANTITIES`.
        exchange : int
            The exchange's number.
        M : int
            Entries.
        norm : numpy.ndarray, optional
            (B, N) (sum_l w_lk^2)^(1/2) if already known (:func:`weight_norm`).

        Returns
        -------
        numpy.ndarray or None
            (B, N, M), or None.
        """
        var = self.noise.get(quantity)
        if var is None or no_neighbour_weights(weights):
            return None
        norm = weight_norm(table, weights) if norm is None else norm
        z = node_normals(self.key, _counter(self.i, exchange, QUANTITIES[quantity]), table.N, M)
        return (np.sqrt(var)[:, None] * norm)[..., None] * z

    def receive(self, sent, table, quantity: str, exchange: int):
        """What each slot's receiver gets (L, ...): sent_l (already through :meth:`send`) plus the
        link's own noise n_lk.

        Parameters
        ----------
        sent : numpy.ndarray
            (B, N, ...) the senders' values on the air.
        table : Table
            The neighbourhoods (slot s of k: the link from its neighbour l).
        quantity : str
            A key of :data:`QUANTITIES`.
        exchange : int
            The exchange's number.

        Returns
        -------
        numpy.ndarray
            (L, ...) per-slot received values.
        """
        got = table.gather(sent)
        var = self.noise.get(quantity)
        if var is None:
            return got
        shape = got.shape
        M = int(np.prod(shape[1:], dtype=np.int64))
        z = slot_normals(table.start, table.nbr, table.N, self.key, _counter(self.i, exchange, QUANTITIES[quantity] + 32), M)
        return got + (np.sqrt(table.of_rows(var))[:, None] * z).reshape(shape)


def weight_norm(table, weights) -> np.ndarray:
    """(sum_{l in N_k} w_lk^2)^(1/2) per node (B, N): the scale of the link noise in a weighted sum.

    Parameters
    ----------
    table : Table
        The neighbourhoods.
    weights : numpy.ndarray
        (L,) weights on the slots.

    Returns
    -------
    numpy.ndarray
        (B, N).
    """
    return _norms(table.start, table.valid, np.ascontiguousarray(weights, dtype=np.float64)).reshape(table.B, table.N)


@njit(cache=True, nogil=True)
def _norms(start, valid, w):
    """(sum over the used slots of each flat row of w_s^2)^(1/2), one pass."""
    out = np.zeros(start.size - 1)
    for b in range(start.size - 1):
        acc = 0.0
        for s in range(start[b], start[b + 1]):
            if valid[s]:
                acc += w[s] * w[s]
        out[b] = np.sqrt(acc)
    return out


def indexed(own, received, table, per_slot: bool | None = None):
    """(values, start, nbr', valid) for the compiled kernels, which read ``values[b]`` for row b's own
    term and ``values[nbr[s]]`` on slot s: the rows' own values followed by what the slots receive.

    Parameters
    ----------
    own : numpy.ndarray
        (B*N, ...) the rows' own (exact) values.
    received : numpy.ndarray
        (L, ...) per-slot received values, or (B*N, ...) per-sender values on the air (quantised).
    table : Table
        The neighbourhoods.
    per_slot : bool, optional
        Whether ``received`` is per slot (None: decided by its length; an error when it is both).

    Returns
    -------
    tuple
        ``(values (B*N + len(received), ...), start, nbr', valid)``.
    """
    BN, L = own.shape[0], table.n_slots
    if per_slot is None:
        if L == BN:
            raise ValueError("indexed: a table with as many slots as rows needs per_slot=True or False")
        per_slot = received.shape[0] == L
    if received.shape[0] != (L if per_slot else BN):
        raise ValueError(f"received values must be per slot ({L}) or per sender ({BN}), got {received.shape[0]}")
    values = np.ascontiguousarray(np.concatenate([own, received]))
    index = BN + np.arange(L, dtype=np.int64) if per_slot else table.nbr + BN
    return values, table.start, index, table.valid


# ----------------------------------------------------------------------------------------------
# accounting


#: what :class:`Traffic` counts, per row and iteration
TRAFFIC = ("transmissions_broadcast", "transmissions_unicast", "scalars_broadcast", "scalars_unicast",
           "bits_broadcast", "bits_unicast", "messages_lost")
#: what each count means (the Dataset's long names)
TRAFFIC_DOCS = {
    "transmissions_broadcast": "transmissions per iteration on broadcast links: one per sender and exchange, heard by all its receivers",
    "transmissions_unicast": "transmissions per iteration on unicast links: one per receiver (directed link) and exchange",
    "scalars_broadcast": "scalars sent per iteration on broadcast links (each transmission's payload once)",
    "scalars_unicast": "scalars sent per iteration on unicast links (each payload once per receiver; `messages` on mobile networks)",
    "bits_broadcast": "bits sent per iteration on broadcast links: scalars x bits per scalar (64 unquantised)",
    "bits_unicast": "bits sent per iteration on unicast links: scalars x bits per scalar (64 unquantised)",
    "messages_lost": "messages lost per iteration on links that are down (faults.p_link): directed links down between "
                     "live nodes x the exchanges of the iteration over links (not counted in the transmissions; it "
                     "assumes each exchange would use every link, so it over-counts the schemes that use some)",
}


class Traffic:
    """Counts of one iteration's exchanges, per batch row (B,) (see :data:`TRAFFIC`).

    An exchange of ``s`` scalars per sender over a table: unicast, one transmission per used slot
    (directed link) and s scalars each; broadcast, one transmission per sender that has at least
    one receiver. Bits: each scalar's width (64 unquantised, b quantised; :meth:`Link.width`).

    Parameters
    ----------
    B : int
        Batch rows.
    """

    def __init__(self, B: int):
        self.B = B
        self.counts = {k: np.zeros(B) for k in TRAFFIC}
        self.exchanges = np.zeros(B)  # exchanges over links this iteration (each is lost on a link that is down)

    def exchange(self, table, scalars, bits=None, heard=None, totals=None) -> None:
        """Count one exchange over ``table`` of ``scalars`` per sender (a number, or (B, N) per sender).

        Parameters
        ----------
        table : Table
            Who hears whom (slot s of k: k receives from its neighbour l).
        scalars : float or numpy.ndarray
            Scalars each sender sends (a number, or (B, N)).
        bits : float or numpy.ndarray, optional
            Bits each sender sends ((B, N), (B, 1) or a number); None: 64 per scalar.
        heard : numpy.ndarray, optional
            (B, N) receivers of each sender, when not all of the table's (None: ``table.heard``).
        totals : tuple, optional
            ((B,), (B,)) unicast receptions and broadcast senders, when not all of the table's
            (None: ``table.totals``); for a payload the same at every sender of a row.
        """
        if np.ndim(scalars) == 0 and float(scalars) == 0:
            return
        if heard is None and np.shape(scalars) in ((table.B, 1), (table.B,)):  # one payload per row
            scalars = np.reshape(np.asarray(scalars, float), (-1,))
            if not scalars.any():
                return
            n_u, n_b = table.totals if totals is None else totals
            n_u, n_b = np.where(scalars > 0, n_u, 0), np.where(scalars > 0, n_b, 0)
        elif heard is None and np.ndim(scalars) == 0:
            # cached per table (one pass, no (B, N) array): an iteration's exchanges share it
            n_u, n_b = table.totals if totals is None else totals
        else:
            heard = table.heard if heard is None else heard
            if np.ndim(scalars):  # a sender with nothing to send makes no transmission
                heard = np.where(np.broadcast_to(np.asarray(scalars) > 0, heard.shape), heard, 0)
            n_u, n_b = heard.sum(axis=1), (heard > 0).sum(axis=1)
        sends = None
        self.exchanges += n_u > 0
        c = self.counts
        c["transmissions_unicast"] += n_u
        c["transmissions_broadcast"] += n_b
        if np.ndim(scalars) == 0:  # the same payload from every sender: no (B, N) products
            su, sb = n_u * float(scalars), n_b * float(scalars)
        elif np.ndim(scalars) == 1:
            su, sb = n_u * scalars, n_b * scalars
        else:
            per = np.broadcast_to(np.asarray(scalars, float), heard.shape)
            sends = heard > 0
            su, sb = (heard * per).sum(axis=1), (sends * per).sum(axis=1)
        c["scalars_unicast"] += su
        c["scalars_broadcast"] += sb
        if bits is None:
            bu, bb = FLOAT_BITS * su, FLOAT_BITS * sb
        elif np.ndim(bits) < 2 or np.shape(bits)[1] == 1:  # one message size per row
            b = np.reshape(np.asarray(bits, float), (-1,)) if np.ndim(bits) else float(bits)
            bu, bb = n_u * b, n_b * b
        else:  # bits per sender
            heard = table.heard if heard is None else heard
            sends = heard > 0 if sends is None else sends
            bu, bb = (heard * bits).sum(axis=1), (sends * bits).sum(axis=1)
        c["bits_unicast"] += bu
        c["bits_broadcast"] += bb

    def direct(self, transmissions_broadcast, transmissions_unicast, scalars_broadcast, scalars_unicast,
               bits_broadcast=None, bits_unicast=None) -> None:
        """Count transmissions that are not over a table (a fusion centre's, the incremental cycle's), each (B,).

        Parameters
        ----------
        transmissions_broadcast, transmissions_unicast, scalars_broadcast, scalars_unicast : numpy.ndarray
            (B,) counts to add.
        bits_broadcast, bits_unicast : numpy.ndarray, optional
            (B,) bits to add (None: 64 per scalar).
        """
        c = self.counts
        c["transmissions_broadcast"] += transmissions_broadcast
        c["transmissions_unicast"] += transmissions_unicast
        c["scalars_broadcast"] += scalars_broadcast
        c["scalars_unicast"] += scalars_unicast
        c["bits_broadcast"] += scalars_broadcast * FLOAT_BITS if bits_broadcast is None else bits_broadcast
        c["bits_unicast"] += scalars_unicast * FLOAT_BITS if bits_unicast is None else bits_unicast


def message_bits(channel, B: int, **scalars) -> np.ndarray | None:
    """(B, 1) bits of a message of ``quantity=scalars`` per sender under ``channel`` (None: 64 per scalar).

    Parameters
    ----------
    channel : Link or None
        The iteration's link.
    B : int
        Rows.
    **scalars
        Scalars per sender of each quantity, e.g. ``w=M, v=M``.

    Returns
    -------
    numpy.ndarray or None
    """
    if channel is None:
        return None
    return sum(np.asarray(n, float) * channel.width(q)[:, None] for q, n in scalars.items())


def with_losses(counts: dict, exchanges, links_down) -> dict:
    """The counts with ``messages_lost`` = links down x exchanges per row (unchanged without a link model).

    Parameters
    ----------
    counts : dict
        name -> (B,) counts of :data:`TRAFFIC`.
    exchanges : numpy.ndarray
        (B,) exchanges over links in the iteration.
    links_down : numpy.ndarray or None
        (B,) directed links down between live nodes.

    Returns
    -------
    dict
    """
    if links_down is None:
        return counts
    return {**counts, "messages_lost": counts["messages_lost"] + exchanges * links_down}


def merge_traffic(parts, B: int) -> dict:
    """One iteration's counts of the whole batch from the row groups' [(rows, Traffic)].

    Parameters
    ----------
    parts : list of tuple
        (rows, Traffic) per group.
    B : int
        Batch rows.

    Returns
    -------
    counts : dict
        name -> (B,) counts.
    exchanges : numpy.ndarray
        (B,) exchanges over links.
    """
    out = {k: np.zeros(B) for k in TRAFFIC}
    ex = np.zeros(B)
    for rows, t in parts:
        for k in TRAFFIC:
            out[k][rows] = t.counts[k]
        ex[rows] = t.exchanges
    return out, ex


# ----------------------------------------------------------------------------------------------
# the stages


def spec_from_config(section, params: dict) -> dict | None:
    """The channel's settings from a scenario's [communication] section and the batch's per-row
    values; None when every row's links are perfect and synchronous (no stage runs).

    Parameters
    ----------
    section : CommunicationSection
        The scenario's section (first point).
    params : dict
        The batch's per-row values (``Batch.params``).

    Returns
    -------
    dict or None
        Keyword arguments of :func:`link`.
    """
    names = [q for q in QUANTITIES if f"noise_{q}" in params]
    noise = {q: np.asarray(params[f"noise_{q}"], float) for q in names if (np.asarray(params[f"noise_{q}"]) > 0).any()}
    bits = np.asarray(params["bits"], float)
    quantised = bool((bits > 0).any())
    step_p, link_p = np.asarray(params["step_activation"], float), np.asarray(params["link_activation"], float)
    if not noise and not quantised and (step_p == 1).all() and (link_p == 1).all():
        return None
    return {"noise": noise, "bits": bits if quantised else None, "limit": np.asarray(params["range"], float) if quantised else None,
            "dither": bool(section.dither), "step_p": None if (step_p == 1).all() else step_p,
            "link_p": None if (link_p == 1).all() else link_p, "quantised": tuple(section.quantise)}


@writes('channel', 'memory')
def link(i, rows, w, memory, *, noise, bits, limit, dither, step_p, link_p, quantised=("w",)):
    """The iteration's :class:`Link`: the run keys, the noise variances, the quantiser and which
    nodes adapt (b_k(i) ~ Bernoulli(step_activation)).

    Parameters
    ----------
    i : int
        The iteration.
    rows : Rows
        Who each batch row is (point, algorithm, run).
    w : numpy.ndarray
        (B, N, M) estimates (for N).
    memory : dict or None
        The stage's memory (the run keys).
    noise : dict
        quantity -> (B,) variances.
    bits, limit : numpy.ndarray or None
        (B,) bits per scalar and quantiser ranges (None: no quantisation).
    dither : bool
        Subtractive dither.
    step_p, link_p : numpy.ndarray or None
        (B,) activation probabilities of steps and links (None: always active).
    quantised : tuple of str, optional
        The quantities ``bits`` quantises.

    Returns
    -------
    dict
        ``channel``: the Link; ``memory``: the stage's memory.
    """
    memory = {} if memory is None else memory
    key = memory.get("key")
    if key is None:
        ctx = InputContext(rows, w.shape[1], w.shape[2], memory, purpose_of("communication"))
        key = memory["key"] = ctx.per_run(lambda g: g.integers(0, 2**63, dtype=np.uint64))
    N = w.shape[1]
    step_on = None
    if step_p is not None:
        step_on = node_uniforms(key, _counter(i, 0, _STEP_TAG), N, 1)[..., 0] < step_p[:, None]
    delta = None if bits is None else step(bits, limit)
    sent_bits = np.full(len(key), float(FLOAT_BITS)) if bits is None else np.where(bits > 0, bits, FLOAT_BITS)
    return {"channel": Link(key, i, noise, delta, limit, dither, step_on, link_p, sent_bits, tuple(quantised)),
            "memory": memory}


@writes('table', 'a', 'c')
def activate(table, a, c, channel):
    """Asynchronous links: each directed link l -> k is active with probability link_activation
    this iteration; an inactive one leaves the table and its weights go to the node itself:

        a_kk <- a_kk + sum_{l: l -> k inactive} a_lk,  a_lk <- 0   (likewise c)

    Parameters
    ----------
    table : Table
        This iteration's combining neighbourhoods.
    a, c : tuple or None
        (self (B, N), slots (L,)) weights of A and C (a None: learned in the combine step).
    channel : Link or None
        The iteration's link (None, or no link activation: nothing changes).

    Returns
    -------
    dict
        ``table``, ``a``, ``c``.
    """
    if channel is None or channel.link_p is None:
        return {"table": table, "a": a, "c": c}
    u = slot_uniforms(table.start, table.nbr, table.N, channel.key, _counter(channel.i, 0, _LINK_TAG))
    active = table.restrict(u < table.of_rows(channel.link_p))
    moved = lambda wts: None if wts is None else (wts if no_neighbour_weights(wts[1]) else _keep_mass(wts, active))  # noqa: E731
    return {"table": active, "a": moved(a), "c": moved(c)}


def stages(section, params: dict) -> tuple:
    """The channel's stages for a scenario: ``first`` (the iteration's :func:`link`, before the
    neighbourhoods) and ``after_weights`` (:func:`activate`, when links activate at random); both
    empty when its links are perfect and synchronous.

    Parameters
    ----------
    section : CommunicationSection
        The scenario's [communication] section.
    params : dict
        The batch's per-row values.

    Returns
    -------
    first, after_weights : tuple of Stage
    """
    from ..core.stage import stage as bind

    spec = spec_from_config(section, params)
    if spec is None:
        return (), ()
    return (bind(link, keeps="memory of communication", **spec),), ((bind(activate),) if spec["link_p"] is not None else ())
