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
=========  ===========  ==================================================================

``faults`` is this iteration's :class:`~diffswarm.stages.faults.Availability` (who is alive, which
links are up, whose data or messages are corrupted): "nothing fails" unless input stages run, in
which case a reset stage clears it first each iteration and every fault stage adds to it. A stage
that keeps its own state across iterations (a Markov chain of failures, a random walk's stream)
names it with ``keeps``: its argument ``memory`` is read from, and its output ``memory`` written
to, that state name, which starts as None.
"""

from __future__ import annotations

import functools
import inspect
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .core.record import Curves, guard
from .core.threads import Governor
from .errors import SimulationDiverged


@dataclass(frozen=True)
class Stage:
    """A function of the state names it reads; its parameters are bound already."""

    name: str
    fn: Callable
    reads: tuple
    keeps: str | None = None  # the state name of its own memory (its argument and output ``memory``)

    def __call__(self, ns: dict) -> dict:
        if self.keeps is None:
            return self.fn(**{k: ns[k] for k in self.reads})
        out = self.fn(**{k: ns[self.keeps if k == "memory" else k] for k in self.reads})
        if "memory" in out:
            out[self.keeps] = out.pop("memory")
        return out


def stage(fn: Callable, /, *, label: str | None = None, keeps: str | None = None, **params) -> Stage:
    """Bind ``params`` to ``fn``; every other argument is read from the state by its name.
    ``label`` names the stage (default: the function's name); ``keeps``: see :class:`Stage`."""
    sig = inspect.signature(fn)
    unknown = set(params) - set(sig.parameters)
    if unknown:
        raise TypeError(f"{fn.__name__} has no parameter(s) {sorted(unknown)}")
    reads = tuple(n for n in sig.parameters if n not in params)
    return Stage(label or fn.__name__, functools.partial(fn, **params) if params else fn, reads, keeps)


@dataclass(frozen=True)
class Composition:
    """What a kind of network does in one iteration, and what it records."""

    stages: tuple  # Stage, run in order
    metrics: Callable  # ns -> {name: (B,) values}
    guard: tuple  # metric names whose non-finite value means divergence
    carry: dict = field(default_factory=dict)  # name <- name, committed at the end of an iteration
    observers: tuple = ()  # callables (ns, i), e.g. snapshots and error accumulators
    divergence: float = 0.0  # diverged when guard[0] passes this multiple of max(its first value, 1); 0: off


def run(comp: Composition, ns: dict, draw: Callable, iterations: int, curves: Curves, runs: slice,
        P: int, A: int, describe: Callable, progress) -> None:
    """Run ``iterations`` iterations of ``comp`` from the state ``ns`` (modified in place).

    ``draw()`` gives this iteration's normals (B, ...). What a stage writes that is not a name of
    the initial state is this iteration's scratch and is dropped at its end, so a stage can never
    read a value left over from the previous iteration by mistake. Raises SimulationDiverged,
    after recording every finite iteration, when a guard metric turns non-finite.
    """
    for st in comp.stages:
        if st.keeps is not None:
            ns.setdefault(st.keeps, None)
    state = set(ns) | {"i", "z"}
    limit = None
    with Governor() as threads:  # numba's thread count: fixed, or giving way to other work (core/threads.py)
        for i in range(iterations):
            threads.tick()
            ns["i"] = i
            ns["z"] = draw()
            with np.errstate(over="ignore", invalid="ignore"):
                for st in comp.stages:
                    ns.update(st(ns))
                m = comp.metrics(ns)
            guard(m, comp.guard, i, describe, limit)
            if i == 0 and comp.divergence > 0:
                limit = comp.divergence * np.maximum(np.nan_to_num(m[comp.guard[0]], nan=1.0), 1.0)
            curves.store(m, i, runs, P, A)
            for observe in comp.observers:
                observe(ns, i)
            for dst, src in comp.carry.items():
                ns[dst] = ns[src]
            for name in [n for n in ns if n not in state]:
                del ns[name]
            progress.update(1)


def run_chunks(run_ids, chunk: int, build: Callable, iterations: int, curves: Curves, P: int, A: int, progress):
    """Simulate the runs ``run_ids`` in chunks of ``chunk`` runs, one batch each.

    ``build(ids)`` gives (composition, initial state, draw, describe) for the runs ``ids``.
    Returns the SimulationDiverged that stopped the simulation, or None.
    """
    for start in range(0, len(run_ids), chunk):
        sl = slice(start, min(len(run_ids), start + chunk))
        comp, ns, draw, describe = build(run_ids[sl], start)
        try:
            run(comp, ns, draw, iterations, curves, sl, P, A, describe, progress)
        except SimulationDiverged as exc:
            return exc
    return None
