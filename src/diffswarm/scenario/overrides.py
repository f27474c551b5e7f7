"""One override path for runs, iterations, seed, snapshots and ``--set`` assignments, shared by the
Python API and the command line.

``runs`` is a count (runs 0..runs-1) or explicit run ids; snapshots at or past a new iteration
count are dropped (with the iterations given as any integer type). ``sets`` are
``"section.key=value"`` strings whose value is parsed as a TOML value (``--set motion.xi1=0.5``,
``--set 'simulation.algorithms=["atc"]'``); a bare word that is not TOML is taken as a string.
"""

from __future__ import annotations

import operator
import tomllib
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from .schema import path_hint


def integer(value, path):
    """An integer of any integer type (int, numpy integer), or a ConfigError naming ``path``.

    Parameters
    ----------
    value : object
        The value to check (bool is refused).
    path : str
        The name reported in the error.

    Returns
    -------
    int
        ``operator.index(value)``.
    """
    if isinstance(value, bool):
        raise ConfigError(path, f"must be an integer, got {value!r}")
    try:
        return operator.index(value)
    except TypeError:
        raise ConfigError(path, f"must be an integer, got {value!r}") from None


def parse_set(item: str, scenario=None) -> tuple[str, object]:
    """'section.key=value' -> ('section.key', value).

    Parameters
    ----------
    item : str
        A ``--set`` assignment; the value is TOML, else a bare string.
    scenario : Scenario, optional
        The scenario it changes: a key without its section is refused with the field paths it may
        mean (``xi1`` -> motion.xi1).

    Returns
    -------
    tuple
        (key, value).
    """
    if not isinstance(item, str):
        raise ConfigError("--set", f"expected section.key=value, got {item!r}")
    key, sep, text = item.partition("=")
    key = key.strip()
    if not sep or "." not in key:
        hint = path_hint(key, scenario) if scenario is not None and key else ""
        raise ConfigError("--set", f"expected section.key=value, got {item!r}{hint}")
    try:
        value = tomllib.loads(f"v = {text.strip()}")["v"]
    except RecursionError:
        raise ConfigError("--set", f"{key}: malformed TOML value: arrays or inline tables nested too deep") from None
    except (tomllib.TOMLDecodeError, ValueError):
        value = text.strip()
    return key, value


def apply(cfg, *, runs: int | Sequence[int] | None = None, iterations=None, seed=None, algorithms=None,
          algorithms_field: str = "simulation.algorithms", sets: Sequence[str] = ()):
    """(scenario, run_ids) after the overrides; every value is validated by the scenario schema.
    A new iteration count (argument or ``--set``) drops the snapshots past its end unless the
    snapshots are set too.

    Parameters
    ----------
    cfg : Scenario
        The base scenario.
    runs : int or sequence of int, optional
        A run count (ids 0..runs-1) or explicit run ids.
    iterations : int, optional
        T, the iteration count.
    seed : int, optional
        The master seed.
    algorithms : str or sequence of str, optional
        The algorithms to run.
    algorithms_field : str, optional
        The field that holds the algorithms.
    sets : sequence of str, optional
        "section.key=value" assignments (:func:`parse_set`).

    Returns
    -------
    tuple
        (scenario, run_ids): the changed scenario and the list of run ids.
    """
    if isinstance(sets, str):  # one assignment, not its characters
        sets = [sets]
    changes = dict(parse_set(s, cfg) for s in sets)
    if algorithms is not None:
        if isinstance(algorithms, str):
            algorithms = [algorithms]
        changes[algorithms_field] = list(algorithms)
    if seed is not None:
        changes["simulation.seed"] = integer(seed, "seed")
    if iterations is not None:
        changes["simulation.iterations"] = integer(iterations, "iterations")
    T = changes.get("simulation.iterations")
    if isinstance(T, int) and hasattr(cfg.simulation, "snapshots") and "simulation.snapshots" not in changes:
        changes["simulation.snapshots"] = [s for s in cfg.simulation.snapshots if s < T]
    run_ids = None
    if runs is not None:
        if hasattr(runs, "__iter__") and not isinstance(runs, (str, bytes)):
            run_ids = [integer(j, "runs") for j in runs]
            if not run_ids or min(run_ids) < 0:
                raise ConfigError("runs", f"run ids must be a non-empty list of integers >= 0, got {list(runs)!r}")
            changes["simulation.runs"] = len(run_ids)
        else:
            changes["simulation.runs"] = integer(runs, "runs")
    if changes:
        cfg = cfg.replace(**changes)
    if run_ids is None:
        run_ids = list(range(cfg.simulation.runs))
    return cfg, run_ids


def flags(fn: str, **values) -> None:
    """Boolean arguments of an API call: True or False, or a TypeError naming the argument.

    Parameters
    ----------
    fn : str
        The API function's name, for the message.
    **values
        argument name -> value to check.

    Raises
    ------
    TypeError
        If a value is not a bool.
    """
    for name, v in values.items():
        if not isinstance(v, (bool, np.bool_)):
            raise TypeError(f"{fn}: {name} must be True or False, got {v!r}")


def base_dir(fn: str, value):
    """The folder that relative file paths of a scenario are read from.

    Parameters
    ----------
    fn : str
        The API function's name, for the message.
    value : str or Path or None
        The caller's ``base_dir``.

    Returns
    -------
    Path or None
        ``Path(value)``, or None.
    """
    if value is not None and not isinstance(value, (str, Path)):
        raise TypeError(f"{fn}: base_dir must be a str or Path, got {type(value).__name__}")
    return None if value is None else Path(value)


def stages(fn: str, inputs) -> tuple:
    """The caller's input stages: a sequence of engine stages (target.trajectory_stage(...), faults.fault_stage(...)).

    Parameters
    ----------
    fn : str
        The API function's name, for the message.
    inputs : sequence of Stage
        The caller's input stages.

    Returns
    -------
    tuple of Stage
        The stages, checked.
    """
    from ..core.stage import Stage

    if isinstance(inputs, (str, bytes)) or not hasattr(inputs, "__iter__"):
        raise TypeError(f"{fn}: inputs must be a sequence of stages (diffswarm.stages.target.trajectory_stage(...)), got {inputs!r}")
    inputs = tuple(inputs)
    for j, st in enumerate(inputs):
        if not isinstance(st, Stage):
            raise TypeError(f"{fn}: inputs[{j}] must be a stage (diffswarm.stages.target.trajectory_stage(...) or faults.fault_stage(...)), "
                            f"got {type(st).__name__}")
    return inputs


def chunk(chunk_runs) -> int | None:
    """A chunk size given by the caller: None (automatic) or an integer >= 1.

    Parameters
    ----------
    chunk_runs : int or None
        Runs per batch.

    Returns
    -------
    int or None
        The checked chunk size, or None.
    """
    if chunk_runs is None:
        return None
    c = integer(chunk_runs, "chunk_runs")
    if c < 1:
        raise ConfigError("chunk_runs", f"must be an integer >= 1, got {c}")
    return c


def scenario(cfg, kind, example: str):
    """The caller's scenario, which must be a ``kind`` (None: the defaults).

    Parameters
    ----------
    cfg : Scenario or None
        The caller's scenario.
    kind : type
        The Scenario subclass required.
    example : str
        An example to show in the error.

    Returns
    -------
    Scenario
        ``cfg``, or ``kind()`` when it is None.
    """
    if cfg is None:
        return kind()
    if not isinstance(cfg, kind):
        raise ConfigError("config", f"must be a diffswarm {kind.__name__} (e.g. {example}), got {type(cfg).__name__}")
    return cfg


def apply_all(points, kind, example: str, **kw):
    """([scenario], run_ids): :func:`apply` to every point of a batch (each must be a ``kind``).

    Parameters
    ----------
    points : sequence of Scenario or None
        The P points of the batch.
    kind : type
        The Scenario subclass each must be.
    example : str
        An example to show in errors.
    **kw
        The overrides of :func:`apply`.

    Returns
    -------
    tuple
        (list of P scenarios, run_ids).
    """
    if not points:
        raise ConfigError("points", "needs at least one scenario")
    out = [apply(scenario(c, kind, example), **kw) for c in points]
    return [c for c, _ in out], out[0][1]
