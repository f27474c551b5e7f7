"""Which points run together, and the tasks: (group of points) x (chunk of runs).

A dimension is *batchable* when every axis on it is a per-row or per-point field (the scenario
schema's ``row=True`` fields, the mobile initial state and target, the static steps, noises and
weights): its points differ only in values the batch carries row by row, so they run as one
batch (a 10-value mu sweep is one batch, not ten). The other dimensions (nodes, n_nn,
iterations, the graph, ...) change array shapes or code paths: each of their values is its own
group. A group is thus a hyper-rectangle of the grid (a slice over every batchable dimension, one
index on every other one), and a task is a group x a contiguous chunk of runs, so that each task
writes one rectangular region of the store, made of whole Zarr chunks.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

from ..scenario.schema import row_fields
from .spec import Study


@dataclass(frozen=True)
class Group:
    """Grid indices fixed on the non-batchable dimensions (None on the batchable ones)."""

    id: int
    fixed: tuple

    def region(self, study: Study) -> tuple:
        """(start, stop) per dimension."""
        return tuple((0, n) if f is None else (f, f + 1) for f, n in zip(self.fixed, study.shape))

    def indices(self, study: Study) -> list:
        """The grid indices of the group's points, in C order over the region."""
        return list(itertools.product(*(range(a, b) for a, b in self.region(study))))


@dataclass(frozen=True)
class Task:
    """One unit of work: a group's points x runs [r0, r1) of 0..runs-1."""

    id: str
    group: int
    runs: tuple


def batchable_paths(study: Study) -> set:
    from ..mobile import PER_POINT
    from ..static import STATIC_PER_POINT

    per_point = STATIC_PER_POINT if study.kind == "static" else PER_POINT
    return set(row_fields(study.base)) | set(per_point)


def batchable(study: Study) -> tuple:
    """Per dimension: whether its points can share a batch."""
    ok = batchable_paths(study)

    def fits(path):
        return path in ok or path.split(".", 1)[0] in ok  # a per-point section (e.g. `initial`)

    return tuple(all(fits(a.path) for a in d.axes) for d in study.dims)


def groups(study: Study) -> list:
    flags = batchable(study)
    ranges = [[None] if b else range(n) for b, n in zip(flags, study.shape)]
    return [Group(g, fixed) for g, fixed in enumerate(itertools.product(*ranges))]


def auto_runs_per_task(study: Study, workers: int = 1) -> int:
    """Runs per task: the engine's memory-bounded chunk for the largest group, and, with several
    ``workers``, small enough that each gets at least two tasks when the runs allow it."""
    gs = groups(study)
    rows = max(len(g.indices(study)) for g in gs) * len(study.algorithms)
    if study.kind == "static":
        c = max(1, 8_000_000 // max(1, rows * 64 * study.base.data.taps))
    else:
        from ..mobile import default_chunk

        c = min(default_chunk(study.point(g.indices(study)[0]), study.runs, rows) for g in gs)
    want = 2 * workers if workers > 1 else 1  # inline: the largest batch the memory allows
    if len(gs) < want:
        c = min(c, math.ceil(study.runs / math.ceil(want / len(gs))))
    return int(max(1, min(study.runs, c)))


def check_memory(study: Study, runs_per_task: int) -> None:
    """The memory pre-flight of every group's task, before anything runs."""
    from ..core import budget

    for g in groups(study):
        ix = g.indices(study)
        cfg = study.point(ix[0])
        if study.kind == "static":
            from ..static import memory_needed

            N = cfg.graph.nodes if cfg.graph.kind == "geometric" else 0
            parts, fields = memory_needed(cfg, N, len(ix), runs_per_task, keep_runs=True)
        else:
            from ..mobile import memory_needed

            parts, fields = memory_needed(cfg, len(ix), runs_per_task, keep_runs=True)
        budget.check(parts, fields, hint="runs_per_task")


def tasks(study: Study, runs_per_task: int) -> list:
    """Every task of the study (group-major, runs in order)."""
    R = study.runs
    return [Task(f"g{g.id:05d}-r{r0:07d}", g.id, (r0, min(R, r0 + runs_per_task)))
            for g in groups(study) for r0 in range(0, R, runs_per_task)]


__all__ = ["Group", "Task", "auto_runs_per_task", "batchable", "groups", "tasks"]
