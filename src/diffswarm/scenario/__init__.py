"""Scenarios: the declarative schema, the mobile and static scenarios, presets and overrides."""

from pathlib import Path

from .mobile import Config
from .schema import Scenario, read_scenario
from .static import StaticConfig


def load_config(path: str | Path, kind: type[Scenario] = Config) -> Scenario:
    """Read and validate a TOML scenario file (a mobile :class:`Config` unless ``kind`` says otherwise).

    Parameters
    ----------
    path : str or Path
        The TOML scenario file.
    kind : type, optional
        The Scenario subclass to read it as (:class:`Config` or :class:`StaticConfig`).

    Returns
    -------
    Scenario
        The validated scenario.
    """
    return read_scenario(path, kind)


__all__ = ["Config", "StaticConfig", "load_config"]
