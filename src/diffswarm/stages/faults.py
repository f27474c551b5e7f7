"""Availability and corruption: which nodes are alive, which links are up, whose data are corrupted,
who lies.

A fault model is ``fn(i, ctx, *, params...) -> Availability`` registered with :func:`fault_model`
and staged with :func:`fault_stage` (``simulate(..., inputs=[faults.fault_stage(name, ...)])``); ``ctx`` is an
:class:`~diffswarm.core.inputs.InputContext` (the rows, per-run random draws, the stage's memory).
Each iteration a reset stage starts from "nothing fails" and every fault stage adds its part
(:func:`merge`: alive and link states are and-ed, noise factors multiplied). The stages use it as
data of the iteration:

- ``alive`` (B, N): a failed node neither senses nor communicates: it leaves every table
  (:func:`~diffswarm.stages.neighbors.available`), keeps its estimates, step size and noise
  estimate, and stops (or drifts at its last velocity); the metrics count live nodes only.
- ``link_up(table) -> (L,) bool``: which links of a table are up, decided from the two node
  identities (symmetric), not from the slot.
- ``noise_scale`` (B, N): the factor on each node's measurement noise (sensor outliers).
- ``adversary`` (B, N) and ``forge(values) -> values``: nodes that share false intermediate
  estimates (psi in ATC, w in CTA) while they sense and move honestly; the metrics count honest
  nodes only.

None means "nothing of this kind", and every consumer then does exactly what it does without faults. A fault model, for example::

    @fault_model("blackout")                 # every node silent during [start, stop)
    def blackout(i, ctx, *, start, stop):
        return Availability(alive=np.full((ctx.B, ctx.N), not start <= i < stop))
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from ..core.inputs import InputContext, label, purpose_of
from ..core.registry import Registry
from ..core.stage import writes

#: the registered fault models, name -> function
FAULT_MODELS = Registry("fault model")
#: the decorator that registers a fault model: ``@fault_model("name")``
fault_model = FAULT_MODELS.register

ATTACKS = ("decoy", "bias", "noise")
FAILED_MOTION = ("stop", "drift")


@dataclass(frozen=True)
class Availability:
    """What fails at one iteration (see the module docstring); None in a field: nothing of that kind.

    Parameters
    ----------
    alive : numpy.ndarray, optional
        (B, N) bool, the nodes that sense and communicate.
    link_up : callable, optional
        ``link_up(table) -> (L,) bool``, the table's links that are up.
    noise_scale : numpy.ndarray, optional
        (B, N) factor on each node's measurement noise.
    adversary : numpy.ndarray, optional
        (B, N) bool, the nodes that share forged estimates.
    forge : callable, optional
        ``forge(values (B, N, M)) -> (B, N, M)``, what the nodes share (forged on adversaries).
    """

    alive: np.ndarray | None = None  # (B, N) bool
    link_up: object = None  # callable(table) -> (B, N, K) bool: which of the table's links are up
    noise_scale: np.ndarray | None = None  # (B, N) factor on each node's measurement noise
    adversary: np.ndarray | None = None  # (B, N) bool: nodes that share forged estimates
    forge: object = None  # callable(values (B, N, M)) -> what the nodes share (forged on adversaries)

    def counted(self) -> np.ndarray | None:
        """(B, N) the nodes the metrics average over: alive and honest (None: all).

        Returns
        -------
        numpy.ndarray or None
            (B, N) bool, or None when every node counts.
        """
        if self.adversary is None:
            return self.alive
        honest = ~self.adversary
        return honest if self.alive is None else honest & self.alive


NOTHING_FAILS = Availability()


def merge(a: Availability, b: Availability) -> Availability:
    """Both availabilities at once: a node is alive (a link up, a node honest) if it is so in both.

    alive and link states are and-ed, noise factors multiplied, adversaries or-ed.

    Parameters
    ----------
    a, b : Availability
        The two parts.

    Returns
    -------
    Availability
        Their combination.

    Raises
    ------
    ValueError
        When both carry a ``forge`` (two attack models).
    """
    if b is NOTHING_FAILS:
        return a
    if a is NOTHING_FAILS:
        return b

    def both(x, y, op):
        return y if x is None else x if y is None else op(x, y)

    def links(t):
        return a.link_up(t) & b.link_up(t)

    if a.forge is not None and b.forge is not None:
        raise ValueError("two attack models at once: combine them into one")
    return Availability(alive=both(a.alive, b.alive, np.logical_and),
                        link_up=b.link_up if a.link_up is None else a.link_up if b.link_up is None else links,
                        noise_scale=both(a.noise_scale, b.noise_scale, np.multiply),
                        adversary=both(a.adversary, b.adversary, np.logical_or),
                        forge=a.forge if b.forge is None else b.forge)


# ----------------------------------------------------------------------------------------------
# the models


@fault_model("none")
def none(i, ctx):
    """Every node alive, every link up, no corrupted data.

    Parameters
    ----------
    i : int
        Iteration.
    ctx : InputContext
        The rows, per-run draws and the stage's memory.

    Returns
    -------
    Availability
        NOTHING_FAILS.
    """
    return NOTHING_FAILS


@fault_model("scheduled")
def scheduled(i, ctx, *, nodes, at, recover=-1):
    """Nodes ``nodes`` fail at iteration ``at`` and, if ``recover`` >= 0, come back at ``recover``.

    Parameters
    ----------
    i : int
        Iteration.
    ctx : InputContext
        The rows, per-run draws and the stage's memory.
    nodes : sequence of int
        The failing nodes.
    at : int
        Iteration of the failure.
    recover : int, optional
        Iteration of the recovery; -1: never.

    Returns
    -------
    Availability
        ``alive`` (B, N).
    """
    alive = np.ones((ctx.B, ctx.N), bool)
    if i >= at and (recover < 0 or i < recover):
        alive[:, list(nodes)] = False
    return Availability(alive=alive)


@fault_model("markov")
def markov(i, ctx, *, p_fail, p_recover):
    """Each node an on/off Markov chain, stepped every iteration from 'all alive' at i = -1: a live
    node fails with probability p_fail, a failed one recovers with probability p_recover
    (N uniforms per run and iteration from the run's input stream).

    Parameters
    ----------
    i : int
        Iteration.
    ctx : InputContext
        The rows, per-run draws and the stage's memory.
    p_fail : float or numpy.ndarray
        Failure probability per iteration (scalar or (B, 1)).
    p_recover : float or numpy.ndarray
        Recovery probability per iteration (scalar or (B, 1)).

    Returns
    -------
    Availability
        ``alive`` (B, N), the chains' states.
    """
    up = ctx.memory.get("up")
    if up is None:
        up = np.ones((ctx.B, ctx.N), bool)
    u = ctx.uniform(ctx.N)
    up = np.where(up, u >= p_fail, u < p_recover)
    ctx.memory["up"] = up
    return Availability(alive=up)


@fault_model("links")
def links(i, ctx, *, p):
    """Each link absent with probability p per iteration, the same in both directions: link (k, l)
    of run j at iteration i is down when U(key_j, i, min(k, l), max(k, l)) < p, U a counter-based
    uniform (splitmix64 of the run's key, the iteration and the pair) and key_j one 64-bit draw of
    the run's input stream. No N x N array: a table decides only its own slots.

    Parameters
    ----------
    i : int
        Iteration.
    ctx : InputContext
        The rows, per-run draws and the stage's memory.
    p : float or numpy.ndarray
        Link-loss probability, one value or one per row ((B,) or (B, 1)).

    Returns
    -------
    Availability
        ``link_up``, deciding each slot of a table.
    """
    key = ctx.memory.get("key")
    if key is None:
        key = ctx.memory["key"] = ctx.per_run(lambda g: g.integers(0, 2**63, dtype=np.uint64))
    p = np.asarray(p, float).reshape(-1)  # one value, or one per row

    def link_up(table):
        u = link_uniforms(table.start, table.nbr, table.N, key, np.uint64(i))
        return u >= (table.of_rows(p) if p.size > 1 else p)

    return Availability(link_up=link_up)


@fault_model("outliers")
def outliers(i, ctx, *, p, scale):
    """A node's measurement noise is scaled by ``scale`` with probability p (each node and iteration).

    Parameters
    ----------
    i : int
        Iteration.
    ctx : InputContext
        The rows, per-run draws and the stage's memory.
    p : float or numpy.ndarray
        Outlier probability (scalar or (B, 1)).
    scale : float or numpy.ndarray
        Noise factor of an outlier (scalar or (B, 1)).

    Returns
    -------
    Availability
        ``noise_scale`` (B, N).
    """
    u = ctx.uniform(ctx.N)
    return Availability(noise_scale=np.where(u < p, np.asarray(scale, float), 1.0))


@fault_model("attack")
def attack(i, ctx, *, kind, nodes=(), fraction=0.0, decoy=None, bias=None, sigma=0.0, start=0):
    """Adversaries: ``nodes``, or a fraction of the nodes drawn per run (the first round(fraction N)
    of a random permutation from the run's input stream). From iteration ``start`` they share

    decoy: psi_l = decoy (a fixed false point);  bias: psi_l + bias;  noise: psi_l + sigma z, z ~ N(0, I)

    instead of their intermediate estimate, while they sense, adapt and move honestly.

    Parameters
    ----------
    i : int
        Iteration.
    ctx : InputContext
        The rows, per-run draws and the stage's memory.
    kind : str
        'decoy', 'bias' or 'noise'.
    nodes : sequence of int, optional
        The adversaries; empty: draw ``fraction`` of the nodes per run.
    fraction : float, optional
        Share of adversaries when ``nodes`` is empty.
    decoy : array_like, optional
        (M,) the false point of 'decoy'.
    bias : array_like, optional
        (M,) the offset of 'bias'.
    sigma : float, optional
        Noise standard deviation of 'noise'.
    start : int, optional
        First iteration of the attack.

    Returns
    -------
    Availability
        ``adversary`` (B, N) and, from ``start``, ``forge``.
    """
    liars = ctx.memory.get("liars")
    if liars is None:
        liars = np.zeros((ctx.B, ctx.N), bool)
        if len(nodes):
            liars[:, list(nodes)] = True
        else:
            n = int(round(fraction * ctx.N))
            order = ctx.per_run(lambda g: g.permutation(ctx.N))
            np.put_along_axis(liars, order[:, :n], True, axis=1)
        ctx.memory["liars"] = liars
    z = ctx.normal(ctx.N, ctx.M) if kind == "noise" else None  # drawn every iteration: a fixed stream
    if i < start:
        return Availability(adversary=liars)
    mask = liars[..., None]

    def forge(values):
        if kind == "decoy":
            fake = np.broadcast_to(np.asarray(decoy, float), values.shape)
        elif kind == "bias":
            fake = values + np.asarray(bias, float)
        else:
            fake = values + sigma * z
        return np.where(mask, fake, values)

    return Availability(adversary=liars, forge=forge)


@njit(parallel=True, cache=True, nogil=True)
def link_uniforms(start, nbr, N, key, i):
    """U in [0, 1) for every slot s of a table (CSR ``start``, ``nbr``; flat row b = r N + k,
    neighbour nbr[s] = r N + l) from (key[r], i, min(k, l), max(k, l)).

    Parameters
    ----------
    start : numpy.ndarray
        (B*N + 1,) int64 row offsets.
    nbr : numpy.ndarray
        (L,) int64 flat row of each slot's neighbour.
    N : int
        Nodes per batch row.
    key : numpy.ndarray
        (B,) uint64 key per batch row.
    i : numpy.uint64
        Iteration.

    Returns
    -------
    numpy.ndarray
        (L,) uniforms, the same for (k, l) and (l, k).
    """
    out = np.empty(nbr.size)
    for t in prange(start.size - 1):
        r = t // N
        k = t - r * N
        for s in range(start[t], start[t + 1]):
            l = nbr[s] - r * N
            lo, hi = (k, l) if k < l else (l, k)
            out[s] = _unit(_mix(key[r] ^ _mix(i ^ _mix(np.uint64(lo) * _GOLD + np.uint64(hi)))))
    return out


#: splitmix64's increment (2^64 / the golden ratio), also the counters' multiplier
_GOLD = np.uint64(0x9E3779B97F4A7C15)


@njit(cache=True, inline="always")
def _mix(z):
    """splitmix64's finaliser (Steele, Lea and Flood 2014)."""
    z = (z + _GOLD)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@njit(cache=True, inline="always")
def _unit(h):
    """A uniform on [0, 1) from 53 bits of a hash."""
    return (h >> np.uint64(11)) * (1.0 / 9007199254740992.0)


# ----------------------------------------------------------------------------------------------
# the stages


@writes('faults')
def reset():
    """The first input stage of every iteration: nothing fails until a fault stage says so.

    Returns
    -------
    dict
        ``faults``: NOTHING_FAILS.
    """
    return {"faults": NOTHING_FAILS}


@writes('faults', 'memory')
def availability(i, rows, w, x, faults, memory, *, fn, params, purpose):
    """A fault stage: this iteration's :class:`Availability` of model ``fn``, added to ``faults``.

    Parameters
    ----------
    i : int
        Iteration.
    rows : Rows
        Who each batch row is (point, algorithm, run).
    w : numpy.ndarray
        (B, N, M) estimates (for N and M).
    x : numpy.ndarray or None
        (B, N, M) positions x_{k,i} (None on static networks).
    faults : Availability
        What the earlier stages of the iteration decided.
    memory : dict or None
        The stage's memory from the last call.
    fn : callable
        The fault model.
    params : dict
        Its keyword parameters.
    purpose : int
        Stream id of the model's draws.

    Returns
    -------
    dict
        ``faults``: :func:`merge` of ``faults`` and the model's part; ``memory``: the stage's memory.
    """
    memory = {} if memory is None else memory
    ctx = InputContext(rows, w.shape[1], w.shape[2], memory, purpose, x=x, alive=faults.alive)
    return {"faults": merge(faults, fn(i, ctx, **params)), "memory": memory}


def fault_stage(name: str, **params):
    """The stage of fault model ``name`` with its parameters, for ``simulate(..., inputs=[...])``.

    Parameters
    ----------
    name : str
        A registered fault model.
    **params
        The model's keyword parameters.

    Returns
    -------
    Stage
        The bound stage (see :func:`diffswarm.core.stage.stage`).
    """
    from ..core.stage import stage as bind

    title = label("faults", name, params)
    return bind(availability, label=title, keeps=f"memory of {title}", fn=FAULT_MODELS[name], params=params,
                purpose=purpose_of(f"faults {name}"))


def from_config(faults, adversaries, params: dict, M: int) -> list:
    """The fault stages a scenario's ``faults`` and ``adversaries`` sections ask for (none by
    default); ``params``: the batch's per-row values (p_fail, p_link, ... as (B,) arrays). A
    random model runs when any row asks for it (rows with probability 0 then draw and do nothing).

    Parameters
    ----------
    faults : object
        The scenario's ``faults`` section.
    adversaries : object
        The scenario's ``adversaries`` section.
    params : dict
        Per-row values, each (B,).
    M : int
        Dimension (of the decoy and bias points).

    Returns
    -------
    list
        The fault stages, possibly empty.
    """
    col = lambda name: params[name][:, None]  # noqa: E731
    out = []
    if faults.nodes:
        out.append(fault_stage("scheduled", nodes=tuple(faults.nodes), at=faults.fail_at, recover=faults.recover_at))
    if (params["p_fail"] > 0).any():
        out.append(fault_stage("markov", p_fail=col("p_fail"), p_recover=col("p_recover")))
    if (params["p_link"] > 0).any():
        out.append(fault_stage("links", p=col("p_link")))
    if (params["p_outlier"] > 0).any():
        out.append(fault_stage("outliers", p=col("p_outlier"), scale=col("outlier_scale")))
    if adversaries.active:
        out.append(fault_stage("attack", kind=adversaries.attack, nodes=tuple(adversaries.nodes), fraction=adversaries.fraction,
                         decoy=adversaries.point("decoy", M), bias=adversaries.point("bias", M), sigma=adversaries.sigma,
                         start=adversaries.start_at))
    return out


def with_reset(inputs) -> tuple:
    """The input stages preceded by :func:`reset` (none without inputs: faults stay NOTHING_FAILS).

    Parameters
    ----------
    inputs : iterable of Stage
        The input stages.

    Returns
    -------
    tuple
        ``(reset, *inputs)``, or () when there are none.
    """
    from ..core.stage import stage as bind

    inputs = tuple(inputs)
    return ((bind(reset),) + inputs) if inputs else ()
