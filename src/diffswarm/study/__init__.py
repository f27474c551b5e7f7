"""Studies: a base scenario swept over a grid of parameters, run on a laptop or a Dask cluster,
stored in Zarr as it runs, resumable, with trade-off figures.

::

    import diffswarm
    ds = diffswarm.sweep("study.toml", out="my-study", executor="processes")
    ds = diffswarm.open_study("my-study")

Modules: :mod:`.spec` (the study file), :mod:`.plan` (groups of points that share a batch, and
tasks), :mod:`.task` (one task, in any process), :mod:`.store` (the Zarr store and done marks),
:mod:`.execute` (executors, resume), :mod:`.analysis` (paired differences, Pareto fronts),
:mod:`.figures` and :mod:`.report`.
"""

from .analysis import difference, pareto_front
from .execute import EXECUTORS, sweep
from .spec import Study, example, from_toml, load_study
from .store import open_study, status

__all__ = ["EXECUTORS", "Study", "difference", "example", "from_toml", "load_study", "open_study", "pareto_front",
           "status", "sweep"]
