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
    """The state turned non-finite. ``partial`` holds the results up to the last finite iteration."""

    def __init__(self, message: str, iteration: int, partial=None):
        self.iteration = iteration
        self.partial = partial
        super().__init__(message)
