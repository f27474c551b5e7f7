"""diffswarm: adaptive networks by diffusion adaptation, static and mobile.

>>> import diffswarm
>>> cfg = diffswarm.presets.paper().replace(**{"simulation.iterations": 40, "simulation.snapshots": [1]})
>>> ds = diffswarm.simulate(cfg, algorithms=["atc", "proposed"], runs=2, seed=1)
>>> ds.msd_db.dims, ds.sizes["iteration"]
(('algorithm', 'iteration'), 40)

The names below are imported on first use (PEP 562), so that ``import diffswarm`` and the
command line's refusals stay quick (numba, xarray and dask load only when a simulation needs them).
"""

import importlib
import importlib.util
import types

from ._version import __version__
from .errors import ConfigError, DiffswarmError, OutputExistsError, SimulationDiverged

#: public name -> (module, attribute; None: the module itself)
_LAZY = {
    "theory": (".theory", None),
    "animate": (".animate", "animate"),  # the function; `from diffswarm.animate import ...` reaches the module
    "ALGORITHMS": (".algorithms", "ALGORITHMS"),
    "load_results": (".core.dataset", "load"),
    "save_results": (".core.dataset", "save"),
    "export": (".export", "export"),  # the function; `from diffswarm.export import ...` reaches the module
    "simulate": (".kinds", "simulate"),  # either kind of network, by its scenario
    "simulate_batch": (".kinds", "simulate_batch"),
    "presets": (".scenario.presets", None),
    "Config": (".scenario.mobile", "Config"),
    "load_config": (".scenario", "load_config"),
    "StaticConfig": (".scenario.static", "StaticConfig"),
    "simulate_static": (".static", "simulate_static"),
    "simulate_static_batch": (".static", "simulate_static_batch"),
    "load_study": (".study", "load_study"),
    "open_study": (".study", "open_study"),
    "sweep": (".study", "sweep"),
}
#: names whose function shadows the submodule of the same name
_FUNCTIONS = ("animate", "export")


def __getattr__(name):
    if name not in _LAZY:
        if importlib.util.find_spec(f"{__name__}.{name}") is None:
            raise AttributeError(f"module 'diffswarm' has no attribute {name!r}")
        return importlib.import_module(f"{__name__}.{name}")  # a submodule: diffswarm.mobile, diffswarm.pursuit, ...
    module, attr = _LAZY[name]
    value = importlib.import_module(module, __name__)
    value = value if attr is None else getattr(value, attr)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


class _Package(types.ModuleType):
    def __setattr__(self, name, value):
        # importing the submodule diffswarm.animate (or .export) binds it here: keep the function
        if name in _FUNCTIONS and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


from typing import TYPE_CHECKING  # noqa: E402

if TYPE_CHECKING:  # what a type checker sees of the lazy names above (at run time they stay lazy)
    from . import theory
    from .algorithms import ALGORITHMS
    from .animate import animate
    from .core.dataset import load as load_results
    from .core.dataset import save as save_results
    from .export import export
    from .kinds import simulate, simulate_batch
    from .scenario import load_config, presets
    from .scenario.mobile import Config
    from .scenario.static import StaticConfig
    from .static import simulate_static, simulate_static_batch
    from .study import load_study, open_study, sweep

import sys as _sys  # noqa: E402

_sys.modules[__name__].__class__ = _Package

__all__ = ["animate", "ALGORITHMS", "Config", "ConfigError", "DiffswarmError", "OutputExistsError", "SimulationDiverged",
           "StaticConfig", "__version__", "export", "load_config", "load_results", "presets", "save_results", "simulate",
           "simulate_batch", "simulate_static", "simulate_static_batch", "theory", "load_study", "open_study", "sweep"]
