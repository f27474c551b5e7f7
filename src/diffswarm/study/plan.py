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
    """Grid indices fixed on the non-batchable dimensions (None on the batchable ones), and the
    region of the grid they leave: (start, stop) per dimension."""

    id: int
    fixed: tuple
    region: tuple

    def indices(self) -> list:
        """The grid indices of the group's points, in C order over the region.

        Returns
        -------
        list of tuple of int
            One grid index per point.
        """
        return list(itertools.product(*(range(a, b) for a, b in self.region)))


@dataclass(frozen=True)
class Task:
    """One unit of work: a group's points x runs [r0, r1) of 0..runs-1 (it carries its group, so
    that whoever runs or stores it needs no plan of its own)."""

    id: str
    group: Group
    runs: tuple


@dataclass(frozen=True)
class Plan:
    """A study's plan, computed once (:func:`make`): which dimensions batch, the groups, the runs
    per task and the tasks, group-major with runs in order."""

    batchable: tuple
    groups: tuple
    runs_per_task: int
    tasks: tuple

    def layout(self) -> dict:
        """What a store keeps of the plan: {task id: {"region": [[start, stop] per dimension],
        "runs": [r0, r1]}}.

        Returns
        -------
        dict
            Each task's region of the grid and its runs, by task id.
        """
        return {t.id: {"region": [list(r) for r in t.group.region], "runs": list(t.runs)} for t in self.tasks}


def make(study: Study, runs_per_task: int | None = None, workers: int = 1) -> Plan:
    """The plan of ``study`` with ``runs_per_task`` runs per task.

    Parameters
    ----------
    study : Study
        The study.
    runs_per_task : int, optional
        Runs per task; None: :func:`auto_runs_per_task` for ``workers``.
    workers : int
        Number of workers (for the automatic runs per task).

    Returns
    -------
    Plan
        The batchable flags, the groups and the tasks (group-major, runs in order).
    """
    flags = batchable(study)
    gs = groups(study, flags)
    runs_per_task = runs_per_task or _auto_runs_per_task(study, gs, workers)
    R = study.runs
    tasks = tuple(Task(f"g{g.id:05d}-r{r0:07d}", g, (r0, min(R, r0 + runs_per_task))) for g in gs for r0 in range(0, R, runs_per_task))
    return Plan(flags, tuple(gs), runs_per_task, tasks)


def batchable_paths(study: Study) -> set:
    """The field paths that points of one batch may set each on its own: the scenario schema's
    per-row fields and the network kind's per-point fields.

    Parameters
    ----------
    study : Study
        The study.

    Returns
    -------
    set of str
        The field paths.
    """
    return set(row_fields(study.base)) | set(study.network.per_point)


def batchable(study: Study) -> tuple:
    """Per dimension: whether its points can share a batch.

    Parameters
    ----------
    study : Study
        The study.

    Returns
    -------
    tuple of bool
        One flag per study dimension.
    """
    ok = batchable_paths(study)

    def fits(path):
        return path in ok or path.split(".", 1)[0] in ok  # a per-point section (e.g. `initial`)

    return tuple(all(fits(a.path) for a in d.axes) for d in study.dims)


def groups(study: Study, flags: tuple | None = None) -> list:
    """The groups of the study's grid: one per combination of indices on the non-batchable dimensions,
    each spanning the whole of every batchable one.

    Parameters
    ----------
    study : Study
        The study.
    flags : tuple of bool, optional
        Per dimension, whether it batches (default :func:`batchable`).

    Returns
    -------
    list of Group
        The groups, in C order of their fixed indices.
    """
    flags = batchable(study) if flags is None else flags
    ranges = [[None] if b else range(n) for b, n in zip(flags, study.shape)]
    out = []
    for g, fixed in enumerate(itertools.product(*ranges)):
        region = tuple((0, n) if f is None else (f, f + 1) for f, n in zip(fixed, study.shape))
        out.append(Group(g, fixed, region))
    return out


def auto_runs_per_task(study: Study, workers: int = 1) -> int:
    """Runs per task: the engine's memory-bounded chunk for the largest group, and, with several
    ``workers``, small enough that each gets at least two tasks when the runs allow it.

    Parameters
    ----------
    study : Study
        The study.
    workers : int
        Number of workers.

    Returns
    -------
    int
        Runs per task, between 1 and ``study.runs``.
    """
    return _auto_runs_per_task(study, groups(study), workers)


def _auto_runs_per_task(study: Study, gs: list, workers: int) -> int:
    rows = max(len(g.indices()) for g in gs) * len(study.algorithms)
    c = min(study.network.default_chunk(study.point(g.indices()[0]), study.runs, rows) for g in gs)
    want = 2 * workers if workers > 1 else 1  # inline: the largest batch the memory allows
    if len(gs) < want:
        c = min(c, math.ceil(study.runs / math.ceil(want / len(gs))))
    return int(max(1, min(study.runs, c)))


def check_memory(study: Study, plan: Plan) -> None:
    """The memory pre-flight of every group's task, before anything runs.

    Parameters
    ----------
    study : Study
        The study.
    plan : Plan
        Its plan.

    Raises
    ------
    ConfigError
        When a task would need more memory than the budget (hint: ``runs_per_task``).
    """
    from ..core import budget

    for g in plan.groups:
        ix = g.indices()
        parts, fields = study.network.memory_needed(study.point(ix[0]), len(ix), plan.runs_per_task, keep_runs=True)
        budget.check(parts, fields, hint="runs_per_task")


__all__ = ["Group", "Plan", "Task", "auto_runs_per_task", "batchable", "check_memory", "groups", "make"]
