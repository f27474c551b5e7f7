"""The batch axis: every state array is (B, N, ...) with rows b = (point p, algorithm a, run r).

Row order is point-major, then algorithm, then run: b = (p A + a) R + r. A *point* is one set of
parameter values (a sweep point); all points of a batch share the array shapes and code paths, and
differ only in per-row parameters (mu, delta, xi, R, kappa, ...). Every point and algorithm of a
batch sees run r's draws (common random numbers), so a row's result is the same bit for bit
whichever other rows share its batch.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import SimpleNamespace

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

    def view(self, rows=slice(None), names=None) -> SimpleNamespace:
        """The per-row parameters of ``rows`` as columns (rows, 1) ready to broadcast against (rows, N)."""
        names = self.params if names is None else names
        return SimpleNamespace(**{n: _column(self.params[n][rows]) for n in names})

    def label(self, b: int, point_labels=None, run_ids=None) -> str:
        """Human name of row b (for divergence messages)."""
        A, R = len(self.algorithms), self.runs
        p, rest = divmod(b, A * R)
        a, r = divmod(rest, R)
        run = run_ids[r] if run_ids is not None else r
        where = f"{self.algorithms[a].name!r} run {run}"
        if self.points > 1:
            where = f"point {point_labels[p] if point_labels else p}, " + where
        return where


def _column(a: np.ndarray) -> np.ndarray:
    return a[:, None] if a.ndim == 1 else a
