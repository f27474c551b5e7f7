"""Scenario schema: frozen dataclasses, declarative validation, TOML in and out.

Every field is declared with :func:`param`, which carries its default, its constraint and a
one-line doc (the doc becomes the comment in ``diffswarm config --preset ...``). Validation runs
in ``__post_init__``, so a config built in Python, read from TOML or derived with
``dataclasses.replace`` is always valid. Errors name the field path, the value and what is
allowed: ``motion.xi1: must be >= 0, got -1``.

A field declared with ``row=True`` is a *per-row parameter*: scenarios that differ only in such
fields can share one batch (each row carries its own value; :func:`row_fields`). Every other field
fixes array shapes or code paths, and must agree within a batch (:func:`batch_key`).

Symbols follow model.md section 2.1 (xi1, xi2, xi3, mu, delta, alpha, beta, gamma, eta, kappa, s, r, R).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
from dataclasses import field, fields
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from ..errors import ConfigError

# ----------------------------------------------------------------------------------------------
# constraints (scikit-learn's _parameter_constraints, in plain code)


class Real:
    """A real number in an interval; ``lo_open``/``hi_open`` make an end strict."""

    def __init__(self, lo=None, hi=None, lo_open=False, hi_open=False):
        self.lo, self.hi, self.lo_open, self.hi_open = lo, hi, lo_open, hi_open

    def describe(self) -> str:
        parts = []
        if self.lo is not None:
            parts.append(f"{'>' if self.lo_open else '>='} {self.lo:g}")
        if self.hi is not None:
            parts.append(f"{'<' if self.hi_open else '<='} {self.hi:g}")
        return "must be a number " + " and ".join(parts) if parts else "must be a number"

    def __call__(self, value, path):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(path, f"{self.describe()}, got {value!r}")
        value = float(value)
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


#: upper bounds of counts (the memory pre-flight refuses what does not fit long before most of them)
MAX_NODES = 10**8
MAX_RUNS = 10**7
MAX_ITERATIONS = 10**9
MAX_SEED = 2**128 - 1  # SeedSequence takes any non-negative integer; 128 bits is its entropy pool

#: config and study files are read up to this size
MAX_FILE_BYTES = 64 * 2**20


class Choice:
    """One of a set of values: a fixed collection, or a callable that gives the current set (so that
    a name registered after import, e.g. a new combination rule, is accepted)."""

    def __init__(self, options):
        self._options = options if callable(options) else tuple(options)

    @property
    def options(self) -> tuple:
        return tuple(self._options()) if callable(self._options) else self._options

    def describe(self) -> str:
        return "must be one of " + ", ".join(repr(o) for o in self.options)

    def __call__(self, value, path):
        if value not in self.options or isinstance(value, bool) != isinstance(self.options[0], bool):
            hint = ""
            if isinstance(value, str):
                close = difflib.get_close_matches(value, [str(o) for o in self.options], n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ConfigError(path, f"{self.describe()}, got {value!r}{hint}")
        return value


class Bool:
    def describe(self) -> str:
        return "must be true or false"

    def __call__(self, value, path):
        if not isinstance(value, bool):
            raise ConfigError(path, f"{self.describe()}, got {value!r}")
        return value


class Text:
    """A string."""

    def describe(self) -> str:
        return "must be a string"

    def __call__(self, value, path):
        if not isinstance(value, str):
            raise ConfigError(path, f"{self.describe()}, got {value!r}")
        return value


class ListOf:
    """A list whose items each satisfy ``item``; ``min_len`` bounds its length."""

    def __init__(self, item, min_len=0):
        self.item, self.min_len = item, min_len

    def describe(self) -> str:
        return f"must be a list whose items each {self.item.describe().removeprefix('must ')}"

    def __call__(self, value, path):
        if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)):
            raise ConfigError(path, f"{self.describe()}, got {value!r}")
        if len(value) < self.min_len:
            raise ConfigError(path, f"needs at least {self.min_len} item(s), got {len(value)}")
        return tuple(self.item(v, f"{path}[{j}]") for j, v in enumerate(value))


def param(default, check, doc: str, row: bool = False):
    """Declare a config field: its default, its constraint, the doc line written to TOML, and
    whether it is a per-row parameter (``row``)."""
    kw = {"default_factory": lambda: default} if isinstance(default, (list, tuple)) else {"default": default}
    return field(metadata={"check": check, "doc": doc, "row": row}, **kw)


class Section:
    """Base of every config section: validates its fields on construction."""

    name: ClassVar[str] = ""
    doc: ClassVar[str] = ""

    def __post_init__(self):
        for f in fields(self):
            value = self.__getattribute__(f.name)
            object.__setattr__(self, f.name, f.metadata["check"](value, f"{self.name}.{f.name}"))
        self.check()

    def check(self) -> None:
        """Cross-field checks of the section (override)."""


class Scenario:
    """Base of a complete scenario: a frozen dataclass whose fields are sections."""

    command: ClassVar[str] = "run"  # the CLI command that runs it

    @classmethod
    def section_types(cls) -> dict:
        return {f.name: f.default_factory for f in fields(cls)}

    def replace(self, **changes) -> "Scenario":
        """A copy with some fields changed, addressed as ``"section.field"`` or plain section names.

        >>> cfg.replace(**{"motion.xi1": 0.5, "simulation.runs": 10})
        """
        by_section: dict[str, dict] = {}
        for key, value in changes.items():
            sec, _, name = key.partition(".")
            by_section.setdefault(sec, {})[name] = value
        new = {}
        for sec, kv in by_section.items():
            if sec not in {f.name for f in fields(self)}:
                raise ConfigError(sec, _unknown(sec, [f.name for f in fields(self)], "section"))
            cur = getattr(self, sec)
            valid = {f.name for f in fields(cur)}
            for k in kv:
                if k not in valid:
                    raise ConfigError(f"{sec}.{k}", _unknown(k, valid, "key", prefix=f"{sec}."))
            new[sec] = dataclasses.replace(cur, **kv)
        return dataclasses.replace(self, **self._follow(new))

    # -- dict / TOML -------------------------------------------------------------------------

    @classmethod
    def from_dict(cls, data: dict) -> "Scenario":
        """Validate a nested dict (as read from TOML); unknown sections and keys are errors."""
        if not isinstance(data, dict):
            raise ConfigError("", f"a config must be a table of sections, got {type(data).__name__}")
        secs = cls.section_types()
        kwargs = {}
        for sec_name, body in data.items():
            if sec_name not in secs:
                raise ConfigError(sec_name, _unknown(sec_name, secs, "section"))
            if not isinstance(body, dict):
                raise ConfigError(sec_name, f"must be a table [{sec_name}], got {body!r}")
            sec = secs[sec_name]
            valid = [f.name for f in fields(sec)]
            for key in body:
                if key not in valid:
                    raise ConfigError(f"{sec_name}.{key}", _unknown(key, valid, "key", prefix=f"{sec_name}."))
            kwargs[sec_name] = sec(**body)
        return cls(**kwargs)

    @classmethod
    def from_toml(cls, text: str) -> "Scenario":
        try:
            data = tomllib.loads(text)
        except (tomllib.TOMLDecodeError, ValueError) as exc:  # ValueError: an integer of more than 4300 digits
            raise ConfigError("", f"malformed TOML: {exc}") from None
        return cls.from_dict(data)

    def to_dict(self) -> dict:
        return {f.name: {g.name: _plain(getattr(getattr(self, f.name), g.name)) for g in fields(getattr(self, f.name))}
                for f in fields(self)}

    def to_toml(self, comments: bool = False) -> str:
        """TOML text that :meth:`from_toml` reads back to an equal config."""
        out = []
        if comments:
            out.append("# diffswarm scenario. Every key is optional; omitted keys take the default shown here.")
            out.append(f"# Symbols follow docs/model.md; `diffswarm {self.command} THIS.toml` runs it.")
        for f in fields(self):
            sec = getattr(self, f.name)
            if out:
                out.append("")
            if comments:
                out.append(f"# {sec.doc}")
            out.append(f"[{sec.name}]")
            for g in fields(sec):
                line = f"{g.name} = {_toml_value(getattr(sec, g.name))}"
                if comments:
                    line = f"{line:<36} # {g.metadata['doc']}"
                out.append(line)
        return "\n".join(out) + "\n"

    def _follow(self, new: dict) -> dict:
        """Sections to reset when others change (override)."""
        return new


def row_fields(scenario) -> dict:
    """{'section.field': value} of the per-row parameters (declared ``row=True``)."""
    return {f"{s.name}.{g.name}": getattr(getattr(scenario, s.name), g.name)
            for s in fields(scenario) for g in fields(getattr(scenario, s.name)) if g.metadata["row"]}


def row_values(points, repeat: int) -> dict:
    """{bare field name: (len(points) * repeat,) array}: each point's per-row parameters, repeated
    for its ``repeat`` rows (its algorithms x runs)."""
    per_point = [row_fields(c) for c in points]
    return {path.split(".", 1)[1]: np.repeat(np.array([v[path] for v in per_point], float), repeat) for path in per_point[0]}


def batch_key(scenario, ignore=()) -> dict:
    """{'section.field': value} of every field that is *not* per-row: scenarios can share a batch
    only where these agree (``ignore``: fields the caller handles per point, e.g. the target)."""
    return {f"{s.name}.{g.name}": getattr(getattr(scenario, s.name), g.name)
            for s in fields(scenario) for g in fields(getattr(scenario, s.name))
            if not g.metadata["row"] and f"{s.name}.{g.name}" not in ignore and s.name not in ignore}


def check_batchable(points, ignore=(), allowed: str = "per-row parameters") -> None:
    """Refuse points that differ in a field that fixes array shapes or code paths (naming it)."""
    ref = batch_key(points[0], ignore)
    for p, cfg in enumerate(points[1:], 1):
        other = batch_key(cfg, ignore)
        diff = [k for k in ref if ref[k] != other[k]]
        if diff:
            raise ConfigError(diff[0], f"point {p} has {other[diff[0]]!r}, point 0 {ref[diff[0]]!r}: points of one batch "
                              f"may differ only in {allowed} (simulate them separately)")


def read_scenario(path: str | Path, kind: type) -> Scenario:
    """Read and validate a TOML scenario file as a ``kind`` (a :class:`Scenario` subclass)."""
    return read_file(path, "config", kind.from_toml)


def read_file(path: str | Path, what: str, parse):
    """``parse(text)`` of a file; a missing or unreadable file, or a parse error, is a ConfigError
    that names the file."""
    p = Path(path)
    try:
        with open(p, "rb") as f:
            data = f.read(MAX_FILE_BYTES + 1)  # a device or a pipe that never ends is read no further
        if len(data) > MAX_FILE_BYTES:
            raise ConfigError("", f"{what} file {p} is larger than {MAX_FILE_BYTES // 2**20} MiB "
                              "(give large arrays as .npy or CSV files)")
        text = data.decode("utf-8")
    except FileNotFoundError:
        raise ConfigError("", f"{what} file not found: {p}") from None
    except IsADirectoryError:
        raise ConfigError("", f"{what} file {p} is a folder") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError("", f"cannot read {what} file {p}: {exc}") from None
    try:
        return parse(text)
    except ConfigError as exc:
        raise ConfigError("", f"{p}: {exc}") from None


def _unknown(name, valid, what, prefix=""):
    close = difflib.get_close_matches(name, list(valid), n=1, cutoff=0.6)
    hint = f"; did you mean {prefix + close[0]!r}?" if close else f"; allowed: {', '.join(sorted(valid))}"
    return f"unknown {what}{hint}"


def _plain(v: Any):
    return list(v) if isinstance(v, tuple) else v


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} as TOML")
