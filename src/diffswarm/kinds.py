"""One object per network kind (as xarray gives each backend one entrypoint object): what the
fronts (studies, the command line, the top-level ``simulate``) ask of a mobile or a static network,
so that nothing outside this module branches on the kind.

A :class:`Kind` carries the scenario class, the CLI command, the algorithms that run on it, the
fields each point of a batch may set on its own, the per-run curves and the study's per-run values,
batch simulation, the memory estimate, the default chunk of runs, a point's own checks and what its
results are called. :func:`of` gives a scenario's kind; :func:`simulate` and :func:`simulate_batch`
are the front doors for either.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from . import mobile, static
from .algorithms import names_for
from .core.units import STATIC
from .errors import ConfigError
from .scenario.mobile import Config
from .scenario.static import StaticConfig

if TYPE_CHECKING:
    import xarray as xr

    from .scenario.schema import Scenario


@dataclass(frozen=True)
class Kind:
    """A network kind.

    Parameters
    ----------
    name : str
        "mobile" or "static" (the ``kind`` attribute of its results).
    config : type
        Its scenario class.
    command : str
        The CLI command that runs a scenario file of it.
    example : str
        A scenario to show in errors.
    per_point : tuple
        Fields that each point of one batch may set on its own (besides the per-row fields).
    metrics : tuple
        The per-run curves it records.
    study_scalars : tuple
        A study's per-run values.
    study_curves : tuple
        The curves a study reduces to them.
    has_capture : bool
        Whether its results have a capture iteration (a target pursued).
    simulate, simulate_batch : callable
        Its front doors.
    memory_needed : callable
        ``(cfg, points, runs, keep_runs) -> ({part: bytes}, {part: field})``.
    default_chunk : callable
        ``(cfg, runs, rows_per_run) -> runs per batch``.
    check_point : callable
        ``(cfg, base_dir, cache)``: a point's own checks (ConfigError).
    study_changes : dict
        What a study sets on its base (no positions kept, no theory per task).
    descriptions : dict
        The long names and units its results add to :data:`diffswarm.core.units.DESCRIPTIONS`.
    sections : frozenset
        Sections only its scenario files have (how a file's kind is told).
    steady_theory : callable or None
        ``(cfg, algorithm) -> (steady MSD, exact) or None``: the theory's steady state of one
        algorithm (None: no theory describes this kind).
    """

    name: str
    config: type
    command: str
    example: str
    per_point: tuple
    metrics: tuple
    study_scalars: tuple
    study_curves: tuple
    has_capture: bool
    simulate: Callable
    simulate_batch: Callable
    memory_needed: Callable
    default_chunk: Callable
    check_point: Callable
    study_changes: dict = field(default_factory=dict)
    descriptions: dict = field(default_factory=dict)
    sections: frozenset = frozenset()
    steady_theory: Callable | None = None

    @property
    def algorithms(self) -> tuple:
        """The registered algorithms that run on it."""
        return names_for(self.name)

    def steady_fraction(self, cfg) -> float:
        """The fraction of the iterations that a steady state averages: the scenario's own, else 1/4.

        Parameters
        ----------
        cfg : Config or StaticConfig
            The scenario.

        Returns
        -------
        float
            ``cfg.simulation.steady_fraction`` where it exists, else 0.25.
        """
        return getattr(cfg.simulation, "steady_fraction", 0.25)


#: the mobile network kind (``diffswarm run``, :class:`~diffswarm.scenario.mobile.Config`)
MOBILE = Kind("mobile", Config, "run", mobile.EXAMPLE, mobile.PER_POINT, mobile.METRICS,
              ("msd_steady", "msd_final", "messages", "neighbors", "capture", "diverged_at"), ("msd", "messages", "neighbors"),
              True, mobile.simulate, mobile.simulate_batch,
              lambda cfg, P, R, keep_runs=False: mobile.memory_needed(cfg, P, R, keep_runs=keep_runs), mobile.default_chunk,
              lambda cfg, base_dir=None, cache=None: None,
              study_changes={"simulation.snapshots": [], "simulation.record_every": 0})
#: the static network kind (``diffswarm static``, :class:`~diffswarm.scenario.static.StaticConfig`)
STATIC_KIND = Kind("static", StaticConfig, "static", static.EXAMPLE, static.STATIC_PER_POINT, static.STATIC_METRICS,
                   ("msd_steady", "msd_final", "diverged_at"), ("msd",), False, static.simulate_static, static.simulate_static_batch,
                   static.memory_for, static.default_chunk, static.check_per_node,
                   study_changes={"simulation.theory": False}, descriptions=STATIC, sections=frozenset({"graph", "data"}),
                   steady_theory=static.steady_theory)

#: the kinds by name
KINDS = {k.name: k for k in (MOBILE, STATIC_KIND)}


def of(scenario) -> Kind:
    """The kind of a scenario (a :class:`~diffswarm.Config` or :class:`~diffswarm.StaticConfig`).

    Parameters
    ----------
    scenario : Config or StaticConfig
        The scenario.

    Returns
    -------
    Kind
        :data:`MOBILE` or :data:`STATIC_KIND`.

    Raises
    ------
    ConfigError
        If ``scenario`` is not a diffswarm scenario.
    """
    for k in KINDS.values():
        if isinstance(scenario, k.config):
            return k
    raise ConfigError("config", f"must be a diffswarm scenario (e.g. {MOBILE.example} or {STATIC_KIND.example}), "
                      f"got {type(scenario).__name__}")


def from_sections(sections) -> Kind:
    """The kind of a scenario file from its section names: static when it has a section only static
    files have (``[graph]``, ``[data]``), else mobile.

    Parameters
    ----------
    sections : iterable of str
        The top-level table names of the file.

    Returns
    -------
    Kind
        :data:`STATIC_KIND` or :data:`MOBILE`.
    """
    return next((k for k in KINDS.values() if k.sections & set(sections)), MOBILE)


def simulate(config: Scenario | None = None, algorithms: Sequence[str] | None = None,
             runs: int | Sequence[int] | None = None, iterations: int | None = None, seed: int | None = None,
             **kwargs: Any) -> xr.Dataset:
    """Simulate a mobile or a static scenario (by its kind): :func:`diffswarm.mobile.simulate` or
    :func:`diffswarm.static.simulate_static`, whose arguments it takes.

    Parameters
    ----------
    config : Config or StaticConfig, optional
        The scenario (default: the mobile paper scenario).
    algorithms : sequence of str, optional
        The algorithms to run (default: the scenario's ``simulation.algorithms``).
    runs : int or sequence of int, optional
        The number of Monte Carlo runs, or the run indices (run j is child j of ``SeedSequence(seed)``).
    iterations : int, optional
        The number of iterations (default: the scenario's).
    seed : int, optional
        The root seed (default: the scenario's).
    **kwargs
        Passed on to the kind's ``simulate`` (``keep_runs``, ``progress``, ``inputs``, ...).

    Returns
    -------
    xarray.Dataset
        Run-averaged curves over (algorithm, iteration) and the kind's other variables.
    """
    return (MOBILE if config is None else of(config)).simulate(config, algorithms=algorithms, runs=runs,
                                                               iterations=iterations, seed=seed, **kwargs)


def simulate_batch(points: Sequence[Scenario], algorithms: Sequence[str] | None = None,
                   runs: int | Sequence[int] | None = None, iterations: int | None = None, seed: int | None = None,
                   **kwargs: Any) -> xr.Dataset:
    """Several scenarios of one kind on one batch (:func:`diffswarm.mobile.simulate_batch` or
    :func:`diffswarm.static.simulate_static_batch`); the Dataset gains a ``point`` dimension.

    Parameters
    ----------
    points : sequence of Config or StaticConfig
        P scenarios of one kind that share array shapes.
    algorithms, runs, iterations, seed : optional
        As in :func:`simulate`.
    **kwargs
        Passed on to the kind's ``simulate_batch``.

    Returns
    -------
    xarray.Dataset
        Curves over (point, algorithm, iteration) and the kind's other variables.
    """
    if not points:
        raise ConfigError("points", "needs at least one scenario")
    return of(points[0]).simulate_batch(points, algorithms=algorithms, runs=runs, iterations=iterations, seed=seed,
                                        **kwargs)


__all__ = ["KINDS", "Kind", "MOBILE", "STATIC_KIND", "from_sections", "of", "simulate", "simulate_batch"]
