"""The target w°(i) that the network estimates (and, when mobile, pursues): a trajectory stage.

A trajectory is ``fn(i, w_prev, rows, *, params...) -> w°(i)``, with w_prev = w°(i-1) (B, M)
(the initial position at i = 0), ``rows`` (:class:`~diffswarm.core.batch.Rows`: which point,
algorithm and run each row is, and per-run generators apart from the noise) and its parameters as
keyword-only arguments that broadcast against (B, M); register it with :func:`trajectory`. The
measurement at iteration i is of w°(i); the metrics compare against it.

    @trajectory("drift")                     # a new trajectory: one function and its name
    def drift(i, w_prev, rows, *, velocity):
        return w_prev + velocity if i > 0 else w_prev
"""

from __future__ import annotations

import numpy as np

from ..core.registry import Registry

TRAJECTORIES = Registry("target trajectory")
trajectory = TRAJECTORIES.register  # the decorator: @trajectory("name")


@trajectory("static")
def static(i, w_prev, rows):
    """w°(i) = w° (the seed's target, and a static network's unknown)."""
    return w_prev


@trajectory("jump")
def jump(i, w_prev, rows, *, w_before, w_after, change_at):
    """w°(i) = w_before for i < change_at, w_after from then on (tracking a sudden change)."""
    return w_after if i >= change_at else w_before


def initial(position, B: int) -> np.ndarray:
    """w°(-1) for every row, (B, M)."""
    w = np.asarray(position, float)
    return np.ascontiguousarray(np.broadcast_to(w, (B, w.shape[-1])))


def advance(i, w_o, rows, *, fn, params):
    """The trajectory stage: w°(i) (B, M) from w°(i-1); parameters broadcast against (B, M)."""
    return {"w_o": np.broadcast_to(fn(i, w_o, rows, **params), w_o.shape)}


def stage(name: str, **params):
    """The stage of trajectory ``name`` with its parameters, for ``simulate(..., inputs=[...])``."""
    from dataclasses import replace

    from ..engine import stage as bind

    return replace(bind(advance, fn=TRAJECTORIES[name], params=params), name=_label("target", name, params))


def _label(kind, name, params):
    """'target circle(radius=30.0, ...)': how an input stage is named in a Dataset's attributes."""
    args = ", ".join(f"{k}={np.asarray(v).tolist()!r}" for k, v in params.items())
    return f"{kind} {name}({args})"
