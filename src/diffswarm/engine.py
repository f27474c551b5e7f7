"""The engine: runs a sequence of stages over a state declared once, and owns nothing else.

A :class:`Stage` is a pure function of explicit parameters (bound when the composition is built)
and of the state it reads (looked up by argument name); it returns a dict of what it changes.
One iteration runs the stages in order over the namespace ``ns``, then records the metrics,
checks the guard and commits the carried names (x_{k,i+1} becomes x). The compositions live in
:mod:`diffswarm.mobile` and :mod:`diffswarm.static`; the stages in :mod:`diffswarm.stages`.

The state (model.md 2.2), every array with the batch row first:

=========  ===========  ==================================================================
name       shape        meaning at the start of iteration i
=========  ===========  ==================================================================
i          int          the iteration
z          (B, N, ...)  this iteration's standard normals (the run's noise, tiled over rows)
w_o        (B, M)       w°(i-1), the target (a trajectory stage moves it to w°(i))
w          (B, N, M)    w_{k,i-1}, the estimates
mu         (B, N)       mu_{k,i-1}, the step sizes
sig2       (B, N)       sigma^2-hat_{k,i-1}, the noise-variance estimates
x, v       (B, N, M)    x_{k,i}, v_{k,i} (mobile networks; absent on static ones)
vg         (B, N, M)    v^g_{k,i-1}, the centre-of-gravity velocity estimates (mobile)
w_o, v_o   (B, M)       w°(i-1) and the target's velocity (w°(i-1) - w°(i-2))/dt (zero at the start)
memory     any          state a rule keeps across iterations (e.g. adaptive weights' pair memory)
geom       Geometry     the previous iteration's geometric neighbourhoods (a search hint)
rows       Rows         who each batch row is (point, algorithm, run): the per-run streams of inputs
channel    Link         this iteration's communication link (None: exact, synchronous; stages/channel.py)
=========  ===========  ==================================================================

``diverged`` (B,) marks the rows that have diverged (see :func:`run`).

``faults`` is this iteration's :class:`~diffswarm.stages.faults.Availability` (who is alive, which
links are up, whose data or messages are corrupted): "nothing fails" unless input stages run, in
which case a reset stage clears it first each iteration and every fault stage adds to it. A stage
that keeps its own state across iterations (a Markov chain of failures, a random walk's stream)
names it with ``keeps``: its argument ``memory`` is read from, and its output ``memory`` written
to, that state name, which starts as None.

A stage declares what it writes (``@writes(...)`` on its function, :mod:`diffswarm.core.stage`,
or ``stage(fn, writes=...)``). When a composition is run it is checked first
(:meth:`Composition.check`): every name a stage reads must be state or written by an earlier
stage, else a :class:`~diffswarm.errors.CompositionError` names the stage, the missing name and
what is available. :func:`insert` places a caller's stages before or after any named stage.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .core.record import DEFINED, Curves, guard
from .core.stage import Stage, stage, writes  # noqa: F401  (the engine's vocabulary, re-exported)
from .core.threads import Governor
from .errors import CompositionError, SimulationDiverged

#: where :func:`insert` may place a stage, relative to a named one
PLACES = ("before", "after")


def insert(stages: tuple, extra) -> tuple:
    """``stages`` with the caller's stages placed before or after named ones.

    Parameters
    ----------
    stages : tuple of Stage
        A composition's stages.
    extra : dict or None
        ``{"after": {"sense": fn_or_stage_or_list}, "before": {"diffuse": ...}}``; a plain
        function becomes ``stage(fn)`` (its arguments read from the state by name).

    Returns
    -------
    tuple of Stage
    """
    if not extra:
        return tuple(stages)
    if not isinstance(extra, dict) or set(extra) - set(PLACES):
        raise CompositionError(f"stages must be a dict with keys {' or '.join(repr(p) for p in PLACES)}, "
                               f"e.g. {{'after': {{'sense': fn}}}}, got {extra!r}")
    names = [st.name for st in stages]
    out = list(stages)
    for place in PLACES:
        table = extra.get(place, {})
        if not isinstance(table, dict):
            raise CompositionError(f"stages[{place!r}] must map a stage name to a stage, got {table!r}")
        for anchor, added in table.items():
            if anchor not in names:
                raise CompositionError(f"stages[{place!r}]: no stage named {anchor!r}; this composition's stages: "
                                       f"{', '.join(names)}")
            added = list(added) if isinstance(added, (list, tuple)) else [added]
            added = [a if isinstance(a, Stage) else stage(a) for a in added]
            j = next(j for j, st in enumerate(out) if st.name == anchor)
            out[j + (place == "after"):j + (place == "after")] = added
    return tuple(out)


@dataclass(frozen=True)
class Composition:
    """What a kind of network does in one iteration, and what it records.

    Parameters
    ----------
    stages : tuple of Stage
        Run in order each iteration.
    metrics : callable
        ns -> {name: (B,) values}, this iteration's per-row metrics.
    guard : tuple of str
        The metric names whose non-finite value means divergence (the first also takes the limit).
    carry : dict, optional
        dst <- src state names, committed at the end of an iteration (e.g. x <- x_next).
    observers : tuple of callable, optional
        observe(ns, i), called after the metrics (snapshots, error accumulators).
    divergence : float, optional
        A row diverged when guard[0] passes this multiple of max(its first value, 1); 0 is off.
    """

    stages: tuple  # Stage, run in order
    metrics: Callable  # ns -> {name: (B,) values}
    guard: tuple  # metric names whose non-finite value means divergence
    carry: dict = field(default_factory=dict)  # name <- name, committed at the end of an iteration
    observers: tuple = ()  # callables (ns, i), e.g. snapshots and error accumulators
    divergence: float = 0.0  # diverged when guard[0] passes this multiple of max(its first value, 1); 0: off

    def check(self, state) -> None:
        """Refuse a composition in which a stage reads a name that neither the state nor an
        earlier stage provides (:class:`~diffswarm.errors.CompositionError` naming the stage,
        the name and what is available).

        Parameters
        ----------
        state : iterable of str
            The names of the initial state.

        Raises
        ------
        CompositionError
            If a stage reads, or the composition carries, a name nothing provides.
        """
        known = set(state) | {"i", "z", "diverged"}
        known |= {st.keeps for st in self.stages if st.keeps}
        for st in self.stages:
            missing = [n for n in st.needs if n not in known]
            if missing:
                raise CompositionError(f"stage {st.name!r} reads {missing[0]!r}, which neither the state nor an earlier "
                                       f"stage provides; available: {', '.join(sorted(known))}")
            known |= set(st.outputs)
        for dst, src in self.carry.items():
            if src not in known:
                raise CompositionError(f"the composition carries {src!r} into {dst!r}, but no stage writes {src!r}")


def _row_arrays(ns: dict, B: int) -> list:
    """The state names holding per-row arrays (B, ...) of numbers: what a diverged row is reset in."""
    return [k for k, v in ns.items() if isinstance(v, np.ndarray) and v.ndim >= 1 and v.shape[0] == B
            and v.dtype.kind in "fb" and k != "diverged"]


def run(comp: Composition, ns: dict, draw: Callable, iterations: int, curves: Curves, runs: slice,
        P: int, A: int, describe: Callable, progress) -> list:
    """Run ``iterations`` iterations of ``comp`` from the state ``ns`` (modified in place).

    ``draw()`` gives this iteration's normals (B, ...). What a stage writes that is not a name of
    the initial state is this iteration's scratch and is dropped at its end, so a stage can never
    read a value left over from the previous iteration by mistake.

    A row whose guard metric turns non-finite (or passes the divergence limit) has diverged: from
    that iteration on its guard curves are +inf and its other curves NaN, and its state is reset
    each iteration to that of a live row (so the kernels only ever see finite numbers); every
    other row runs to the end. Returns [(row, iteration, reason, label)] of the rows that
    diverged, and stores their iterations in ``curves.diverged_at``.

    Parameters
    ----------
    comp : Composition
        The stages, metrics and guard.
    ns : dict
        The initial state (B rows), modified in place.
    draw : callable
        () -> (B, N, ...) this iteration's standard normals z.
    iterations : int
        T, the iterations to run.
    curves : Curves
        Where the per-row metrics are stored.
    runs : slice
        The positions of this chunk's runs on the curves' run axis.
    P, A : int
        Points and algorithms of the batch.
    describe : callable
        row b -> its human label (:meth:`~diffswarm.core.batch.Batch.label`).
    progress : object
        A bar with ``update(n)``.

    Returns
    -------
    list of tuple
        ``(row, iteration, reason, label)`` for each row that diverged.
    """
    for st in comp.stages:
        if st.keeps is not None:
            ns.setdefault(st.keeps, None)
    comp.check(ns)
    B = ns["w"].shape[0]
    dead = np.zeros(B, bool)
    at = np.full(B, -1, np.int64)
    ns["diverged"] = dead
    state = set(ns) | {"i", "z"}
    limit = None
    events = []
    with Governor() as threads:  # numba's thread count: fixed, or giving way to other work (core/threads.py)
        for i in range(iterations):
            threads.tick()
            ns["i"] = i
            ns["z"] = draw()
            with np.errstate(over="ignore", invalid="ignore"):
                for st in comp.stages:
                    out = st(ns)
                    if i == 0 and st.writes is not None and set(out) - set(st.outputs):
                        raise CompositionError(f"stage {st.name!r} returned {sorted(set(out) - set(st.outputs))[0]!r}, "
                                               f"which it does not declare (writes: {', '.join(st.outputs) or 'nothing'})")
                    ns.update(out)
                m = comp.metrics(ns)
            bad, blown = guard(m, comp.guard, limit)
            new = bad & ~dead
            if new.any():
                for b in np.flatnonzero(new):
                    events.append((int(b), i, f"{comp.guard[0]} passed simulation.divergence_factor x its first value"
                                   if blown[b] else "state became non-finite"))
                at[new] = i
                dead |= new
            if i == 0 and comp.divergence > 0:
                with np.errstate(invalid="ignore", over="ignore"):
                    limit = comp.divergence * np.maximum(np.nan_to_num(m[comp.guard[0]], nan=1.0), 1.0)
            if dead.any():
                m = _dead_metrics(m, dead, comp.guard)
            curves.store(m, i, runs, P, A)
            for observe in comp.observers:
                observe(ns, i)
            for dst, src in comp.carry.items():
                ns[dst] = ns[src]
            for name in [n for n in ns if n not in state]:
                del ns[name]
            progress.update(1)
            if dead.all():  # nothing left to compute: the rest is +inf / NaN, as this iteration's metrics now are
                for j in range(i + 1, iterations):
                    curves.store(m, j, runs, P, A)
                progress.update(iterations - i - 1)
                break
            if dead.any():
                _reset_dead(ns, dead, B)
    curves.store_divergence(at, runs, P, A)
    return [(b, i, why, describe(b)) for b, i, why in events]


def _dead_metrics(m: dict, dead: np.ndarray, guards) -> dict:
    """A diverged row's metrics: +inf for the guard metrics, NaN for the others."""
    out = dict(m)
    for k, v in m.items():
        if k.startswith("_") or not isinstance(v, np.ndarray) or v.dtype.kind != "f":
            continue
        out[k] = np.where(dead, np.inf if k in guards else np.nan, v)
    if DEFINED in m:
        out[DEFINED] = m[DEFINED] | dead
    return out


def _reset_dead(ns: dict, dead: np.ndarray, B: int) -> None:
    """Give the diverged rows the state of a live row, so that no kernel meets a NaN or inf."""
    src = int(np.flatnonzero(~dead)[0])
    for k in _row_arrays(ns, B):
        v = ns[k]
        if not v.flags.writeable:
            v = ns[k] = v.copy()
        v[dead] = v[src]


def run_chunks(run_ids, chunk: int, build: Callable, iterations: int, curves: Curves, P: int, A: int, progress,
               extra_stages=None):
    """Simulate the runs ``run_ids`` in chunks of ``chunk`` runs, one batch each.

    ``build(ids, start)`` gives (composition, initial state, draw, describe) for the runs ``ids``;
    ``extra_stages`` (see :func:`insert`) are placed in the composition. Returns a
    SimulationDiverged naming the rows that diverged (every other row ran to the end), or None.

    Parameters
    ----------
    run_ids : sequence of int
        The run ids to simulate.
    chunk : int
        Runs per batch.
    build : callable
        build(ids, start) -> (Composition, state, draw, describe) for a chunk.
    iterations : int
        T, the iterations per run.
    curves : Curves
        Where the per-row metrics are stored.
    P, A : int
        Points and algorithms of each batch.
    progress : object
        A bar with ``update(n)``.
    extra_stages : dict, optional
        Caller stages to place, as in :func:`insert`.

    Returns
    -------
    SimulationDiverged or None
        The rows that diverged, or None.
    """
    events = []
    for start in range(0, len(run_ids), chunk):
        sl = slice(start, min(len(run_ids), start + chunk))
        comp, ns, draw, describe = build(run_ids[sl], start)
        if extra_stages:
            comp = dataclasses.replace(comp, stages=insert(comp.stages, extra_stages))
        events += run(comp, ns, draw, iterations, curves, sl, P, A, describe, progress)
    return diverged(events)


def diverged(events) -> SimulationDiverged | None:
    """One SimulationDiverged for the rows that diverged (None if none did), grouped by iteration
    and reason, e.g. "state became non-finite at iteration 27 ('consensus' run 0, 'consensus' run 1)".

    Parameters
    ----------
    events : list of tuple
        ``(row, iteration, reason, label)`` as returned by :func:`run`.

    Returns
    -------
    SimulationDiverged or None
        The error (not raised) with ``iteration`` the first divergence, or None.
    """
    if not events:
        return None
    groups: dict = {}
    for _, i, why, label in sorted(events, key=lambda e: e[1]):
        groups.setdefault((i, why), []).append(label)
    parts = [f"{why} at iteration {i} ({', '.join(labels[:5])}{' ...' if len(labels) > 5 else ''})"
             for (i, why), labels in list(groups.items())[:3]]
    more = f"; and {len(groups) - 3} later group(s) of rows" if len(groups) > 3 else ""
    first = min(i for i, _ in groups)
    return SimulationDiverged("; ".join(parts) + more + "; every other row ran to the end", iteration=first)
