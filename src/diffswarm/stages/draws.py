"""The update orders' own random draws (an order that selects at random: partial diffusion's
entries, reduced communication's neighbours), counter-based like the channel's
(:mod:`~diffswarm.stages.channel`): ``op.draws`` holds each row's run key and the iteration, and a
draw is a hash of (key, iteration, tag, node k[, neighbour l][, entry]).

The key is the channel's: the first 64-bit word of the run's "communication" input stream (the
``Link.key`` of :func:`~diffswarm.stages.channel.link`), so an order draws the same with the
channel on or off, every algorithm and point of a run draws the same (common random numbers),
and a run's draws do not depend on its batch.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..core.batch import INPUT_STREAM
from ..core.inputs import purpose_of
from . import channel as _channel

#: the channel's stream id (its Link.key is the stream's first draw)
PURPOSE = purpose_of("communication")
#: the tags of the orders' draws, apart from the channel's (its tags are 1-37 in exchanges >= 0;
#: these are drawn with exchange 0)
ENTRIES_TAG, GRADIENT_TAG, NEIGHBOURS_TAG = 48, 49, 50


@lru_cache(maxsize=65536)
def _run_key(seed: int, run: int) -> int:
    """The key of run ``run``: the first word of its communication stream (as channel.link draws it)."""
    g = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(run, INPUT_STREAM, PURPOSE))))
    return int(g.integers(0, 2**63, dtype=np.uint64))


def run_keys(rows) -> np.ndarray:
    """Each batch row's run key (B,) uint64, the channel's ``Link.key`` of the same rows.

    Parameters
    ----------
    rows : Rows
        Who each batch row is (its run id and the seed).

    Returns
    -------
    numpy.ndarray
        (B,) uint64 keys, one per run tiled to the rows.
    """
    return rows.tile(np.array([_run_key(rows.seed, j) for j in rows.run_ids], dtype=np.uint64))


@dataclass(frozen=True)
class Draws:
    """The counter-based draws of iteration ``i`` for a batch's rows.

    Parameters
    ----------
    key : numpy.ndarray
        (B,) uint64 run key of each row.
    i : int
        The iteration.
    """

    key: np.ndarray
    i: int

    def select(self, rows) -> Draws:
        """The draws of some batch rows (a slice or an index array).

        Parameters
        ----------
        rows : slice or numpy.ndarray
            The rows.

        Returns
        -------
        Draws
        """
        return Draws(self.key[rows], self.i)

    def node_uniforms(self, tag: int, N: int, M: int) -> np.ndarray:
        """Uniforms on [0, 1), one per (row, node k, entry m), from (key, i, tag, k, m).

        Parameters
        ----------
        tag : int
            What is drawn (e.g. :data:`ENTRIES_TAG`).
        N, M : int
            Nodes and entries.

        Returns
        -------
        numpy.ndarray
            (B, N, M) uniforms.
        """
        return _channel.node_uniforms(self.key, _channel._counter(self.i, 0, tag), N, M)

    def slot_uniforms(self, table, tag: int) -> np.ndarray:
        """Uniforms on [0, 1), one per directed link l -> k (slot of k), from (key, i, tag, k, l).

        Parameters
        ----------
        table : Table
            The neighbourhoods.
        tag : int
            What is drawn (e.g. :data:`NEIGHBOURS_TAG`).

        Returns
        -------
        numpy.ndarray
            (L,) uniforms (the unused slots' too).
        """
        return _channel.slot_uniforms(table.start, table.nbr, table.N, self.key, _channel._counter(self.i, 0, tag))
