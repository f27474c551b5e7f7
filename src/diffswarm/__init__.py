"""diffswarm: adaptive networks by diffusion adaptation, static and mobile.

>>> import diffswarm
>>> ds = diffswarm.simulate(diffswarm.presets.paper(), runs=10)
>>> ds.msd_db.sel(algorithm="atc")
"""

from . import presets, theory
from ._version import __version__
from .algorithms import ALGORITHMS
from .config import Config, load_config
from .errors import ConfigError, DiffswarmError, OutputExistsError, SimulationDiverged
from .mobile import simulate
from .results import load as load_results
from .static import StaticConfig, simulate_static
from .results import save as save_results

__all__ = ["ALGORITHMS", "Config", "ConfigError", "DiffswarmError", "OutputExistsError", "SimulationDiverged",
           "StaticConfig", "__version__", "load_config", "load_results", "presets", "save_results", "simulate",
           "simulate_static", "theory"]
