"""Randomness by construction (the brief's rule): run j draws only from child j of SeedSequence(seed).

``Generator(PCG64(SeedSequence(seed, spawn_key=(j,))))`` is child j of ``SeedSequence(seed).spawn(...)``,
so a run's draws do not depend on which runs share its batch, chunk or machine. Draws that must be
the same for every run (a fixed initial placement) come from a separate stream,
``SeedSequence(seed, spawn_key=(FIXED_STREAM, ...))``, never from a run's generator.
"""

from __future__ import annotations

import numpy as np

#: spawn-key prefix of the streams that every run shares (2**32 - 1: no run id can collide)
FIXED_STREAM = 2**32 - 1

_DRAW_BLOCK_SCALARS = 1 << 21  # standard normals per run and block: bounds memory, not results


def run_generators(seed: int, run_ids) -> list[np.random.Generator]:
    """Generator of run j = child j of SeedSequence(seed).

    Parameters
    ----------
    seed : int
        The master seed.
    run_ids : iterable of int
        The run ids j.

    Returns
    -------
    list of numpy.random.Generator
        ``Generator(PCG64(SeedSequence(seed, spawn_key=(j,))))`` for each j, in order.
    """
    return [np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(int(j),)))) for j in run_ids]


def shared_generator(seed: int, purpose: int = 0) -> np.random.Generator:
    """A generator shared by all runs (e.g. a placement fixed for all runs), apart from every run's stream.

    Parameters
    ----------
    seed : int
        The master seed.
    purpose : int, optional
        Tag that separates independent shared streams.

    Returns
    -------
    numpy.random.Generator
        Generator of ``SeedSequence(seed, spawn_key=(FIXED_STREAM, purpose))``.
    """
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(FIXED_STREAM, int(purpose)))))


class NoiseStream:
    """Standard normals of a fixed shape per iteration (e.g. (N, M)), per run from its own
    generator, drawn in blocks of iterations; the stream does not depend on the block size.

    Parameters
    ----------
    gens : sequence of numpy.random.Generator
        One generator per run (R in all).
    shape : tuple
        Shape of one run's draws per iteration, e.g. (N, M).
    iterations : int
        T, the number of iterations to be drawn (bounds the block size).
    """

    def __init__(self, gens, shape: tuple, iterations: int):
        per_it = int(np.prod(shape))
        self.gens = gens
        self.block_shape = (max(1, min(iterations, _DRAW_BLOCK_SCALARS // max(per_it, 1))),) + tuple(shape)
        self._buf, self._pos = None, 0

    def next(self) -> np.ndarray:
        """``(R, *shape)``: this iteration's normals of every run.

        Returns
        -------
        numpy.ndarray
            ``(R, *shape)`` standard normals, a view into the block buffer (overwritten by later calls).
        """
        if self._buf is None or self._pos == self._buf.shape[1]:
            if self._buf is None:
                self._buf = np.empty((len(self.gens),) + self.block_shape)
            for g, buf in zip(self.gens, self._buf):
                g.standard_normal(out=buf)
            self._pos = 0
        z = self._buf[:, self._pos]
        self._pos += 1
        return z
