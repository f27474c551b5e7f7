"""Availability and corruption: which nodes are alive, which links are up, whose data are corrupted.

A fault model is ``fn(i, rows, N, *, params...) -> Availability`` registered with
:func:`fault_model` and staged with :func:`stage` (``simulate(..., inputs=[faults.stage(name,
...)])``). ``rows`` (:class:`~diffswarm.core.batch.Rows`) says which point, algorithm and run
each of the B rows is, and gives per-run generators apart from the noise, so a random fault is
reproducible per run and the same for every algorithm of the run. The engine passes the result to
the stages as data of this iteration: ``alive`` (B, N) to the neighbour tables
(:func:`~diffswarm.stages.neighbors.available`), the combination weights, the centralised average
and the motion law (a failed node stays where it is); ``link_up(table)`` to the tables; and
``noise_scale`` (B, N) to the sensing models (and the true variance). None means "nothing fails",
and every consumer then does exactly what it did without the hook.

    @fault_model("blackout")                 # every node silent during [start, stop)
    def blackout(i, rows, N, *, start, stop):
        return Availability(alive=np.full((rows.B, N), not start <= i < stop))
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.registry import Registry

FAULT_MODELS = Registry("fault model")
fault_model = FAULT_MODELS.register  # the decorator: @fault_model("name")


@dataclass(frozen=True)
class Availability:
    alive: np.ndarray | None = None  # (B, N) bool
    link_up: object = None  # callable(table) -> (B, N, K) bool: which of the table's links are up
    noise_scale: np.ndarray | None = None  # (B, N) factor on each node's measurement noise


NOTHING_FAILS = Availability()


@fault_model("none")
def none(i, rows, N):
    """Every node alive, every link up, no corrupted data."""
    return NOTHING_FAILS


def availability(i, rows, w, *, fn, params):
    """The fault stage: this iteration's :class:`Availability` for the (B, N) nodes of the batch."""
    return {"faults": fn(i, rows, w.shape[1], **params)}


def stage(name: str, **params):
    """The stage of fault model ``name`` with its parameters, for ``simulate(..., inputs=[...])``."""
    from dataclasses import replace

    from ..engine import stage as bind
    from .target import _label

    return replace(bind(availability, fn=FAULT_MODELS[name], params=params), name=_label("faults", name, params))
