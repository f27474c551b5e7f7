"""The batch axis: every state array is (B, N, ...) with rows b = (point p, algorithm a, run r).

Row order is point-major, then algorithm, then run: b = (p A + a) n_runs + r. A *point* is one set of
parameter values (a sweep point); all points of a batch share the array shapes and code paths, and
differ only in per-row parameters (mu, delta, xi, R, kappa, ...). Every point and algorithm of a
batch sees run r's draws (common random numbers), so a row's result is the same bit for bit
whichever other rows share its batch.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Batch:
    """The rows of one batch: P points x A algorithms x runs, in point-major row order.

    Row b = (p A + a) runs + r holds point p, algorithm a and run r; B = P A runs rows in all.

    Parameters
    ----------
    points : int
        P, the number of parameter points (sweep points) in the batch.
    algorithms : tuple
        The A ``Algorithm`` objects, in row order within each point.
    runs : int
        The number of Monte Carlo runs of the batch.
    params : dict, optional
        Per-row parameter values, name -> (B,) or (B, N) array.
    """
    points: int  # P
    algorithms: tuple  # A Algorithm objects
    runs: int  # the runs of this batch
    params: dict = field(default_factory=dict)  # name -> (B,) or (B, N) per-row values

    @property
    def size(self) -> int:
        """B = P A runs rows."""
        return self.points * len(self.algorithms) * self.runs

    def tile(self, per_run: np.ndarray) -> np.ndarray:
        """Per-run array (runs, ...) -> per-row (B, ...): every point and algorithm sees the same draws.

        Parameters
        ----------
        per_run : numpy.ndarray
            (runs, ...) values, one per run.

        Returns
        -------
        numpy.ndarray
            (B, ...) values, run r's repeated for every point and algorithm.
        """
        n = self.points * len(self.algorithms)
        return np.concatenate([per_run] * n) if n > 1 else per_run

    def tile_points(self, per_point: list) -> np.ndarray:
        """Per-point arrays [(runs, ...)] * P -> per-row (B, ...) (each point's rows for every algorithm).

        Parameters
        ----------
        per_point : list of numpy.ndarray
            P arrays of shape (runs, ...), one per point.

        Returns
        -------
        numpy.ndarray
            (B, ...) values, each point's repeated for each of its A algorithms.
        """
        A = len(self.algorithms)
        parts = [a for a in per_point for _ in range(A)]
        return np.concatenate(parts) if len(parts) > 1 else parts[0]

    def algorithm_of_rows(self) -> np.ndarray:
        """(B,) index a of each row's algorithm.

        Returns
        -------
        numpy.ndarray
            (B,) int algorithm index a of every row.
        """
        A, n_runs = len(self.algorithms), self.runs
        return np.tile(np.repeat(np.arange(A), n_runs), self.points)

    def flag(self, attr: str) -> np.ndarray:
        """(B,) value of an Algorithm attribute per row (e.g. 'cooperative').

        Parameters
        ----------
        attr : str
            Name of the ``Algorithm`` attribute.

        Returns
        -------
        numpy.ndarray
            (B,) the attribute of each row's algorithm.
        """
        vals = np.array([getattr(a, attr) for a in self.algorithms])
        return vals[self.algorithm_of_rows()]

    def groups(self, key) -> list:
        """[(value, rows)] over the distinct values of key(algorithm); rows is a slice when the rows
        are contiguous (no copy), else an index array. One group when all algorithms agree.

        Parameters
        ----------
        key : callable
            Algorithm -> hashable value; rows are grouped by it.

        Returns
        -------
        list of tuple
            ``(value, rows)`` pairs in order of first appearance; ``rows`` is a slice or a (B_g,) index
            array.
        """
        a_of = self.algorithm_of_rows()
        values = [key(a) for a in self.algorithms]
        out = []
        for v in dict.fromkeys(values):
            sel = np.flatnonzero(np.isin(a_of, [j for j, u in enumerate(values) if u == v]))
            if sel.size == self.size:
                rows = slice(None)
            elif sel[-1] - sel[0] + 1 == sel.size:
                rows = slice(int(sel[0]), int(sel[-1]) + 1)
            else:
                rows = sel
            out.append((v, rows))
        return out

    def label(self, b: int, run_ids=None) -> str:
        """Human name of row b (for divergence messages).

        Parameters
        ----------
        b : int
            Row index, 0 <= b < B.
        run_ids : sequence of int, optional
            The batch's run ids (default: the position r within the batch).

        Returns
        -------
        str
            E.g. ``"point 1, 'atc' run 7"`` (no point when P = 1).
        """
        A, n_runs = len(self.algorithms), self.runs
        p, rest = divmod(b, A * n_runs)
        a, r = divmod(rest, n_runs)
        run = run_ids[r] if run_ids is not None else r
        where = f"{self.algorithms[a].name!r} run {run}"
        return f"point {p}, " + where if self.points > 1 else where

    def rows(self, run_ids, seed: int) -> Rows:
        """Who each row is: its point, algorithm and run id (what input stages need).

        Parameters
        ----------
        run_ids : sequence of int
            The ``runs`` run ids of the batch, in row order.
        seed : int
            The master seed of the experiment.

        Returns
        -------
        Rows
            Point, algorithm and run id of each of the B rows.
        """
        A, n_runs = len(self.algorithms), self.runs
        b = np.arange(self.size)
        return Rows(point=b // (A * n_runs), algorithm=self.algorithm_of_rows(), run=np.asarray(run_ids, np.int64)[b % n_runs],
                    run_ids=tuple(int(j) for j in run_ids), seed=int(seed), tile=self.tile)


#: spawn-key tag of the input stages' streams (trajectories, fault models): apart from the noise
INPUT_STREAM = 2**32 - 2


@dataclass(frozen=True)
class Rows:
    """The identity of every batch row, for stages whose inputs depend on the run (random faults,
    random-walk targets): ``point``, ``algorithm`` (index) and ``run`` (id), each (B,)."""

    point: np.ndarray
    algorithm: np.ndarray
    run: np.ndarray
    run_ids: tuple  # the batch's runs, in row order within each (point, algorithm)
    seed: int
    tile: object  # per-run (runs, ...) -> per-row (B, ...), as Batch.tile

    @property
    def B(self) -> int:
        """B, the number of rows."""
        return self.run.size

    def generators(self, purpose: int = 0) -> list:
        """One generator per run of the batch for an input stage: child (run, INPUT_STREAM, purpose)
        of SeedSequence(seed), apart from the run's noise. Draw per run, then ``tile`` to rows, so
        every point and algorithm of a run sees the same input (common random numbers).

        Parameters
        ----------
        purpose : int, optional
            Tag that separates independent input streams of the same run.

        Returns
        -------
        list of numpy.random.Generator
            One generator per run id, in ``run_ids`` order.
        """
        return [np.random.Generator(np.random.PCG64(np.random.SeedSequence(self.seed, spawn_key=(j, INPUT_STREAM, int(purpose)))))
                for j in self.run_ids]


def column(a: np.ndarray) -> np.ndarray:
    """A per-row parameter (B,) as a column (B, 1) that broadcasts against (B, N); (B, N) stays.

    Parameters
    ----------
    a : numpy.ndarray
        (B,) or (B, N) per-row values.

    Returns
    -------
    numpy.ndarray
        (B, 1) view of a 1-D ``a``, else ``a`` itself.
    """
    return a[:, None] if a.ndim == 1 else a


def take_rows(a, rows):
    """a[rows] for an array (None stays None); the whole batch (slice(None)) is the array itself.

    Parameters
    ----------
    a : numpy.ndarray or None
        (B, ...) array.
    rows : slice or numpy.ndarray
        Row selection, as returned by :meth:`Batch.groups`.

    Returns
    -------
    numpy.ndarray or None
        ``a[rows]``, or ``a`` itself when ``rows`` is the whole batch or ``a`` is None.
    """
    if a is None or (isinstance(rows, slice) and rows == slice(None)):
        return a
    return a[rows]
