"""Scenario configuration: frozen dataclasses, declarative validation, TOML in and out.

Every field is declared with :func:`param`, which carries its default, its constraint and a
one-line doc (the doc becomes the comment in ``diffswarm config --preset ...``). Validation runs
in ``__post_init__``, so a config built in Python, read from TOML or derived with
``dataclasses.replace`` is always valid. Errors name the field path, the value and what is
allowed: ``motion.xi1: must be >= 0, got -1``.

Symbols follow model.md section 2.1 (xi1, xi2, xi3, mu, delta, alpha, beta, gamma, eta, kappa, s, r, R).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, ClassVar

from .algorithms import ALGORITHMS
from .errors import ConfigError
from .network.neighbors import BACKENDS
from .network.weights import COMBINATION_RULES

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
    """An integer in an interval."""

    def describe(self) -> str:
        return super().describe().replace("a number", "an integer")

    def __call__(self, value, path):
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            else:
                raise ConfigError(path, f"{self.describe()}, got {value!r}")
        Real.__call__(self, value, path)
        return int(value)


class Choice:
    """One of a fixed set of values."""

    def __init__(self, options):
        self.options = tuple(options)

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


def param(default, check, doc: str):
    """Declare a config field: its default, its constraint and the doc line written to TOML."""
    kw = {"default_factory": lambda: default} if isinstance(default, (list, tuple)) else {"default": default}
    return field(metadata={"check": check, "doc": doc}, **kw)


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


# ----------------------------------------------------------------------------------------------
# sections


@dataclass(frozen=True)
class NetworkSection(Section):
    name: ClassVar[str] = "network"
    doc: ClassVar[str] = "The agents and their initial state (model.md E8, E14)."
    nodes: int = param(50, Int(1), "N, number of agents")
    dim: int = param(2, Choice((2, 3)), "M, dimension of space: 2 or 3")
    region: float = param(10.0, Real(0, lo_open=True), "initial positions x_{k,0} ~ U([0, region]^M)")
    initial_speed: float = param(1.0, Real(0), "|v_{k,0}|: initial velocities have random directions and this speed")


@dataclass(frozen=True)
class TargetSection(Section):
    name: ClassVar[str] = "target"
    doc: ClassVar[str] = "The target w° that the network estimates and pursues."
    position: tuple = param((), ListOf(Real()), "w°, one coordinate per dimension; [] means 120 in every dimension")


@dataclass(frozen=True)
class SensingSection(Section):
    name: ClassVar[str] = "sensing"
    doc: ClassVar[str] = "Measurement model (model.md 1.1, E9)."
    model: str = param(
        "range", Choice(("range", "position")),
        "'range': the seed's d_k(i) = u_{k,i} w° + n (range and direction); "
        "'position': Tu & Sayed's noisy target position q = w° + eta",
    )
    kappa: float = param(0.01, Real(0), "noise variance sigma^2_k(i) = kappa * |w° - x_{k,i}|^2 (per coordinate for 'position')")
    sigma_theta: float = param(0.0, Real(0), "std of the angle noise on the direction u (radians); 0 = true direction")
    eps: float = param(1e-9, Real(0, lo_open=True), "a node closer to w° than this skips its adaptation term (direction undefined)")


@dataclass(frozen=True)
class NeighborsSection(Section):
    name: ClassVar[str] = "neighbors"
    doc: ClassVar[str] = "Geometric neighbourhood G_{k,i} (model.md E11, E15)."
    rule: str = param("nearest", Choice(("nearest", "radius")), "'nearest': the n_nn nearest others within radius; 'radius': all within radius")
    n_nn: int = param(4, Int(1), "n_nn, the cap on other nodes for rule 'nearest'")
    radius: float = param(6.0, Real(0, lo_open=True), "R, communication and sensing radius")
    backend: str = param("auto", Choice(("auto",) + BACKENDS),
                         "neighbour search: 'dense' pairwise, 'cells' (cell lists), 'kdtree' (scipy cKDTree); 'auto': dense up to 256 nodes, cells above")


@dataclass(frozen=True)
class DiffusionSection(Section):
    name: ClassVar[str] = "diffusion"
    doc: ClassVar[str] = "Adapt-then-combine diffusion of w and v^g (model.md 1.2, 1.3, E10, E13)."
    mu: float = param(0.5, Real(0, lo_open=True), "mu, the fixed step size of the target estimate (atc, selective, noncooperative)")
    delta: float = param(0.5, Real(0, lo_open=True), "delta, the step size of the centre-of-gravity velocity estimate v^g")
    share_data: bool = param(True, Bool(), "neighbours exchange raw data for the adapt step (C = 1/|N_k|); false: C^w = C^v = I")
    combination: str = param("uniform", Choice(tuple(COMBINATION_RULES)), "combination rule for A^w and A^v (and C when data are shared)")


@dataclass(frozen=True)
class StepSizeSection(Section):
    name: ClassVar[str] = "stepsize"
    doc: ClassVar[str] = "The seed's distance-based variable step size (algorithms proposed, vss; model.md E2-E7)."
    alpha: float = param(1.05, Real(1), "alpha, far-field growth factor: mu <- min(alpha mu, mu_max)")
    beta: float = param(0.85, Real(0, 1, hi_open=True), "beta, near-field forgetting factor: mu <- clip(beta mu + gamma e^2)")
    gamma: float = param(0.001, Real(0), "gamma, near-field error gain")
    mu0: float = param(0.5, Real(0, lo_open=True), "mu_{k,-1}, the initial step size")
    mu_max: float = param(1.0, Real(0, lo_open=True), "mu_max, upper clip")
    mu_min: float = param(0.05, Real(0, lo_open=True), "mu_min, lower clip")
    s: float = param(400.0, Real(0, lo_open=True), "s, far-field threshold on the squared distance")
    far_test: str = param("estimate", Choice(("estimate", "range")), "'estimate': |w_{k,i-1} - x_{k,i}|^2 > s; 'range': (measured range)^2 > s")

    def check(self):
        if self.mu_min > self.mu_max:
            raise ConfigError("stepsize.mu_min", f"must be <= stepsize.mu_max ({self.mu_max:g}), got {self.mu_min:g}")
        if not self.mu_min <= self.mu0 <= self.mu_max:
            raise ConfigError("stepsize.mu0", f"must lie in [stepsize.mu_min, stepsize.mu_max] = [{self.mu_min:g}, {self.mu_max:g}], got {self.mu0:g}")


@dataclass(frozen=True)
class SelectiveSection(Section):
    name: ClassVar[str] = "selective"
    doc: ClassVar[str] = "Selective cooperation (algorithms proposed, selective; model.md E4, E12)."
    eta: float = param(0.9, Real(0, 1, hi_open=True), "eta, forgetting factor of the noise-variance estimate sigma^2-hat")
    oracle_variance: bool = param(False, Bool(), "rank neighbours by the true kappa |x - w°|^2 instead of the estimate")


@dataclass(frozen=True)
class MotionSection(Section):
    name: ClassVar[str] = "motion"
    doc: ClassVar[str] = "Motion law v = xi1 h(w - x) + xi2 v^g + xi3 delta (+ xi_g g/|g|), x <- x + dt v (model.md 1.4, E14-E16)."
    xi1: float = param(0.8, Real(0), "xi1, weight of the pull towards the target estimate")
    xi2: float = param(0.5, Real(0), "xi2, weight of the centre-of-gravity velocity estimate v^g")
    xi3: float = param(0.8, Real(0), "xi3, weight of the spacing spring")
    xi_g: float = param(0.0, Real(0), "Tu & Sayed's alpha: weight of the move toward lower noise g/|g| (0 in the seed)")
    dt: float = param(0.5, Real(0, lo_open=True), "Delta t, the time step")
    r: float = param(2.0, Real(0), "r, the desired spacing between neighbours")
    h: str = param("unit", Choice(("unit", "saturated")), "pull h(y): 'unit' y/|y| (seed); 'saturated' y if |y| <= s_h else s_h y/|y| (Tu & Sayed)")
    s_h: float = param(1.0, Real(0, lo_open=True), "s_h, saturation radius of h = 'saturated'")
    normalize_spacing: bool = param(False, Bool(), "divide the spacing sum by the number of geometric neighbours")


@dataclass(frozen=True)
class SimulationSection(Section):
    name: ClassVar[str] = "simulation"
    doc: ClassVar[str] = "What to run."
    algorithms: tuple = param(["atc", "proposed"], ListOf(Choice(tuple(ALGORITHMS)), min_len=1), "algorithms to compare: " + ", ".join(ALGORITHMS))
    runs: int = param(50, Int(1), "Monte Carlo runs (run j uses child j of SeedSequence(seed))")
    iterations: int = param(400, Int(1), "T, iterations i = 0 .. T-1")
    seed: int = param(2016, Int(0), "root seed")
    snapshots: tuple = param([1, 50, 150, 300], ListOf(Int(0)), "iterations at which run 0's positions are stored")

    def check(self):
        if len(set(self.algorithms)) != len(self.algorithms):
            raise ConfigError("simulation.algorithms", f"lists an algorithm twice: {list(self.algorithms)}")
        late = [s for s in self.snapshots if s >= self.iterations]
        if late:
            raise ConfigError("simulation.snapshots", f"every entry must be < simulation.iterations ({self.iterations}), got {late[0]}")


SECTIONS = (NetworkSection, TargetSection, SensingSection, NeighborsSection, DiffusionSection,
            StepSizeSection, SelectiveSection, MotionSection, SimulationSection)


class Scenario:
    """Base of a complete scenario: a frozen dataclass whose fields are sections."""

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
        except tomllib.TOMLDecodeError as exc:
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
            out.append("# Symbols follow docs/model.md; `diffswarm run THIS.toml` runs it.")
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


@dataclass(frozen=True)
class Config(Scenario):
    """A complete mobile scenario. Build it with defaults, from a dict or TOML, or from a preset."""

    network: NetworkSection = field(default_factory=NetworkSection)
    target: TargetSection = field(default_factory=TargetSection)
    sensing: SensingSection = field(default_factory=SensingSection)
    neighbors: NeighborsSection = field(default_factory=NeighborsSection)
    diffusion: DiffusionSection = field(default_factory=DiffusionSection)
    stepsize: StepSizeSection = field(default_factory=StepSizeSection)
    selective: SelectiveSection = field(default_factory=SelectiveSection)
    motion: MotionSection = field(default_factory=MotionSection)
    simulation: SimulationSection = field(default_factory=SimulationSection)

    def __post_init__(self):
        pos = self.target.position
        if len(pos) == 0:
            object.__setattr__(self, "target", TargetSection(position=(120.0,) * self.network.dim))
        elif len(pos) != self.network.dim:
            raise ConfigError("target.position", f"must have network.dim = {self.network.dim} coordinates, got {len(pos)}")

    def _follow(self, new):
        if "network" in new and "target" not in new and len(self.target.position) != new["network"].dim:
            new["target"] = TargetSection()  # a default target follows the dimension
        return new

    @property
    def w_o(self) -> tuple:
        """The target w° as a tuple of M floats."""
        return self.target.position

def load_config(path: str | Path, kind: type = None) -> Scenario:
    """Read and validate a TOML scenario file (a mobile :class:`Config` unless ``kind`` says otherwise)."""
    kind = kind or Config
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError("", f"config file not found: {p}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError("", f"cannot read config file {p}: {exc}") from None
    try:
        return kind.from_toml(text)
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
