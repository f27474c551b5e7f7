"""Combination rules (model.md section 4) on neighbour tables.

A rule returns node k's weights over its neighbourhood: ``a_self`` (B, N) for a_kk and ``a_nbr``
(L,) for a_lk on the table's slots (0 on unused slots). Column k of A is node k's weights,
so every rule is **left-stochastic**: a_kk + sum_l a_lk = 1. ``n_k = |N_k|`` counts k itself.

``var`` (B, N) is the per-node noise measure that variance-based rules use
(gamma_l^2 = mu_l^2 sigma_l^2 Tr R_l, model.md section 4).

A new rule is a function ``(table, var) -> (a_self, a_nbr)`` registered with :func:`rule`; per-node
values reach the slots by ``table.own`` (node k's) and ``table.gather`` (neighbour l's), and sums
over a neighbourhood use ``table.row_sum`` (in slot order, so a run's weights do not depend on the
other rows of its batch).
Metropolis, maximum degree and Hastings are left-stochastic on any table (the diagonal fills each
column) but have their stated Perron vectors only on symmetric neighbourhoods.

Two kinds of weights are not rules of a table alone: :func:`from_matrix` reads the weights of a
fixed N x N matrix (static networks), and :func:`adaptive_relative_variance` learns them from the
intermediate estimates psi, with a memory per pair of node identities (its state).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..core.stage import writes
from ..core.vec import sq_norm
from ..errors import ConfigError


@dataclass(frozen=True)
class Rule:
    """A registered combination rule (see :func:`rule`).

    Parameters
    ----------
    name : str
        Its name in the config.
    fn : callable
        ``fn(table, var) -> (a_self, a_nbr)``.
    needs_var : bool
        Whether it needs the per-node variances ``var``.
    symmetric : bool
        Whether its Perron-vector property needs a symmetric neighbourhood.
    doc : str
        The function's docstring.
    """

    name: str
    fn: Callable
    needs_var: bool
    symmetric: bool  # its Perron-vector property needs a symmetric neighbourhood
    doc: str


#: the registered combination rules, name -> :class:`Rule` (filled by :func:`rule`)
COMBINATION_RULES: dict[str, Rule] = {}

_VAR_FLOOR = 1e-300


def rule(name: str, needs_var: bool = False, symmetric: bool = False):
    """Register a combination rule under ``name``.

    Parameters
    ----------
    name : str
        The rule's name in the config.
    needs_var : bool, optional
        The rule needs the per-node variances ``var``.
    symmetric : bool, optional
        Its Perron-vector property needs a symmetric neighbourhood.

    Returns
    -------
    callable
        A decorator registering ``fn(table, var) -> (a_self, a_nbr)`` and returning it unchanged.
    """

    def deco(fn):
        COMBINATION_RULES[name] = Rule(name, fn, needs_var, symmetric, (fn.__doc__ or "").strip())
        return fn

    return deco


def combination_weights(name: str, table, var=None):
    """(a_self, a_nbr) of rule ``name`` for ``table``.

    Parameters
    ----------
    name : str
        A registered rule.
    table : Table
        The neighbourhoods ``N_k\\{k}``.
    var : numpy.ndarray, optional
        (B, N) per-node noise measure gamma_l^2 (variance-based rules only).

    Returns
    -------
    a_self : numpy.ndarray
        (B, N) a_kk.
    a_nbr : numpy.ndarray
        (L,) a_lk on the table's slots.

    Raises
    ------
    ValueError
        When the rule needs ``var`` and none is given.
    """
    r = COMBINATION_RULES[name]
    if r.needs_var and var is None:
        raise ValueError(f"combination rule {name!r} needs per-node variances")
    return r.fn(table, var)


def _degree(table):
    return table.count + 1.0  # n_k, including k


def _row_sum(values, table):
    return table.row_sum(values).reshape(table.B, table.N)


def fill_diagonal(a_nbr, table):
    """(a_self, a_nbr) with a_kk = 1 - sum_{l in N_k} a_lk, so that every column of A sums to one.

    Parameters
    ----------
    a_nbr : (L,) array
        The neighbour weights a_lk on the table's slots (unused slots are zeroed).
    table : Table
        The neighbourhoods.

    Returns
    -------
    (a_self (B, N), a_nbr (L,))
    """
    a_nbr = np.where(table.valid, a_nbr, 0.0)
    return 1.0 - _row_sum(a_nbr, table), a_nbr


def _normalised(score_self, score_nbr, table):
    score_nbr = np.where(table.valid, score_nbr, 0.0)
    total = score_self + _row_sum(score_nbr, table)
    return score_self / total, score_nbr / table.own(total)


@rule("uniform")
def uniform(table, var=None):
    """a_lk = 1/n_k (averaging rule; the seed's ``1/|N_k|``).

    Parameters
    ----------
    table : Table
        The neighbourhoods ``N_k\\{k}``.
    var : numpy.ndarray or None
        (B, N) per-node noise measure gamma_l^2 (unused).

    Returns
    -------
    a_self : numpy.ndarray
        (B, N) a_kk.
    a_nbr : numpy.ndarray
        (L,) a_lk on the table's slots (0 on unused slots).
    """
    n = _degree(table)
    return 1.0 / n, table.own(1.0 / n, unused=0.0)


@rule("max_degree", symmetric=True)
def max_degree(table, var=None):
    """a_lk = 1/n_max with n_max the largest n_k of the run; a_kk = 1 - (n_k - 1)/n_max.

    Parameters
    ----------
    table : Table
        The neighbourhoods ``N_k\\{k}``.
    var : numpy.ndarray or None
        (B, N) per-node noise measure gamma_l^2 (unused).

    Returns
    -------
    a_self : numpy.ndarray
        (B, N) a_kk.
    a_nbr : numpy.ndarray
        (L,) a_lk on the table's slots (0 on unused slots).
    """
    n_max = _degree(table).max(axis=1)  # per run
    return fill_diagonal(table.of_rows(1.0 / n_max), table)


@rule("metropolis", symmetric=True)
def metropolis(table, var=None):
    """a_lk = 1/max(n_k, n_l); a_kk fills the column.

    Parameters
    ----------
    table : Table
        The neighbourhoods ``N_k\\{k}``.
    var : numpy.ndarray or None
        (B, N) per-node noise measure gamma_l^2 (unused).

    Returns
    -------
    a_self : numpy.ndarray
        (B, N) a_kk.
    a_nbr : numpy.ndarray
        (L,) a_lk on the table's slots (0 on unused slots).
    """
    n = _degree(table)
    return fill_diagonal(1.0 / np.maximum(table.own(n), table.gather(n)), table)


@rule("relative_degree")
def relative_degree(table, var=None):
    """a_lk = n_l / sum_{m in N_k} n_m (l = k included).

    Parameters
    ----------
    table : Table
        The neighbourhoods ``N_k\\{k}``.
    var : numpy.ndarray or None
        (B, N) per-node noise measure gamma_l^2 (unused).

    Returns
    -------
    a_self : numpy.ndarray
        (B, N) a_kk.
    a_nbr : numpy.ndarray
        (L,) a_lk on the table's slots (0 on unused slots).
    """
    n = _degree(table)
    return _normalised(n, table.gather(n), table)


@rule("relative_degree_variance", needs_var=True)
def relative_degree_variance(table, var):
    """a_lk = n_l sigma_l^-2 / sum_{m in N_k} n_m sigma_m^-2.

    Parameters
    ----------
    table : Table
        The neighbourhoods ``N_k\\{k}``.
    var : numpy.ndarray
        (B, N) per-node noise measure gamma_l^2.

    Returns
    -------
    a_self : numpy.ndarray
        (B, N) a_kk.
    a_nbr : numpy.ndarray
        (L,) a_lk on the table's slots (0 on unused slots).
    """
    n = _degree(table)
    s = n / np.maximum(var, _VAR_FLOOR)
    return _normalised(s, table.gather(s), table)


@rule("relative_variance", needs_var=True)
def relative_variance(table, var):
    """a_lk = gamma_l^-2 / sum_{m in N_k} gamma_m^-2.

    Parameters
    ----------
    table : Table
        The neighbourhoods ``N_k\\{k}``.
    var : numpy.ndarray
        (B, N) per-node noise measure gamma_l^2.

    Returns
    -------
    a_self : numpy.ndarray
        (B, N) a_kk.
    a_nbr : numpy.ndarray
        (L,) a_lk on the table's slots (0 on unused slots).
    """
    s = 1.0 / np.maximum(var, _VAR_FLOOR)
    return _normalised(s, table.gather(s), table)


@rule("hastings", needs_var=True, symmetric=True)
def hastings(table, var):
    """a_lk = sigma_k^2 / max(n_k sigma_k^2, n_l sigma_l^2); Perron vector p_k ~ sigma_k^-2.

    Parameters
    ----------
    table : Table
        The neighbourhoods ``N_k\\{k}``.
    var : numpy.ndarray
        (B, N) per-node noise measure gamma_l^2.

    Returns
    -------
    a_self : numpy.ndarray
        (B, N) a_kk.
    a_nbr : numpy.ndarray
        (L,) a_lk on the table's slots (0 on unused slots).
    """
    n = _degree(table)
    v = np.maximum(var, _VAR_FLOOR)
    nv = n * v
    return fill_diagonal(table.own(v) / np.maximum(table.own(nv), table.gather(nv)), table)


def from_matrix(Mx: np.ndarray, table, B: int):
    """(self, neighbour) weights of a dense matrix on a (fixed-graph) table: column k of Mx is node
    k's weights; every row of the batch gets the same weights.

    a_kk = Mx[k, k], a_lk = Mx[l, k] on the slot of l in N_k.

    Parameters
    ----------
    Mx : numpy.ndarray
        (N, N) left-stochastic weight matrix (A or C).
    table : Table
        The fixed graph's table (the same in every row).
    B : int
        Batch rows.

    Returns
    -------
    a_self : numpy.ndarray
        (B, N) a_kk.
    a_nbr : numpy.ndarray
        (L,) a_lk on the table's slots.
    """
    N = table.N
    first = table.select(slice(0, 1))  # the graph's table (the same in every row)
    l, k = first.nbr, np.repeat(np.arange(N), first.sizes)
    a_nbr = np.where(first.valid, Mx[l, k], 0.0)
    return np.broadcast_to(np.diag(Mx), (B, N)).copy(), np.tile(a_nbr, B)


#: name of the learned rule (model.md 4): not in COMBINATION_RULES, it needs psi and keeps state
ADAPTIVE_RULE = "adaptive_relative_variance"

#: refuse a pair memory larger than this (bytes): it holds N^2 values per batch row
ADAPTIVE_MEMORY_LIMIT = 2 * 1024**3


def adaptive_memory(B: int, N: int, field: str = "diffusion.combination") -> np.ndarray:
    """The initial pair memory gamma^2_lk: NaN = the pair (k, l) was never linked; refused (naming
    ``field``) when its B N^2 values pass ADAPTIVE_MEMORY_LIMIT.

    Parameters
    ----------
    B : int
        Batch rows.
    N : int
        Nodes.
    field : str, optional
        The config field named in the error.

    Returns
    -------
    numpy.ndarray
        (B, N, N) all NaN.

    Raises
    ------
    ConfigError
        When the memory would pass ADAPTIVE_MEMORY_LIMIT bytes.
    """
    need = B * N * N * 8
    if need > ADAPTIVE_MEMORY_LIMIT:
        raise ConfigError(field, f"'{ADAPTIVE_RULE}' keeps one value per pair of nodes: {B} rows x {N}^2 pairs need "
                          f"{need / 2**30:.1f} GiB; use fewer nodes or fewer runs per chunk (chunk_runs)")
    return np.full((B, N, N), np.nan)


def adaptive_relative_variance(table, psi, w_prev, memory, nu, shared=None, received=None):
    """Adaptive relative variance (model.md 4), per pair of node identities (k, l), self included:

    gamma^2_lk(i) = (1 - nu) gamma^2_lk(i-1) + nu ||psi_l - w_{k,i-1}||^2   (l in N_{k,i} ∪ {k})
    a_lk = gamma_lk^-2 / sum_{m in N_k ∪ {k}} gamma_mk^-2

    A pair linked for the first time starts at ||psi_l - w_{k,i-1}||^2. A pair not linked this
    iteration keeps its value, so a neighbour that leaves and returns resumes its memory.
    memory (B, N, N) is memory[b, k, l] = gamma^2_lk; nu (B, 1). ``shared``: the psi_l the neighbours
    sent (forged by adversaries; None: psi). Returns (a_self, a_nbr, memory).

    Parameters
    ----------
    table : Table
        The neighbourhoods N_{k,i}\\{k}.
    psi : numpy.ndarray
        (B, N, M) intermediate estimates psi_k.
    w_prev : numpy.ndarray
        (B, N, M) estimates w_{k,i-1}.
    memory : numpy.ndarray
        (B, N, N) gamma^2_lk(i-1) as memory[b, k, l] (NaN: never linked).
    nu : numpy.ndarray
        (B, 1) forgetting factor nu.
    shared : numpy.ndarray, optional
        (B, N, M) the psi_l the neighbours sent (None: ``psi``).
    received : numpy.ndarray, optional
        (L, M) what each slot's receiver got of psi_l through a noisy link (overrides ``shared``).

    Returns
    -------
    a_self : numpy.ndarray
        (B, N) a_kk.
    a_nbr : numpy.ndarray
        (L,) a_lk on the table's slots.
    memory : numpy.ndarray
        (B, N, N) gamma^2_lk(i), a new array.
    """
    B, N = table.B, table.N
    diag = np.arange(N)
    cur_self = sq_norm(psi - w_prev)
    got = table.gather(psi if shared is None else shared) if received is None else received
    cur_nbr = sq_norm(got - table.own(w_prev))
    old_self = memory[:, diag, diag]
    pair = np.repeat(np.arange(B * N), table.sizes) * N + table.nbr % N  # (b, k, l) in memory, flat
    flat = memory.reshape(-1)
    old_nbr = flat[pair]
    keep = 1.0 - nu
    new_self = np.where(np.isnan(old_self), cur_self, keep * old_self + nu * cur_self)
    nu_s, keep_s = table.of_rows(nu[:, 0]), table.of_rows(keep[:, 0])
    new_nbr = np.where(np.isnan(old_nbr), cur_nbr, keep_s * old_nbr + nu_s * cur_nbr)
    memory = memory.copy()
    used = table.valid
    memory.reshape(-1)[pair[used]] = new_nbr[used]
    memory[:, diag, diag] = new_self
    a_self, a_nbr = _normalised(1.0 / np.maximum(new_self, _VAR_FLOOR), 1.0 / np.maximum(new_nbr, _VAR_FLOOR), table)
    return a_self, a_nbr, memory


def as_matrix(a_self: np.ndarray, a_nbr: np.ndarray, table, run: int = 0) -> np.ndarray:
    """The dense N x N matrix A (column k = node k's weights) of one run, for theory and tests.

    Parameters
    ----------
    a_self : numpy.ndarray
        (B, N) a_kk.
    a_nbr : numpy.ndarray
        (L,) a_lk on the table's slots.
    table : Table
        The neighbourhoods.
    run : int, optional
        The batch row.

    Returns
    -------
    numpy.ndarray
        (N, N) A = [a_lk] of that row.
    """
    N = a_self.shape[1]
    A = np.zeros((N, N))
    s = table.slots(slice(run, run + 1))
    k = np.repeat(np.arange(N), table.sizes[run * N:(run + 1) * N])
    v = table.valid[s]
    np.add.at(A, (table.nbr[s][v] - run * N, k[v]), a_nbr[s][v])
    A[np.arange(N), np.arange(N)] += a_self[run]
    return A


@writes('a', 'c')
def fixed_weights(table, faults, *, a, c):
    """Step 6a (static): the fixed A and C of the graph. When links are missing this iteration
    (failed nodes or links), the weight of each missing link goes to the node itself, so every
    column still sums to one; with nothing failing, A and C as they are.

    a_kk <- a_kk + sum_{l: link (l, k) down} a_lk, a_lk <- 0 on the links that are down (likewise c).

    Parameters
    ----------
    table : Table
        This iteration's neighbourhoods (links that are down are unused slots).
    faults : Availability
        The iteration's failures.
    a : tuple of numpy.ndarray
        (a_self (B, N), a_nbr (L,)) of the graph's A.
    c : tuple of numpy.ndarray
        (c_self (B, N), c_nbr (L,)) of the graph's C.

    Returns
    -------
    dict
        ``a``, ``c``: the (self, neighbour) weights of A and C.
    """
    if faults.alive is None and faults.link_up is None:
        return {"a": a, "c": c}
    return {"a": _keep_mass(a, table), "c": _keep_mass(c, table)}


def _keep_mass(w, table):
    a_self, a_nbr = w
    lost = _row_sum(np.where(table.valid, 0.0, a_nbr), table)
    return a_self + lost, np.where(table.valid, a_nbr, 0.0)


def identity_weights(table):
    """A = I (or C = I) on a table: a_kk = 1, no neighbour weights (a read-only zero view that
    costs no memory, and that the adapt kernels recognise to skip the neighbour sums).

    Parameters
    ----------
    table : Table
        The neighbourhoods.

    Returns
    -------
    a_self : numpy.ndarray
        (B, N) ones.
    a_nbr : numpy.ndarray
        (L,) read-only zeros (stride 0).
    """
    return np.ones((table.B, table.N)), np.broadcast_to(np.zeros(1), (table.n_slots,))


def no_neighbour_weights(a_nbr) -> bool:
    """Is ``a_nbr`` the zero view of :func:`identity_weights`?

    Parameters
    ----------
    a_nbr : numpy.ndarray
        (L,) neighbour weights.

    Returns
    -------
    bool
        True for the zero-stride zero view.
    """
    return a_nbr.ndim == 1 and a_nbr.strides == (0,) and (a_nbr.size == 0 or a_nbr[0] == 0.0)


@writes('a', 'c')
def mixing_weights(table, mu, rank_var, *, groups):
    """Step 6a (mobile): A and C per row from the current neighbourhoods. ``groups``:
    [((rule, share_data), rows)]; variance-based rules use gamma_l^2 = mu_l^2 sigma^2_l. The
    adaptive rule's A is learned in the combine step (None here); its C is uniform.

    Parameters
    ----------
    table : Table
        The combining neighbourhoods N_{k,i}\\{k}.
    mu : numpy.ndarray
        (B, N) step sizes mu_k.
    rank_var : numpy.ndarray
        (B, N) noise variances sigma^2_k.
    groups : list
        [((rule, share_data), rows)]: the rule of A and whether C shares data (else C = I), per row group.

    Returns
    -------
    dict
        ``a``: (a_self (B, N), a_nbr (L,)) or None (adaptive rule everywhere); ``c``: (c_self, c_nbr).
    """
    if len(groups) == 1:
        (rule, share), rows = groups[0]
        return dict(zip(("a", "c"), _weights(rule, share, table, mu, rank_var)))
    B, N, L = table.B, table.N, table.n_slots
    a = (np.empty((B, N)), np.empty(L))
    c = (np.empty((B, N)), np.empty(L))
    for (rule, share), rows in groups:
        ar, cr = _weights(rule, share, table.select(rows), mu[rows], rank_var[rows])
        slots = table.slots(rows)
        for dst, src in ((a, ar), (c, cr)):
            if src is not None:
                dst[0][rows], dst[1][slots] = src
    return {"a": None if all(g[0][0] == ADAPTIVE_RULE for g in groups) else a, "c": c}


def _weights(rule, share, table, mu, rank_var):
    if rule == ADAPTIVE_RULE:
        return None, (combination_weights("uniform", table) if share else identity_weights(table))
    a = combination_weights(rule, table, mu * mu * rank_var)
    return a, (a if share else identity_weights(table))
