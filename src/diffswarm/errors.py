"""Errors that diffswarm raises on purpose (bad input, numerical failure)."""

from __future__ import annotations


class DiffswarmError(Exception):
    """Base class: an error whose message is meant for the user, one line, no traceback."""


class ConfigError(DiffswarmError, ValueError):
    """A config value is wrong. The message names the field, the value and what is allowed."""

    def __init__(self, path: str, message: str):
        self.path = path
        super().__init__(f"{path}: {message}" if path else message)


class OutputExistsError(DiffswarmError, FileExistsError):
    """An output file exists and overwriting was not asked for."""


class SimulationDiverged(DiffswarmError, FloatingPointError):
    """Rows of a simulation diverged (their state turned non-finite or passed the divergence
    limit). ``partial`` holds the results: every other row ran to the end, the diverged rows are
    +inf (guard curves) and NaN from their divergence on; ``iteration`` is the first divergence."""

    def __init__(self, message: str, iteration: int, partial=None):
        self.iteration = iteration
        self.partial = partial
        super().__init__(message)


class CompositionError(DiffswarmError, ValueError):
    """A composition of stages cannot run: a stage reads a name that nothing provides, or a
    caller's stage is placed next to a stage that does not exist."""
