"""diffswarm: adaptive networks by diffusion adaptation, static and mobile.

>>> import diffswarm
>>> ds = diffswarm.simulate(diffswarm.presets.paper(), runs=10)
>>> ds.msd_db.sel(algorithm="atc")
"""

from . import theory
from .animate import animate  # the function; the module stays importable as `from diffswarm.animate import ...`
from ._version import __version__
from .algorithms import ALGORITHMS
from .core.dataset import load as load_results
from .core.dataset import save as save_results
from .errors import ConfigError, DiffswarmError, OutputExistsError, SimulationDiverged
from .export import export  # the function; `from diffswarm.export import ...` still reaches the module
from .kinds import simulate, simulate_batch  # either kind of network, by its scenario
from .scenario import presets
from .scenario.mobile import Config
from .scenario import load_config
from .scenario.static import StaticConfig
from .static import simulate_static, simulate_static_batch
from .study import load_study, open_study, sweep

__all__ = ["animate", "ALGORITHMS", "Config", "ConfigError", "DiffswarmError", "OutputExistsError", "SimulationDiverged",
           "StaticConfig", "__version__", "export", "load_config", "load_results", "presets", "save_results", "simulate",
           "simulate_batch", "simulate_static", "simulate_static_batch", "theory", "load_study", "open_study", "sweep"]
