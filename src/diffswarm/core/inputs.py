"""What an input stage (a target trajectory, a fault or attack model) sees: :class:`InputContext`.

Input stages make the world change: w°(i) moves, nodes fail, links drop, nodes lie. Their random
draws come from each run's own input stream, child (run, INPUT_STREAM, purpose) of
SeedSequence(seed), apart from the run's noise (:mod:`diffswarm.core.batch`); ``purpose`` is a
stable hash of the stage's name, so two input stages never share draws. Draws are made per run and
tiled to the rows, so every point and algorithm of a run sees the same failures and the same
random walk (common random numbers), and run j's draws do not depend on the other runs of its
batch. A stage's ``memory`` (a dict) lives for the whole simulation of a batch.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np

from .batch import Rows


def purpose_of(name: str) -> int:
    """A stable stream id for an input stage called ``name`` (crc32: the same on every machine).

    Parameters
    ----------
    name : str
        The input stage's name.

    Returns
    -------
    int
        crc32 of the UTF-8 name.
    """
    return zlib.crc32(name.encode("utf-8"))


def label(kind: str, name: str, params: dict) -> str:
    """'target circle(radius=30.0, ...)': how an input stage is named (in a Dataset's attributes,
    and in the state name of its memory).

    Parameters
    ----------
    kind : str
        The stage kind, e.g. 'target' or 'fault'.
    name : str
        The stage's registered name.
    params : dict
        Its parameters, name -> value.

    Returns
    -------
    str
        ``"kind name(k=v, ...)"``.
    """
    args = ", ".join(f"{k}={np.asarray(v).tolist()!r}" for k, v in params.items())
    return f"{kind} {name}({args})"


@dataclass
class InputContext:
    """The batch and the swarm as an input stage sees them at the start of iteration i."""

    rows: Rows  # who each row is (point, algorithm, run)
    N: int  # nodes
    M: int  # dimension of w
    memory: dict  # the stage's own state across iterations
    purpose: int  # its stream id
    x: np.ndarray | None = None  # (B, N, M) positions x_{k,i} (None on static networks)
    alive: np.ndarray | None = None  # (B, N) nodes alive this iteration (None: all)
    dt: np.ndarray | float = 1.0  # time step per row (B, 1) (1 on static networks)
    v_prev: np.ndarray | None = None  # (B, M) the target's velocity (w°(i-1) - w°(i-2))/dt (trajectories)

    @property
    def B(self) -> int:
        """B, the number of batch rows."""
        return self.rows.B

    def _generators(self):
        gens = self.memory.get("_generators")
        if gens is None:
            gens = self.memory["_generators"] = self.rows.generators(self.purpose)
        return gens

    def per_run(self, fn) -> np.ndarray:
        """fn(generator) -> array for each run, stacked and tiled to rows (B, ...): any per-run draw.

        Parameters
        ----------
        fn : callable
            fn(generator) -> array of shape (...), one run's draw.

        Returns
        -------
        numpy.ndarray
            (B, ...) the run draws, tiled to rows.
        """
        return self.rows.tile(np.stack([fn(g) for g in self._generators()]))

    def normal(self, *shape) -> np.ndarray:
        """Standard normals (B, *shape): one block per run from its input stream, tiled to rows.

        Parameters
        ----------
        *shape : int
            Shape of one run's draw.

        Returns
        -------
        numpy.ndarray
            (B, *shape) standard normals.
        """
        return self.per_run(lambda g: g.standard_normal(shape))

    def uniform(self, *shape) -> np.ndarray:
        """Uniforms on [0, 1) (B, *shape), per run as :meth:`normal`.

        Parameters
        ----------
        *shape : int
            Shape of one run's draw.

        Returns
        -------
        numpy.ndarray
            (B, *shape) uniforms on [0, 1).
        """
        return self.per_run(lambda g: g.random(shape))
