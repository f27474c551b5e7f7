"""Availability and corruption: which nodes are alive, which links are up, whose data are corrupted.

A fault model is ``fn(i, B, N, *, params...) -> Availability`` registered with
:func:`fault_model` and staged with :func:`stage` (``simulate(..., inputs=[faults.stage(name,
...)])``); the engine passes its result to the stages as data of this iteration:
``alive`` (B, N) to the neighbour tables (:func:`~diffswarm.stages.neighbors.available`) and the
motion law (a failed node stays where it is), ``link_up`` (B, N, K) to the tables, and
``noise_scale`` (B, N) to the sensing models. None means "nothing fails", and every consumer then
does exactly what it did without the hook.

    @fault_model("blackout")                 # every node silent during [start, stop)
    def blackout(i, B, N, *, start, stop):
        return Availability(alive=np.full((B, N), not start <= i < stop))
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
    link_up: np.ndarray | None = None  # (B, N, K) bool on the geometric table's slots
    noise_scale: np.ndarray | None = None  # (B, N) factor on each node's measurement noise


NOTHING_FAILS = Availability()


@fault_model("none")
def none(i, B, N):
    """Every node alive, every link up, no corrupted data."""
    return NOTHING_FAILS


def availability(i, w, *, fn, params):
    """The fault stage: this iteration's :class:`Availability` for the (B, N) nodes of the batch."""
    B, N = w.shape[:2]
    return {"faults": fn(i, B, N, **params)}


def stage(name: str, **params):
    """The stage of fault model ``name`` with its parameters, for ``simulate(..., inputs=[...])``."""
    from ..engine import stage as bind

    return bind(availability, fn=FAULT_MODELS[name], params=params)
