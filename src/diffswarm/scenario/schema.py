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
import tomllib
from dataclasses import field, fields
from pathlib import Path
from typing import Any, ClassVar, Self

import numpy as np

from ..core.constraints import Bool, Choice, Int, ListOf, Real, Text, param  # noqa: F401  (re-exported)
from ..errors import ConfigError

#: upper bounds of counts (the memory pre-flight refuses what does not fit long before most of them)
MAX_NODES = 10**8
MAX_RUNS = 10**7
MAX_ITERATIONS = 10**9
MAX_SEED = 2**128 - 1  # SeedSequence takes any non-negative integer; 128 bits is its entropy pool

#: config and study files are read up to this size
MAX_FILE_BYTES = 64 * 2**20


# ----------------------------------------------------------------------------------------------
# the step rules' and update orders' own parameters: one table per rule inside a section
# ([stepsize.nlms] eps = 1e-6, [orders.rls] lam = 0.995)


def rule_registry(key: str):
    """The registry whose entries declare the parameters of a section's rule tables.

    Parameters
    ----------
    key : str
        'stepsize' (the step rules) or 'orders' (the update orders).

    Returns
    -------
    Registry
        ``STEP_SIZE_POLICIES`` or ``ORDERS``; each entry has a ``declared`` dict.
    """
    if key == "orders":
        from ..stages.orders import ORDERS

        return ORDERS
    from ..stages.stepsize import STEP_SIZE_POLICIES

    return STEP_SIZE_POLICIES


#: what the entries of each registry are called in messages
_RULE_WORDS = {"stepsize": "step rule", "orders": "update order"}


class RuleValues:
    """The values given for the parameters that step rules (or update orders) declare,
    {rule: {name: value}} (frozen and hashable); :meth:`get` falls back to the declared default.

    Parameters
    ----------
    tables : dict, optional
        {rule: {name: value}}, already checked; empty tables are dropped.
    registry : str, optional
        'stepsize' or 'orders' (:func:`rule_registry`).
    """

    __slots__ = ("_items", "registry")

    def __init__(self, tables: dict | None = None, registry: str = "stepsize"):
        self._items = tuple(sorted((r, tuple(sorted(kv.items()))) for r, kv in (tables or {}).items() if kv))
        self.registry = registry

    def as_dict(self) -> dict:
        """The values as a plain nested dict.

        Returns
        -------
        dict
            {rule: {name: value}}, the given values only.
        """
        return {r: dict(kv) for r, kv in self._items}

    def get(self, rule: str, name: str):
        """The value of rule ``rule``'s parameter ``name``: as given, else its declared default.

        Parameters
        ----------
        rule : str
            A registered step rule (or update order).
        name : str
            One of the parameters it declares.

        Returns
        -------
        object
            The value.
        """
        given = self.as_dict().get(rule, {})
        return given[name] if name in given else rule_registry(self.registry)[rule].declared[name].default

    def __eq__(self, other):
        return isinstance(other, RuleValues) and (self.registry, self._items) == (other.registry, other._items)

    def __hash__(self):
        return hash((self.registry, self._items))

    def __repr__(self):
        return f"RuleValues({self.as_dict()!r})"


class RuleTables:
    """The constraint of a section's rule tables: every table names a registered step rule (or
    update order) that declares parameters, and every value passes that declaration's own constraint.

    Parameters
    ----------
    registry : str, optional
        'stepsize' or 'orders' (:func:`rule_registry`).
    """

    def __init__(self, registry: str = "stepsize"):
        self.registry = registry
        self.word = _RULE_WORDS[registry]

    def describe(self) -> str:
        """What the constraint allows, as the message fragment of a :class:`ConfigError`.

        Returns
        -------
        str
            "must be a table per step rule of the parameters it declares" (or per update order).
        """
        return f"must be a table per {self.word} of the parameters it declares"

    def __call__(self, value, path):
        if isinstance(value, RuleValues):
            value = value.as_dict()
        if not isinstance(value, dict):
            raise ConfigError(path, f"{self.describe()}, got {value!r}")
        section = path.rsplit(".", 1)[0]
        rules = {n: r for n, r in rule_registry(self.registry).items() if r.declared}
        out = {}
        for name, table in value.items():
            where = f"{section}.{name}"
            if name not in rules:
                raise ConfigError(where, _unknown(name, rules, f"{self.word} with parameters", prefix=f"{section}.") if rules else
                                  f"no registered {self.word} declares parameters")
            if not isinstance(table, dict):
                raise ConfigError(where, f"must be a table [{where}] of {name!r}'s parameters, got {table!r}")
            declared = rules[name].declared
            for k in table:
                if k not in declared:
                    raise ConfigError(f"{where}.{k}", _unknown(k, declared, f"parameter of {self.word} {name!r}", prefix=f"{where}."))
            out[name] = {k: declared[k].metadata["check"](v, f"{where}.{k}") for k, v in table.items()}
        return RuleValues(out, self.registry)


def rule_tables(doc: str = "the step rules' own parameters: a table [SECTION.RULE] each", registry: str = "stepsize"):
    """A section field holding :class:`RuleValues` (written as nested tables, not as one key).

    Parameters
    ----------
    doc : str, optional
        The field's one-line doc.
    registry : str, optional
        Whose parameters the tables hold: 'stepsize' (step rules) or 'orders' (update orders).

    Returns
    -------
    dataclasses.Field
        A field with a :class:`RuleValues` default and the :class:`RuleTables` constraint.
    """
    return field(default_factory=lambda: RuleValues(registry=registry),
                 metadata={"check": RuleTables(registry), "doc": doc, "row": False, "tables": True, "registry": registry})


def _tables_field(section) -> str | None:
    """The name of a section's rule-tables field, if it has one."""
    return next((f.name for f in fields(section) if f.metadata.get("tables")), None)


def _tables_registry(section):
    """The registry of a section's rule tables (:func:`rule_registry`), or None."""
    name = _tables_field(section)
    if name is None:
        return None
    return rule_registry(next(f for f in fields(section) if f.name == name).metadata["registry"])


def _declared_items(section):
    """(path, field, value) of every parameter that registered step rules (or update orders)
    declare, for a section with rule tables: the given value or the declared default."""
    name = _tables_field(section)
    if name is None:
        return []
    values = getattr(section, name)
    return [(f"{section.name}.{r}.{k}", f, values.get(r, k)) for r, rule in _tables_registry(section).items()
            for k, f in rule.declared.items()]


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
    kind: ClassVar[str] = "mobile"  # the network kind of its results (diffswarm.kinds)

    @classmethod
    def section_types(cls) -> dict:
        """The section classes of the scenario, by section name.

        Returns
        -------
        dict
            section name -> Section class.
        """
        return {f.name: f.default_factory for f in fields(cls)}

    def replace(self, **changes) -> Self:
        """A copy with some fields changed, addressed as ``"section.field"`` or plain section names.

        Parameters
        ----------
        **changes
            "section.field" -> new value; a step rule's own parameter as "section.RULE.NAME" (or
            "section.RULE" -> {name: value}).

        Returns
        -------
        Scenario
            The new, validated scenario (``self`` is unchanged).

        Raises
        ------
        ConfigError
            If a section or key is unknown or a value is invalid.

        Examples
        --------
        >>> from diffswarm import presets
        >>> cfg = presets.paper().replace(**{"motion.xi1": 0.5, "stepsize.far_test": "range"})
        >>> cfg.motion.xi1, cfg.stepsize.far_test
        (0.5, 'range')
        >>> presets.paper().replace(**{"motion.xi1": -1})
        Traceback (most recent call last):
        ...
        diffswarm.errors.ConfigError: motion.xi1: must be >= 0, got -1
        """
        by_section: dict[str, dict] = {}
        for key, value in changes.items():
            sec, _, name = key.partition(".")
            by_section.setdefault(sec, {})[name] = value
        new = {}
        for sec, kv in by_section.items():
            if sec not in {f.name for f in fields(self)}:
                bare = path_hint(sec, self) if not name else ""  # a field named without its section
                raise ConfigError(sec, f"not a section.field path{bare}" if bare else _unknown(sec, [f.name for f in fields(self)], "section"))
            cur = getattr(self, sec)
            valid = {f.name for f in fields(cur)}
            tables_name = _tables_field(cur)
            tables = getattr(cur, tables_name).as_dict() if tables_name else None
            plain = {}
            for k, v in kv.items():
                rule, dot, param_name = k.partition(".")
                if tables is not None and k not in valid and (dot or isinstance(v, dict)):  # a rule's own parameter
                    tables.setdefault(rule, {}).update({param_name: v} if dot else v)
                elif k not in valid:
                    raise ConfigError(f"{sec}.{k}", _unknown_key(k, valid, sec, self))
                else:
                    plain[k] = v
            if tables is not None and tables != getattr(cur, tables_name).as_dict():
                plain[tables_name] = tables
            new[sec] = dataclasses.replace(cur, **plain)
        return dataclasses.replace(self, **self._follow(new))

    # -- dict / TOML -------------------------------------------------------------------------

    @classmethod
    def from_dict(cls, data: dict) -> Self:
        """Validate a nested dict (as read from TOML); unknown sections and keys are errors.

        Parameters
        ----------
        data : dict
            {section: {key: value}}; a step rule's table as {section: {RULE: {name: value}}}.

        Returns
        -------
        Scenario
            The validated scenario; omitted keys take their defaults.
        """
        try:
            return cls._from_dict(data)
        except ConfigError:
            other = _kind_of_file(cls, data)
            if other is None:
                raise
            raise WrongKindError(other) from None

    @classmethod
    def _from_dict(cls, data: dict) -> Self:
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
            tables_name = _tables_field(sec)
            plain, tables = {}, {}
            for key, value in body.items():
                if tables_name and key not in valid and isinstance(value, dict):
                    tables[key] = value  # [section.RULE]: a step rule's own parameters
                elif key not in valid or key == tables_name:
                    raise ConfigError(f"{sec_name}.{key}", _unknown_key(key, [v for v in valid if v != tables_name], sec_name, cls))
                else:
                    plain[key] = value
            if tables:
                plain[tables_name] = tables
            kwargs[sec_name] = sec(**plain)
        return cls(**kwargs)

    @classmethod
    def from_toml(cls, text: str) -> Self:
        """Read a scenario from TOML text (see :meth:`from_dict`).

        Parameters
        ----------
        text : str
            The TOML document.

        Returns
        -------
        Scenario
            The validated scenario.

        Raises
        ------
        ConfigError
            If the TOML is malformed or the scenario invalid.

        Examples
        --------
        >>> from diffswarm import Config, presets
        >>> cfg = presets.paper()
        >>> Config.from_toml(cfg.to_toml()) == cfg
        True
        """
        return cls.from_dict(parse_toml(text))

    def to_dict(self) -> dict:
        """The scenario as a nested dict of plain values (what :meth:`from_dict` reads).

        Returns
        -------
        dict
            {section: {key: value}}, with the rule tables as nested dicts.
        """
        out = {}
        for f in fields(self):
            sec = getattr(self, f.name)
            body = {g.name: _plain(getattr(sec, g.name)) for g in fields(sec) if not g.metadata.get("tables")}
            name = _tables_field(sec)
            if name:
                body.update(getattr(sec, name).as_dict())
            out[f.name] = body
        return out

    def to_toml(self, comments: bool = False) -> str:
        """TOML text that :meth:`from_toml` reads back to an equal config.

        Parameters
        ----------
        comments : bool, optional
            Add a header, each section's doc and each key's doc (and commented rule-parameter defaults).

        Returns
        -------
        str
            The TOML text.
        """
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
                if g.metadata.get("tables"):
                    continue
                line = f"{g.name} = {_toml_value(getattr(sec, g.name))}"
                if comments:
                    line = f"{line:<36} # {g.metadata['doc']}"
                out.append(line)
            out.extend(_tables_toml(sec, comments))
        return "\n".join(out) + "\n"

    def _follow(self, new: dict) -> dict:
        """Sections to reset when others change (override)."""
        return new


def _tables_toml(sec, comments: bool) -> list:
    """The lines of a section's rule tables: ``[section.RULE]`` and its given values; with
    ``comments``, every other declared parameter as a commented default."""
    name = _tables_field(sec)
    if name is None:
        return []
    values = getattr(sec, name)
    given = values.as_dict()
    out = []
    for rule, r in rule_registry(values.registry).items():
        if not r.declared or (rule not in given and not comments):
            continue
        out.append("")
        out.append(f"[{sec.name}.{rule}]" if rule in given else
                   f"# [{sec.name}.{rule}]   (the own parameters of {_RULE_WORDS[values.registry]} {rule!r})")
        for k, f in r.declared.items():
            if k in given.get(rule, {}):
                line = f"{k} = {_toml_value(given[rule][k])}"
            else:
                line = f"# {k} = {_toml_value(f.default)}"
            out.append(f"{line:<36} # {f.metadata['doc']}" if comments else line)
    return out


def row_fields(scenario) -> dict:
    """{'section.field': value} of the per-row parameters (declared ``row=True``), the step
    rules' declared per-row parameters as 'section.RULE.NAME'.

    Parameters
    ----------
    scenario : Scenario
        The scenario.

    Returns
    -------
    dict
        'section.field' (or 'section.RULE.NAME') -> value.
    """
    out = {}
    for s in fields(scenario):
        sec = getattr(scenario, s.name)
        out.update({f"{s.name}.{g.name}": getattr(sec, g.name) for g in fields(sec) if g.metadata["row"]})
        out.update({path: v for path, f, v in _declared_items(sec) if f.metadata["row"]})
    return out


def row_values(points, repeat: int) -> dict:
    """{bare field name: (len(points) * repeat,) array}: each point's per-row parameters, repeated
    for its ``repeat`` rows (its algorithms x runs).

    Parameters
    ----------
    points : sequence of Scenario
        The P points of a batch.
    repeat : int
        Rows per point (A runs).

    Returns
    -------
    dict
        field name -> (P * repeat,) float array, the B per-row values.
    """
    per_point = [row_fields(c) for c in points]
    return {path.split(".", 1)[1]: np.repeat(np.array([v[path] for v in per_point], float), repeat) for path in per_point[0]}


def batch_key(scenario, ignore=()) -> dict:
    """{'section.field': value} of every field that is *not* per-row: scenarios can share a batch
    only where these agree (``ignore``: fields the caller handles per point, e.g. the target).

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    ignore : iterable of str, optional
        Section names or 'section.field' paths to leave out.

    Returns
    -------
    dict
        'section.field' -> value of every fixed (not per-row) field.
    """
    out = {}
    for s in fields(scenario):
        if s.name in ignore:
            continue
        sec = getattr(scenario, s.name)
        out.update({f"{s.name}.{g.name}": getattr(sec, g.name) for g in fields(sec)
                    if not g.metadata["row"] and not g.metadata.get("tables") and f"{s.name}.{g.name}" not in ignore})
        out.update({path: v for path, f, v in _declared_items(sec) if not f.metadata["row"] and path not in ignore})
    return out


def check_batchable(points, ignore=(), allowed: str = "per-row parameters") -> None:
    """Refuse points that differ in a field that fixes array shapes or code paths (naming it).

    Parameters
    ----------
    points : sequence of Scenario
        The points of a batch.
    ignore : iterable of str, optional
        Sections or fields allowed to differ (see :func:`batch_key`).
    allowed : str, optional
        What may differ, for the message.

    Raises
    ------
    ConfigError
        Naming the first field in which a point differs from point 0.
    """
    ref = batch_key(points[0], ignore)
    for p, cfg in enumerate(points[1:], 1):
        other = batch_key(cfg, ignore)
        diff = [k for k in ref if ref[k] != other[k]]
        if diff:
            raise ConfigError(diff[0], f"point {p} has {other[diff[0]]!r}, point 0 {ref[diff[0]]!r}: points of one batch "
                              f"may differ only in {allowed} (simulate them separately)")


def read_scenario(path: str | Path, kind: type) -> Scenario:
    """Read and validate a TOML scenario file as a ``kind`` (a :class:`Scenario` subclass).

    Parameters
    ----------
    path : str or Path
        The TOML file.
    kind : type
        The Scenario subclass, e.g. :class:`~diffswarm.Config`.

    Returns
    -------
    Scenario
        The validated scenario.
    """
    def parse(text):
        try:
            return kind.from_toml(text)
        except WrongKindError as exc:  # name the file in the command to run it with
            raise WrongKindError(exc.other, str(path)) from None

    return read_file(path, "config", parse)


#: the tables of a study file (diffswarm sweep), told apart from a scenario's sections
STUDY_TABLES = frozenset({"study", "sweep"})


class WrongKindError(ConfigError):
    """A file of another kind than the one being read: a static scenario given to ``diffswarm run``,
    a mobile one to ``diffswarm static``, a study file to either. The message says which command
    runs it.

    Parameters
    ----------
    other : type or str
        The Scenario class the file is, or ``"study"``.
    file : str, optional
        The file, as the command line names it (None: a document read in Python).
    where : str, optional
        What the message starts with (the file, when read from one).
    """

    def __init__(self, other, file: str | None = None, where: str = ""):
        self.other, self.file = other, file
        if other == "study":
            what, command, reader = "a study file", "sweep", "read it with diffswarm.study.load_study"
        else:
            what, command, reader = f"a {other.kind} scenario", other.command, f"read it as a {other.__name__}"
        if file is None:
            super().__init__("", f"{where}this is {what}: {reader} (`diffswarm {command} FILE`)")
        else:
            super().__init__("", f"{where}this is {what}: run it with `diffswarm {command} {file}`")


def _kind_of_file(cls, data):
    """What a document that ``cls`` refuses is instead: ``"study"`` (only [study] and [sweep]), or
    another Scenario class whose sections hold every table of it and that has a section, or a key
    of a shared section, that ``cls`` lacks (a value wrong for ``cls`` says nothing of the kind); else None."""
    if not isinstance(data, dict) or not data:
        return None
    tables = set(data)
    if tables <= STUDY_TABLES:
        return "study"
    own = cls.section_types()
    for other in Scenario.__subclasses__():
        theirs = other.section_types()
        if other is cls or other.kind == cls.kind or not tables <= set(theirs):
            continue
        if not tables <= set(own):
            return other  # a section only the other kind has
        for name, body in data.items():
            mine, its = ({f.name for f in fields(t[name])} for t in (own, theirs))
            if isinstance(body, dict) and any(k not in mine and k in its for k in body):
                return other  # a key only the other kind's section has
    return None


def read_file(path: str | Path, what: str, parse):
    """``parse(text)`` of a file; a missing or unreadable file, or a parse error, is a ConfigError
    that names the file.

    Parameters
    ----------
    path : str or Path
        The file (read up to MAX_FILE_BYTES, UTF-8).
    what : str
        What the file is, for messages ('config', 'study').
    parse : callable
        text -> result.

    Returns
    -------
    object
        ``parse(text)``.
    """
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
    except WrongKindError as exc:  # kept as such: a study tells a wrong base kind from a bad value
        raise WrongKindError(exc.other, exc.file, where=f"{p}: ") from None
    except ConfigError as exc:
        raise ConfigError("", f"{p}: {exc}") from None


def parse_toml(text: str, path: str = "") -> dict:
    """The tables of a TOML document; malformed TOML is a one-line ConfigError (every TOML entry
    point reads through here: scenario and study files, a study's base, ``--set`` values).

    Parameters
    ----------
    text : str
        The TOML document.
    path : str, optional
        The field or option reported in the error ('' for a whole file).

    Returns
    -------
    dict
        The parsed document.

    Raises
    ------
    ConfigError
        If the text is not TOML, holds an integer of more than 4300 digits, or nests arrays or
        inline tables deeper than the parser can follow.
    """
    try:
        return tomllib.loads(text)
    except RecursionError:
        raise ConfigError(path, "malformed TOML: arrays or inline tables nested too deep") from None
    except (tomllib.TOMLDecodeError, ValueError) as exc:  # ValueError: an integer of more than 4300 digits
        raise ConfigError(path, f"malformed TOML: {exc}") from None


def field_paths(scenario) -> list:
    """Every field's path in a scenario, 'section.field', and the step rules' declared parameters
    as 'section.RULE.NAME'.

    Parameters
    ----------
    scenario : Scenario or type
        The scenario, or its class (the rule parameters are those registered now).

    Returns
    -------
    list of str
        The paths, section by section.
    """
    out = []
    for name, sec in scenario.section_types().items():
        out += [f"{name}.{g.name}" for g in fields(sec) if not g.metadata.get("tables")]
        if _tables_field(sec):
            out += [f"{name}.{r}.{k}" for r, rule in _tables_registry(sec).items() for k in rule.declared]
    return out


def path_hint(name: str, scenario) -> str:
    """' (did you mean motion.xi1?)' for a name given without its section: the fields whose last
    part is ``name``, else those whose last part is close to it ('' when none is).

    Parameters
    ----------
    name : str
        The name as given, e.g. 'xi1' (or a mistyped 'xl1').
    scenario : Scenario or type
        The scenario whose fields are meant, or its class.

    Returns
    -------
    str
        The hint, to append to a message, or ''.
    """
    paths = field_paths(scenario)
    last = {}
    for path in paths:
        last.setdefault(path.rsplit(".", 1)[1], []).append(path)
    found = last.get(name) or [p for close in difflib.get_close_matches(name, list(last), n=3, cutoff=0.6) for p in last[close]]
    return f" (did you mean {' or '.join(found)}?)" if found else ""


def _unknown_key(key, valid, section, scenario):
    """'unknown key; ...' with a close key of the section, else the same key in other sections."""
    if difflib.get_close_matches(key, list(valid), n=1, cutoff=0.6):
        return _unknown(key, valid, "key", prefix=f"{section}.")
    elsewhere = [p for p in field_paths(scenario) if p.rsplit(".", 1)[1] == key and not p.startswith(f"{section}.")]
    return f"unknown key; did you mean {' or '.join(elsewhere)}?" if elsewhere else _unknown(key, valid, "key")


def _unknown(name, valid, what, prefix=""):
    close = difflib.get_close_matches(name, list(valid), n=1, cutoff=0.6)
    hint = f"; did you mean {prefix + close[0]!r}?" if close else f"; allowed: {', '.join(sorted(valid))}"
    return f"unknown {what}{hint}"


def _plain(v: Any):
    if hasattr(v, "to_plain"):  # a value that holds tables (targets.list)
        return v.to_plain()
    return list(v) if isinstance(v, tuple) else v


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if hasattr(v, "to_plain"):
        return _toml_value(v.to_plain())
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):  # an inline table (the targets of targets.list)
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {v!r} as TOML")
