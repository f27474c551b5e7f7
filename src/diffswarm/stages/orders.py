"""Update orders: how adapt and combine compose into one iteration of diffusion (model.md 1.2,
1.3, 3.3; section 2.2 step 7), each registered with the error recursion that the theory uses.

An order is a function ``update(x, op) -> x_new`` of the estimates ``x`` = (w_{k,i-1}, v^g_{k,i-1})
(:class:`Estimates`) and this iteration's operators ``op`` (built by
:func:`~diffswarm.stages.diffusion.diffuse`):

- ``op.adapt(x)``: psi_k = x_k + mu_k sum_{l in N_k} c_lk u_l^T (d_l - u_l x_k) for w (the
  step rule's mu and gains), and the same with identity regressor, data v_{l,i} and step delta for v^g;
- ``op.combine(x)``: sum_{l in N_k} a_lk x_l with A (or the algorithm's combiner for w: learned
  weights, a median, a trimmed mean); adversaries share forged w;
- ``op.centralized(x)``: the fusion centre's step (every node then holds the centre's estimate).

The built-in orders::

    atc          x <- combine(adapt(x))                 B_i = A^T (I - M R_i)
    cta          x <- adapt(combine(x))                 B_i = (I - M R_i) A^T
    consensus    x <- combine(x) + adapt(x) - x         B_i = A^T - M R_i       (Tu & Sayed 2012)
    centralized  x <- centre(x)                         ATC with A = I, C = 11^T/N, mu-bar

A new order is one decorated function; its :class:`Recursion` gives the theory
(:mod:`diffswarm.theory`) its error recursion, and an order without one has no theory::

    @order("consensus", recursion=Recursion(X="A^T", Y="I", Z="I"))
    def consensus(x, op):
        return op.combine(x) + op.adapt(x) - x

An order that is not an adapt-combine composition (incremental LMS, diffusion RLS, multitask
diffusion, the field's baselines in the sibling modules) declares what else it needs, the way
step rules do:

- its own parameters, ``NAME=param(default, constraint, doc)``, taken as keyword-only arguments
  and set in the scenario's ``[orders.ORDER]`` table (TOML ``[orders.rls] lam = 0.995``);
- ``init(B, N, M, network, **params) -> {name: array (B, ...)}``: the state it carries across
  iterations, which it reads and replaces in ``op.state`` (a failed node's entries stay);
  ``op.network`` is the static network it runs on (:class:`diffswarm.static.Network`; None on
  mobile networks);
- ``theory(cfg, net, alg, lms) -> Prediction``: its own theory on static networks, in place of the
  LMS recursion (:class:`Prediction` says whether it is exact or an approximation); ``lms(name)``
  is the LMS theory's Prediction of a registered algorithm on the same scenario, for an order
  that reduces to one (multitask with a single task is ATC).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..core.registry import Registry


@dataclass(frozen=True)
class Recursion:
    """An order's error recursion, w~_i = B_i w~_{i-1} - calY calM s_i, with

        B_i = calX - calY calM calR_i calZ,

    calM = diag(mu) kron I_M, calR_i = diag_k(sum_l c_lk u_{l,i}^T u_{l,i}) and s_i =
    col_k(sum_l c_lk u_{l,i}^T v_l(i)) (model.md 3.3). ``X``, ``Y``, ``Z`` are N x N node matrices
    (kron I_M implied): ``"I"``, ``"A^T"``, or a function of A giving a matrix.
    ``network``, when given, maps the algorithm's (A, C, mu) to those the recursion is written
    for (the fusion centre: A = I, C = 11^T/N, mu-bar at every node).

    Parameters
    ----------
    X, Y, Z : str or callable
        ``"I"``, ``"A^T"`` or ``f(A) -> (N, N) array``.
    network : callable, optional
        ``(A, C, mu) -> (A, C, mu)``.
    """

    X: object = "A^T"
    Y: object = "A^T"
    Z: object = "I"
    network: Callable | None = None

    def matrices(self, A: np.ndarray) -> tuple:
        """(X, Y, Z) as N x N arrays for the combination matrix ``A``.

        Parameters
        ----------
        A : numpy.ndarray
            (N, N) combination matrix A = [a_lk].

        Returns
        -------
        tuple of numpy.ndarray
            (X, Y, Z), each (N, N).

        Raises
        ------
        ValueError
            For an unknown name or a function that does not return an (N, N) array.
        """
        return tuple(_node_matrix(m, A) for m in (self.X, self.Y, self.Z))

    def describe(self) -> str:
        """The recursion in words, e.g. ``B_i = A^T - A^T M R_i`` (I factors left out).

        Returns
        -------
        str
            The formula B_i = X - Y M R_i Z.
        """
        names = [m if isinstance(m, str) else getattr(m, "__name__", "f(A)") for m in (self.X, self.Y, self.Z)]
        left = "" if names[1] == "I" else f"{names[1]} "
        right = "" if names[2] == "I" else f" {names[2]}"
        return f"B_i = {names[0]} - {left}M R_i{right}"


def _node_matrix(m, A):
    A = np.asarray(A, float)
    if isinstance(m, str):
        if m == "I":
            return np.eye(A.shape[0])
        if m == "A^T":
            return A.T.copy()
        raise ValueError(f"a recursion matrix must be 'I', 'A^T' or a function of A, got {m!r}")
    out = np.asarray(m(A), float)
    if out.shape != A.shape:
        raise ValueError(f"a recursion matrix function must return an N x N array ({A.shape}), got shape {out.shape}")
    return out


@dataclass(frozen=True)
class Prediction:
    """An order's own theory of a static network (``Order.theory``), in the shape the LMS theory gives.

    Parameters
    ----------
    transient : numpy.ndarray
        (T,) the network MSD from w_{k,-1} = 0.
    steady : float
        Its steady state.
    first_order, lyapunov : float
        Tier 1 and tier 2 steady states where they exist (NaN otherwise).
    exact : bool
        True when it is exact for the simulated model (then the simulation must match it within
        Monte Carlo error); False for an approximation, described by ``note``.
    note : str
        What it assumes, e.g. "small 1 - lambda: P_k -> (1 - lambda) R_k^-1".
    """

    transient: np.ndarray
    steady: float
    first_order: float = float("nan")
    lyapunov: float = float("nan")
    exact: bool = True
    note: str = ""


@dataclass(frozen=True)
class Order:
    """A registered update order (see the module docstring).

    ``fusion_centre``: nodes send their data to a centre (forged estimates do not reach it, a
    failed node still receives the centre's estimate, messages are counted per node and centre).
    ``combines_psi``: its combine step acts on psi = adapt(w), which the adaptive
    relative-variance rule learns from. ``declared``: its own parameters (name -> param field);
    ``init``: the state it carries; ``theory``: its own static theory; ``kinds``: the network
    kinds it is defined on (None: every kind); ``models_channel``: its own theory models the
    scenario's [communication] links (otherwise it is not reported over imperfect links).
    """

    name: str
    update: Callable
    recursion: Recursion | None
    fusion_centre: bool
    combines_psi: bool
    doc: str
    declared: dict = field(default_factory=dict)
    init: Callable | None = None
    theory: Callable | None = None
    kinds: tuple | None = None
    models_channel: bool = False

    @property
    def parameters(self) -> tuple:
        """Its keyword-only parameters (the declared ones)."""
        return tuple(n for n, p in inspect.signature(self.update).parameters.items() if p.kind is p.KEYWORD_ONLY)


#: the registered update orders, name -> :class:`Order` (filled by :func:`order`)
ORDERS = Registry("update order")


def order(name: str, *, recursion: Recursion | None = None, fusion_centre: bool = False, combines_psi: bool = False,
          init: Callable | None = None, theory: Callable | None = None, kinds: tuple | None = None,
          models_channel: bool = False, **declared):
    """Register the update order ``update(x, op, **params) -> x_new`` under ``name``.

    Parameters
    ----------
    name : str
        What an algorithm's ``order`` names.
    recursion : Recursion, optional
        Its error recursion; without one (and without ``theory``) the theory does not describe it.
    fusion_centre, combines_psi : bool
        See :class:`Order`.
    init : callable, optional
        ``init(B, N, M, network, **params) -> {name: array}``, the state it carries (``op.state``).
    theory : callable, optional
        ``theory(cfg, net, alg, lms) -> Prediction``, its own theory on static networks (``lms(name)``:
        the LMS theory of a registered algorithm on the same scenario).
    kinds : tuple of str, optional
        The network kinds it is defined on ('static', 'mobile'); None: both.
    models_channel : bool, optional
        Its ``theory`` models the [communication] links (noise, quantisation, activation).
    **declared
        Its own parameters, each ``param(default, constraint, doc)``, keyword-only in ``update``.

    Returns
    -------
    callable
        A decorator registering ``update`` and returning it unchanged; it raises TypeError when a
        declared parameter is not a keyword-only parameter of ``update`` or one is not declared.
    """

    def deco(fn):
        kw = {n for n, p in inspect.signature(fn).parameters.items() if p.kind is p.KEYWORD_ONLY}
        if kw != set(declared):
            raise TypeError(f"update order {name!r}: its keyword-only parameters {sorted(kw)} must be exactly the declared "
                            f"ones {sorted(declared)} (declare each with NAME=param(default, constraint, doc))")
        ORDERS[name] = Order(name, fn, recursion, fusion_centre, combines_psi, (fn.__doc__ or "").strip(), dict(declared),
                             init, theory, kinds, models_channel)
        return fn

    return deco


def order_arguments(name: str, rows, per_row: dict, tables) -> dict:
    """The keyword arguments of order ``name`` on the batch ``rows``: per-row values as columns
    (rows, 1), the others from the scenario's ``[orders.ORDER]`` table or their declared default.

    Parameters
    ----------
    name : str
        The order.
    rows : slice or index array
        Its rows of the batch.
    per_row : dict
        The batch's per-row values (``Batch.params``; a declared per-row parameter as "ORDER.NAME").
    tables : RuleValues or None
        The scenario's ``orders.rules`` (None: the declared defaults).

    Returns
    -------
    dict
        name -> value.
    """
    o = ORDERS[name]
    out = {}
    for k, f in o.declared.items():
        key = f"{name}.{k}"
        if key in per_row:
            out[k] = np.asarray(per_row[key][rows], float)[:, None]
        else:
            out[k] = f.default if tables is None else tables.get(name, k)
    return out


def groups(batch, rule: str, tables) -> list:
    """The diffuse stage's groups of a batch: [((order, combiner), rows, params)], one per distinct
    (order, combine mode) of its algorithms, with the order's own parameters on those rows.

    Parameters
    ----------
    batch : Batch
        The rows.
    rule : str
        The scenario's combination rule (``diffusion.combination``).
    tables : RuleValues
        The scenario's ``orders.rules``.

    Returns
    -------
    list of tuple
        ``((order, combiner), rows, params)``.
    """
    return [(how, rows, order_arguments(how[0], rows, batch.params, tables))
            for how, rows in batch.groups(lambda a: (a.order, a.combine_mode(rule)))]


def initial_state(algorithms, B: int, N: int, M: int, network, per_row: dict, tables) -> dict:
    """{order: its initial state} for the orders of ``algorithms`` that carry state (``init``).

    Parameters
    ----------
    algorithms : iterable of Algorithm
        The batch's algorithms.
    B, N, M : int
        Rows, nodes and taps.
    network : object or None
        The static network (None on mobile networks).
    per_row : dict
        The batch's per-row values (``Batch.params``).
    tables : RuleValues or None
        The scenario's ``orders.rules``.

    Returns
    -------
    dict
        {order name: {state name: (B, ...) array}} (the whole batch's rows; an order reads its own).
    """
    out = {}
    for name in dict.fromkeys(a.order for a in algorithms):
        o = ORDERS[name]
        if o.init is not None:
            params = order_arguments(name, slice(None), per_row, tables)
            out[name] = {k: np.ascontiguousarray(v) for k, v in o.init(B, N, M, network, **params).items()}
    return out


class Estimates:
    """The pair (w, v^g) an order updates; v^g is None on static networks. ``+`` and ``-`` act on both."""

    __slots__ = ("w", "vg")

    def __init__(self, w, vg=None):
        self.w, self.vg = w, vg

    def _zip(self, other, op):
        return Estimates(op(self.w, other.w), None if self.vg is None else op(self.vg, other.vg))

    def __add__(self, other):
        return self._zip(other, np.add)

    def __sub__(self, other):
        return self._zip(other, np.subtract)


def _centre_network(A, C, mu):
    """The fusion centre as a diffusion network: A = I, C = 11^T/N, every node the mean step."""
    N = np.asarray(A).shape[0]
    return np.eye(N), np.full((N, N), 1.0 / N), np.full(N, float(np.mean(mu)))


@order("atc", recursion=Recursion(X="A^T", Y="A^T", Z="I"), combines_psi=True)
def atc(x, op):
    """Adapt then combine: psi = adapt(w), w <- combine(psi).

    psi_k = w_k + mu_k sum_l c_lk u_l^T (d_l - u_l w_k),   w_k <- sum_l a_lk psi_l

    Parameters
    ----------
    x : Estimates
        (w_{k,i-1}, v^g_{k,i-1}), each (B, N, M).
    op : Operators
        This iteration's adapt and combine operators.

    Returns
    -------
    Estimates
        (w_{k,i}, v^g_{k,i}).
    """
    return op.combine(op.adapt(x))


@order("cta", recursion=Recursion(X="A^T", Y="I", Z="A^T"))
def cta(x, op):
    """Combine then adapt: phi = combine(w), w <- adapt(phi).

    phi_k = sum_l a_lk w_l,   w_k <- phi_k + mu_k sum_l c_lk u_l^T (d_l - u_l phi_k)

    Parameters
    ----------
    x : Estimates
        (w_{k,i-1}, v^g_{k,i-1}), each (B, N, M).
    op : Operators
        This iteration's adapt and combine operators.

    Returns
    -------
    Estimates
        (w_{k,i}, v^g_{k,i}).
    """
    return op.adapt(op.combine(x))


@order("consensus", recursion=Recursion(X="A^T", Y="I", Z="I"))
def consensus(x, op):
    """Consensus LMS (Tu & Sayed 2012): w_k <- sum_l a_lk w_l + mu_k sum_l c_lk u_l^T (d_l - u_l w_k),
    the combination and the gradient both at w_{i-1}.

    Parameters
    ----------
    x : Estimates
        (w_{k,i-1}, v^g_{k,i-1}), each (B, N, M).
    op : Operators
        This iteration's adapt and combine operators.

    Returns
    -------
    Estimates
        (w_{k,i}, v^g_{k,i}).
    """
    return op.combine(x) + op.adapt(x) - x


@order("centralized", recursion=Recursion(X="A^T", Y="A^T", Z="I", network=_centre_network), fusion_centre=True)
def centralized(x, op):
    """A fusion centre: w <- w_c + mu-bar (1/N) sum_l u_l^T (d_l - u_l w_c) at every node.

    Parameters
    ----------
    x : Estimates
        (w_{k,i-1}, v^g_{k,i-1}), each (B, N, M).
    op : Operators
        This iteration's operators (its ``centralized`` step).

    Returns
    -------
    Estimates
        The centre's estimate at every node.
    """
    return op.centralized(x)
