"""Recording: per-row metrics of an iteration, the curves they fill, and the divergence guard.

A composition names its metrics function ``(ns) -> {name: (B,) values}``; the engine stores them in
:class:`Curves` (point, algorithm, run, iteration), NaN where nothing was computed, and checks the
guard metrics first (:func:`guard`): a NaN or inf there marks the row as diverged at that
iteration. A diverged row stops alone: its curves are +inf from then on, and every other row
runs to the end.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .vec import sq_norm


class Curves:
    """Per-run scalar curves: ``values[name]`` of shape (P, A, runs, T), and ``diverged_at`` (P, A, runs),
    the iteration at which each row diverged (-1: it did not).

    Parameters
    ----------
    names : iterable of str
        The metric names.
    P, A, n_runs, T : int
        Points, algorithms, runs and recorded iterations.
    """

    def __init__(self, names, P: int, A: int, n_runs: int, T: int):
        self.values = {n: np.full((P, A, n_runs, T), np.nan) for n in names}
        self.diverged_at = np.full((P, A, n_runs), -1, np.int64)

    def store(self, metrics: dict, i: int, runs: slice, P: int, A: int):
        """Store one iteration's metrics of a chunk of runs (names starting with '_' are skipped).

        Parameters
        ----------
        metrics : dict
            name -> (B,) values, B = P A (chunk runs), rows in batch order.
        i : int
            The recorded iteration index.
        runs : slice
            The chunk's positions on the run axis.
        P, A : int
            Points and algorithms of the batch.
        """
        for name, v in metrics.items():
            if not name.startswith("_"):
                self.values[name][:, :, runs, i] = v.reshape(P, A, -1)

    def store_divergence(self, at: np.ndarray, runs: slice, P: int, A: int):
        """Record the rows' divergence iterations (B,) (-1: none) of a chunk of runs.

        Parameters
        ----------
        at : numpy.ndarray
            (B,) int divergence iteration of each row, -1 where none.
        runs : slice
            The chunk's positions on the run axis.
        P, A : int
            Points and algorithms of the batch.
        """
        self.diverged_at[:, :, runs] = at.reshape(P, A, -1)


#: a metrics entry (B,) bool: the rows whose guard metrics are defined (a row with no live honest
#: node has NaN metrics without having diverged)
DEFINED = "_defined"


def guard(metrics: dict, names, limit=None) -> tuple:
    """The rows whose guard metrics say they diverged at this iteration.

    Parameters
    ----------
    metrics : dict
        This iteration's per-row metrics (B,); ``metrics[DEFINED]`` marks the rows whose guard
        metrics are defined (a row with no live honest node has NaN metrics without diverging).
    names : tuple
        The guard metrics: a NaN or inf in any of them is divergence.
    limit : (B,) array, optional
        The first guard metric passing it is divergence too (``simulation.divergence_factor``).

    Returns
    -------
    (bad, blown) : two (B,) bool arrays
        The diverged rows, and those of them that passed ``limit`` with finite values.
    """
    ok = np.isfinite(metrics[names[0]])
    for n in names[1:]:
        ok &= np.isfinite(metrics[n])
    blown = np.zeros_like(ok)
    if limit is not None:
        with np.errstate(invalid="ignore"):
            blown = ok & (metrics[names[0]] > limit)
        ok &= ~blown
    if DEFINED in metrics:
        ok |= ~metrics[DEFINED]
    return ~ok, blown


def estimate_msd(w, w_o, counted=None) -> np.ndarray:
    """(1/N) sum_k ||w°(i) - w_{k,i}||^2 per row (model.md 3.0), w_o (B, M), or (1/N) sum_k
    ||w°_k - w_{k,i}||^2 with each node's own w°_k (B, N, M) (multitask data); with ``counted``
    (B, N) the mean over those nodes only (NaN where none).

    Parameters
    ----------
    w : numpy.ndarray
        (B, N, M) estimates w_{k,i}.
    w_o : numpy.ndarray
        (B, M) target w°(i), or (B, N, M) each node's own.
    counted : numpy.ndarray, optional
        (B, N) bool, the nodes to average over (default: all N).

    Returns
    -------
    numpy.ndarray
        (B,) network MSD estimate of this iteration.
    """
    e = sq_norm((w_o if w_o.ndim == 3 else w_o[:, None, :]) - w)
    if counted is None:
        return e.mean(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counted, e, 0.0).sum(axis=1) / counted.sum(axis=1)


@njit(parallel=True, cache=True, nogil=True)
def largest_component(start, nbr, valid, alive, symmetric=False):
    """Per row: the largest connected component of the live nodes over a table's links, as a
    fraction of the live nodes (union-find; NaN with no live node). start, nbr, valid: the table's
    CSR arrays (:meth:`~diffswarm.stages.neighbors.Table.csr`); alive (B, N). A ``symmetric``
    table lists each link twice, so only the links to higher indices are joined.

    Parameters
    ----------
    start : numpy.ndarray
        (B*N + 1,) row starts of the table's slots.
    nbr : numpy.ndarray
        (L,) flat neighbour index b*N + l of each slot.
    valid : numpy.ndarray
        (L,) bool, the slots that hold a link.
    alive : numpy.ndarray
        (B, N) bool, the live nodes.
    symmetric : bool, optional
        The table lists each undirected link twice.

    Returns
    -------
    numpy.ndarray
        (B,) size of the largest component / number of live nodes.
    """
    B, N = alive.shape
    out = np.empty(B)
    for b in prange(B):
        parent = np.arange(N)
        for k in range(N):
            if not alive[b, k]:
                continue
            for s in range(start[b * N + k], start[b * N + k + 1]):
                l = nbr[s] - b * N
                if valid[s] and (l > k or not symmetric):
                    rk, rl = _root(parent, k), _root(parent, l)
                    if rk != rl:
                        parent[max(rk, rl)] = min(rk, rl)
        size = np.zeros(N, np.int64)
        live = 0
        for k in range(N):
            if alive[b, k]:
                live += 1
                size[_root(parent, k)] += 1
        out[b] = size.max() / live if live > 0 else np.nan
    return out


@njit(cache=True, inline="always")
def _root(parent, k):
    """The root of k's tree, halving the path on the way."""
    while parent[k] != k:
        parent[k] = parent[parent[k]]
        k = parent[k]
    return k


def swarm_metrics(w, w_o, x, v, vg, mu, n_comb, dist, start, counted, v_o):
    """Per-row metrics of a mobile network, one pass (model.md 1.5, 2.2 step 9), over the n nodes
    that ``counted`` (B, N) marks (live and honest; all of them when nothing fails), in columns::

        0 msd = (1/n) sum_k ||w°(i) - w_k||^2   1 mean mu_k        2 mean (|N_k| - 1)   3 sum over all N of (|N_k| - 1)
        4 ||x-bar - w°(i)||                      5 ||v-bar||        6 mean ||v_k||       7 min dist over all (+inf: none)
        8 (1/n) sum_k ||v-bar - v^g_k||^2        9 (1/n) sum_k ||v-bar - v_k||^2
        10 lag = (w°(i) - x-bar) . v° / ||v°||^2 (time the target needs to cover the along-track gap;
           NaN when it stands still)            11 n

    x-bar, v-bar: means over the counted nodes. Arrays (B, N, M) / (B, N) / w_o, v_o (B, M); dist
    (L,) per slot of a table with row starts ``start`` (B*N + 1,).

    With several targets, w_o and v_o are each node's own target w°_k(i) and its velocity
    (B, N, M): the msd is (1/n) sum_k ||w°_k(i) - w_k||^2, and w°(i), v° in columns 4 and 10 are
    the means of the counted nodes' own targets (with one target, exactly the target).

    Parameters
    ----------
    w : numpy.ndarray
        (B, N, M) estimates w_{k,i}.
    w_o : numpy.ndarray
        (B, M) target w°(i), or (B, N, M) each node's own target.
    x : numpy.ndarray
        (B, N, M) positions x_{k,i}.
    v : numpy.ndarray
        (B, N, M) velocities v_k.
    vg : numpy.ndarray
        (B, N, M) centre-of-gravity velocity estimates v^g_k.
    mu : numpy.ndarray
        (B, N) step sizes mu_{k,i}.
    n_comb : numpy.ndarray
        (B, N) ``|N_k| - 1``, the neighbours each node combined.
    dist : numpy.ndarray
        (L,) neighbour distance of each table slot.
    start : numpy.ndarray
        (B*N + 1,) row starts of the table.
    counted : numpy.ndarray
        (B, N) bool, the nodes the means run over.
    v_o : numpy.ndarray
        (B, M) target velocity v°, or (B, N, M) each node's own target's.

    Returns
    -------
    numpy.ndarray
        (B, 12) the metrics, columns as listed above.
    """
    if w_o.ndim == 2:  # one target: a (B, 1, M) view, the same arithmetic as before
        w_o, v_o = w_o[:, None, :], v_o[:, None, :]
    return _swarm_metrics(w, w_o, x, v, vg, mu, n_comb, dist, start, counted, v_o)


@njit(parallel=True, cache=True, nogil=True, error_model="numpy")
def _swarm_metrics(w, w_o, x, v, vg, mu, n_comb, dist, start, counted, v_o):
    """:func:`swarm_metrics` with w_o, v_o (B, K, M), K = 1 (one target) or N (each node's own)."""
    B, N, M = x.shape
    per_node = w_o.shape[1] > 1
    out = np.empty((B, 12))
    for r in prange(B):
        vbar = np.zeros(M)
        xbar = np.zeros(M)
        tbar = np.zeros(M)
        tvbar = np.zeros(M)
        msd = 0.0
        smu = 0.0
        links = 0.0
        all_links = 0.0
        speed = 0.0
        n = 0
        for k in range(N):
            all_links += n_comb[r, k]
            if not counted[r, k]:
                continue
            n += 1
            s = 0.0
            sp = 0.0
            t = k if per_node else 0
            for m in range(M):
                e = w_o[r, t, m] - w[r, k, m]
                s += e * e
                sp += v[r, k, m] * v[r, k, m]
                vbar[m] += v[r, k, m]
                xbar[m] += x[r, k, m]
                if per_node:
                    tbar[m] += w_o[r, k, m]
                    tvbar[m] += v_o[r, k, m]
            msd += s
            speed += np.sqrt(sp)
            smu += mu[r, k]
            links += n_comb[r, k]
        cd = 0.0
        cs = 0.0
        along = 0.0
        vo2 = 0.0
        for m in range(M):
            vbar[m] /= n
            wo = tbar[m] / n if per_node else w_o[r, 0, m]
            vo = tvbar[m] / n if per_node else v_o[r, 0, m]
            c = xbar[m] / n - wo
            cd += c * c
            cs += vbar[m] * vbar[m]
            along += -c * vo
            vo2 += vo * vo
        vm = 0.0
        dg = 0.0
        for k in range(N):
            if not counted[r, k]:
                continue
            for m in range(M):
                a = vbar[m] - vg[r, k, m]
                vm += a * a
                b = vbar[m] - v[r, k, m]
                dg += b * b
        mind = np.inf
        for s in range(start[r * N], start[(r + 1) * N]):
            mind = min(mind, dist[s])
        out[r, 0] = msd / n
        out[r, 1] = smu / n
        out[r, 2] = links / n
        out[r, 3] = all_links
        out[r, 4] = np.sqrt(cd)
        out[r, 5] = np.sqrt(cs)
        out[r, 6] = speed / n
        out[r, 7] = mind
        out[r, 8] = vm / n
        out[r, 9] = dg / n
        out[r, 10] = along / vo2 if vo2 > 0 else np.nan
        out[r, 11] = n
    return out


def target_metrics(w, w_o_k, x, targets, task, counted, radius: float):
    """Per-row metrics of a swarm with several targets t_j(i) (node k's own target w°_k = t_{task_k}),
    over the nodes that ``counted`` (B, N) marks:

    - msd per target: (1/n_j) sum_{k: task_k = j} ||t_j(i) - w_{k,i}||^2 (NaN when no counted node has task j);
    - the fraction of the counted nodes within ``radius`` (the capture radius) of each target,
      whatever their task (nodes of the swarm *at* t_j);
    - split: every counted node is strictly closer to its own target than to any other.

    Parameters
    ----------
    w : numpy.ndarray
        (B, N, M) estimates w_{k,i}.
    w_o_k : numpy.ndarray
        (B, N, M) each node's own target.
    x : numpy.ndarray
        (B, N, M) positions x_{k,i}.
    targets : numpy.ndarray
        (B, T, M) the targets t_j(i).
    task : numpy.ndarray
        (N,) int, each node's target index.
    counted : numpy.ndarray
        (B, N) bool, the nodes the means run over.
    radius : float
        The capture radius.

    Returns
    -------
    msd : numpy.ndarray
        (B, T) MSD of each target's nodes.
    at : numpy.ndarray
        (B, T) fraction of the counted nodes within ``radius`` of each target.
    split : numpy.ndarray
        (B,) 1.0 where the swarm is split (every counted node nearest its own target), else 0.0.
    """
    T = targets.shape[1]
    e = sq_norm(w_o_k - w)  # (B, N)
    mine = (task[None, :, None] == np.arange(T)[None, None, :]) & counted[:, :, None]  # (B, N, T)
    n_j = mine.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        msd = np.where(mine, e[:, :, None], 0.0).sum(axis=1) / n_j
        d2 = ((x[:, :, None, :] - targets[:, None, :, :]) ** 2).sum(-1)  # (B, N, T)
        n = counted.sum(axis=1)
        at = ((d2 <= radius * radius) & counted[:, :, None]).sum(axis=1) / n[:, None]
        own = np.take_along_axis(d2, np.broadcast_to(task[None, :, None], d2.shape[:2] + (1,)), axis=2)[..., 0]
        other = np.where(task[None, :, None] == np.arange(T)[None, None, :], np.inf, d2).min(axis=2)
        split = np.where(n > 0, ((own < other) | ~counted).all(axis=1), np.nan).astype(float)
    return msd, at, split


def cluster_purity(table, task, counted, links=None, link_rows=None) -> np.ndarray:
    """Cluster purity per row: the share of the combining links (k <- l, l != k, k counted) that
    join two nodes of the same task; NaN when no counted node combines with another. A combining
    link is a used slot of the combining table, and on the rows ``link_rows`` (an order that
    decides whom to combine with, e.g. adaptive clustering) one its ``links`` (B, N, N) keeps.

    Parameters
    ----------
    table : Table
        The combining neighbourhoods N_{k,i}.
    task : numpy.ndarray
        (N,) int, each node's task (its target).
    counted : numpy.ndarray
        (B, N) bool, the nodes whose links count.
    links : numpy.ndarray, optional
        (B, N, N) bool, links[b, k, l]: node k combined l's estimate.
    link_rows : numpy.ndarray, optional
        (B,) bool, the rows ``links`` applies to.

    Returns
    -------
    numpy.ndarray
        (B,) the purity, in [0, 1] or NaN.
    """
    B, N = table.B, table.N
    owner = np.repeat(np.arange(B * N), table.sizes)  # flat b N + k of each slot
    use = table.valid & counted.reshape(-1)[owner]
    row = owner // N
    if links is not None:
        kept = links.reshape(-1)[owner * N + table.nbr % N]
        use &= np.where(link_rows[row], kept, True)
    same = task[owner % N] == task[table.nbr % N]
    total = np.bincount(row[use], minlength=B)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, np.bincount(row[use & same], minlength=B) / total, np.nan)
