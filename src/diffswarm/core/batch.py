"""The batch axis: every state array is (B, N, ...) with rows b = (point p, algorithm a, run r).

Row order is point-major, then algorithm, then run: b = (p A + a) R + r. A *point* is one set of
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
    points: int  # P
    algorithms: tuple  # A Algorithm objects
    runs: int  # R runs of this batch
    params: dict = field(default_factory=dict)  # name -> (B,) or (B, N) per-row values

    @property
    def size(self) -> int:
        """B = P A R rows."""
        return self.points * len(self.algorithms) * self.runs

    def tile(self, per_run: np.ndarray) -> np.ndarray:
        """Per-run array (R, ...) -> per-row (B, ...): every point and algorithm sees the same draws."""
        n = self.points * len(self.algorithms)
        return np.concatenate([per_run] * n) if n > 1 else per_run

    def tile_points(self, per_point: list) -> np.ndarray:
        """Per-point arrays [(R, ...)] * P -> per-row (B, ...) (each point's rows for every algorithm)."""
        A = len(self.algorithms)
        parts = [a for a in per_point for _ in range(A)]
        return np.concatenate(parts) if len(parts) > 1 else parts[0]

    def algorithm_of_rows(self) -> np.ndarray:
        """(B,) index a of each row's algorithm."""
        A, R = len(self.algorithms), self.runs
        return np.tile(np.repeat(np.arange(A), R), self.points)

    def flag(self, attr: str) -> np.ndarray:
        """(B,) value of an Algorithm attribute per row (e.g. 'cooperative')."""
        vals = np.array([getattr(a, attr) for a in self.algorithms])
        return vals[self.algorithm_of_rows()]

    def groups(self, key) -> list:
        """[(value, rows)] over the distinct values of key(algorithm); rows is a slice when the rows
        are contiguous (no copy), else an index array. One group when all algorithms agree."""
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
        """Human name of row b (for divergence messages)."""
        A, R = len(self.algorithms), self.runs
        p, rest = divmod(b, A * R)
        a, r = divmod(rest, R)
        run = run_ids[r] if run_ids is not None else r
        where = f"{self.algorithms[a].name!r} run {run}"
        return f"point {p}, " + where if self.points > 1 else where

    def rows(self, run_ids, seed: int) -> "Rows":
        """Who each row is: its point, algorithm and run id (what input stages need)."""
        A, R = len(self.algorithms), self.runs
        b = np.arange(self.size)
        return Rows(point=b // (A * R), algorithm=self.algorithm_of_rows(), run=np.asarray(run_ids, np.int64)[b % R],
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
    tile: object  # per-run (R, ...) -> per-row (B, ...), as Batch.tile

    @property
    def B(self) -> int:
        return self.run.size

    def generators(self, purpose: int = 0) -> list:
        """One generator per run of the batch for an input stage: child (run, INPUT_STREAM, purpose)
        of SeedSequence(seed), apart from the run's noise. Draw per run, then ``tile`` to rows, so
        every point and algorithm of a run sees the same input (common random numbers)."""
        return [np.random.Generator(np.random.PCG64(np.random.SeedSequence(self.seed, spawn_key=(j, INPUT_STREAM, int(purpose)))))
                for j in self.run_ids]


def column(a: np.ndarray) -> np.ndarray:
    """A per-row parameter (B,) as a column (B, 1) that broadcasts against (B, N); (B, N) stays."""
    return a[:, None] if a.ndim == 1 else a


def take_rows(a, rows):
    """a[rows] for an array (None stays None); the whole batch (slice(None)) is the array itself."""
    if a is None or (isinstance(rows, slice) and rows == slice(None)):
        return a
    return a[rows]
