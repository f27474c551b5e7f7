"""Declarative constraints on values (scikit-learn's ``_parameter_constraints``, in plain code):
each checks a value at a path and returns it, or raises a :class:`~diffswarm.errors.ConfigError`
that names the path, the value and what is allowed. Config fields (:mod:`diffswarm.scenario.schema`)
and the parameters that stages declare (step rules) use the same constraints and :func:`param`."""

from __future__ import annotations

import difflib
import math
from dataclasses import field

import numpy as np

from ..errors import ConfigError


class Real:
    """A real number in an interval; ``lo_open``/``hi_open`` make an end strict.

    Parameters
    ----------
    lo, hi : float, optional
        Lower and upper bounds (None: unbounded).
    lo_open, hi_open : bool, optional
        Exclude the bound itself.
    """

    def __init__(self, lo=None, hi=None, lo_open=False, hi_open=False):
        self.lo, self.hi, self.lo_open, self.hi_open = lo, hi, lo_open, hi_open

    def describe(self) -> str:
        """What the constraint allows, as the message fragment of a :class:`ConfigError`.

        Returns
        -------
        str
            E.g. "must be a number >= 0 and < 2".
        """
        parts = []
        if self.lo is not None:
            parts.append(f"{'>' if self.lo_open else '>='} {self.lo:g}")
        if self.hi is not None:
            parts.append(f"{'<' if self.hi_open else '<='} {self.hi:g}")
        return "must be a number " + " and ".join(parts) if parts else "must be a number"

    def __call__(self, value, path):
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise ConfigError(path, f"{self.describe()}, got {value!r}")
        try:
            value = float(value)
        except OverflowError:  # an integer past the largest float (TOML integers have no bound)
            raise ConfigError(path, f"{self.describe().replace('a number ', '')}, got an integer of {len(str(abs(value)))} digits") from None
        bad = not math.isfinite(value)
        if self.lo is not None:
            bad |= value <= self.lo if self.lo_open else value < self.lo
        if self.hi is not None:
            bad |= value >= self.hi if self.hi_open else value > self.hi
        if bad:
            raise ConfigError(path, f"{self.describe().replace('a number ', '')}, got {value:g}")
        return value


class Int(Real):
    """An integer in an interval: a Python or numpy integer. A float is refused even when it is
    integral (TOML ``runs = 1e3`` is a float), so that an integer field never silently rounds."""

    def describe(self) -> str:
        """What the constraint allows, as the message fragment of a :class:`ConfigError`.

        Returns
        -------
        str
            E.g. "must be an integer >= 1".
        """
        parts = ([f">= {self.lo}"] if self.lo is not None else []) + ([f"<= {self.hi}"] if self.hi is not None else [])
        return "must be an integer " + " and ".join(parts) if parts else "must be an integer"

    def __call__(self, value, path):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            hint = " (a float: write an integer without a decimal point or exponent)" if isinstance(value, float) else ""
            raise ConfigError(path, f"{self.describe()}, got {value!r}{hint}")
        value = int(value)
        if (self.lo is not None and value < self.lo) or (self.hi is not None and value > self.hi):
            raise ConfigError(path, f"{self.describe()}, got {value}")
        return value




class Choice:
    """One of a set of values: a fixed collection, or a callable that gives the current set (so that
    a name registered after import, e.g. a new combination rule, is accepted).

    Parameters
    ----------
    options : iterable or callable
        The allowed values, or () -> the allowed values (read at each check).
    """

    def __init__(self, options):
        self._options = options if callable(options) else tuple(options)

    @property
    def options(self) -> tuple:
        """The allowed values now, as a tuple."""
        return tuple(self._options()) if callable(self._options) else self._options

    def describe(self) -> str:
        """What the constraint allows, as the message fragment of a :class:`ConfigError`.

        Returns
        -------
        str
            "must be one of ..." with the options listed.
        """
        return "must be one of " + ", ".join(repr(o) for o in self.options)

    def __call__(self, value, path):
        options = self.options
        match = next((o for o in options if _same_type(value, o) and value == o), _MISSING)
        if match is _MISSING:
            hint = ""
            if isinstance(value, str):
                close = difflib.get_close_matches(value, [str(o) for o in options], n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
            elif isinstance(value, float) and any(isinstance(o, (int, np.integer)) and not isinstance(o, (bool, np.bool_))
                                                  for o in options):  # a choice of integers
                hint = " (a float: write an integer without a decimal point or exponent)"
            raise ConfigError(path, f"{self.describe()}, got {value!r}{hint}")
        return match


_MISSING = object()


def _same_type(value, option) -> bool:
    """Whether ``value`` is of ``option``'s kind, so that only a value of that kind can equal it:
    2.0 and True are not the choice 2 (an integer field refuses them too), 1 is not True."""
    if isinstance(option, (bool, np.bool_)):
        return isinstance(value, (bool, np.bool_))
    if isinstance(option, (int, np.integer)):
        return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))
    if isinstance(option, (float, np.floating)):
        return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))
    return isinstance(value, type(option))


class Bool:
    """A boolean (true or false); 0 and 1 are refused."""
    def describe(self) -> str:
        """What the constraint allows, as the message fragment of a :class:`ConfigError`.

        Returns
        -------
        str
            "must be true or false".
        """
        return "must be true or false"

    def __call__(self, value, path):
        if not isinstance(value, (bool, np.bool_)):
            raise ConfigError(path, f"{self.describe()}, got {value!r}")
        return bool(value)


class Text:
    """A string."""

    def describe(self) -> str:
        """What the constraint allows, as the message fragment of a :class:`ConfigError`.

        Returns
        -------
        str
            "must be a string".
        """
        return "must be a string"

    def __call__(self, value, path):
        if not isinstance(value, str):
            raise ConfigError(path, f"{self.describe()}, got {value!r}")
        return value


class ListOf:
    """A list whose items each satisfy ``item``; ``min_len`` bounds its length.

    Parameters
    ----------
    item : constraint
        The constraint every item satisfies.
    min_len : int, optional
        The fewest items allowed.
    """

    def __init__(self, item, min_len=0):
        self.item, self.min_len = item, min_len

    def describe(self) -> str:
        """What the constraint allows, as the message fragment of a :class:`ConfigError`.

        Returns
        -------
        str
            "must be a list whose items each ...".
        """
        return f"must be a list whose items each {self.item.describe().removeprefix('must ')}"

    def __call__(self, value, path):
        if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)):
            raise ConfigError(path, f"{self.describe()}, got {value!r}")
        if len(value) < self.min_len:
            raise ConfigError(path, f"needs at least {self.min_len} item(s), got {len(value)}")
        return tuple(self.item(v, f"{path}[{j}]") for j, v in enumerate(value))


def param(default, check, doc: str, row: bool = False, units: str | None = None):
    """Declare a config field (or a stage's own parameter): its default, its constraint, the doc
    line written to TOML, whether it is a per-row parameter (``row``) and, for a stage's own
    parameter, its units (config fields take theirs from :mod:`diffswarm.core.units`).

    Parameters
    ----------
    default : object
        The default value (a list or tuple becomes a default factory).
    check : callable
        The constraint, check(value, path) -> value.
    doc : str
        One line of documentation, written to TOML.
    row : bool, optional
        A per-row parameter: may differ across the points of a batch.
    units : str, optional
        Units of a stage's own parameter.

    Returns
    -------
    dataclasses.Field
        A dataclass field with the metadata check, doc, row and units.
    """
    kw = {"default_factory": lambda: default} if isinstance(default, (list, tuple)) else {"default": default}
    return field(metadata={"check": check, "doc": doc, "row": row, "units": units}, **kw)
