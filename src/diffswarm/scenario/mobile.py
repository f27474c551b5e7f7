"""The mobile scenario (:class:`Config`): every field of model.md 2.1 and its options.

Fields marked per-row (``row=True``) may differ between the points of one batch; see
:mod:`diffswarm.scenario.schema`.
"""

from __future__ import annotations

import dataclasses
import difflib
from dataclasses import dataclass, field
from typing import ClassVar

from ..algorithms import ALGORITHMS, check_combinations, names_for
from ..errors import ConfigError
from ..stages.motion import PULLS
from ..stages.neighbors import BACKENDS, RULES
from ..stages.placement import PLACEMENTS
from ..stages.sensing import MEASUREMENT_MODELS
from ..stages.target import TRAJECTORIES
from ..stages.weights import ADAPTIVE_RULE, COMBINATION_RULES
from .communication import MobileCommunicationSection
from .orders import OrdersSection
from .schema import (
    MAX_ITERATIONS,
    MAX_NODES,
    MAX_RUNS,
    MAX_SEED,
    Bool,
    Choice,
    Int,
    ListOf,
    Real,
    RuleValues,
    Scenario,
    Section,
    Text,
    param,
    rule_tables,
)
from .world import AdversariesSection, MobileFaultsSection


@dataclass(frozen=True)
class NetworkSection(Section):
    """[network]: the agents, N nodes in M = 2 or 3 dimensions (model.md E8)."""
    name: ClassVar[str] = "network"
    doc: ClassVar[str] = "The agents (model.md E8)."
    nodes: int = param(50, Int(1, MAX_NODES), "N, number of agents")
    dim: int = param(2, Choice((2, 3)), "M, dimension of space: 2 or 3")


@dataclass(frozen=True)
class InitialSection(Section):
    """[initial]: the initial state x_{k,0}, v_{k,0}, w_{k,-1}, v^g_{k,-1} (model.md E14)."""
    name: ClassVar[str] = "initial"
    doc: ClassVar[str] = "The initial state x_{k,0}, v_{k,0}, w_{k,-1}, v^g_{k,-1} (model.md E14)."
    placement: str = param("box", Choice(PLACEMENTS), "'box' (cube of side size), 'disc' (disc / ball of diameter size) or 'file'")
    centre: tuple = param([], ListOf(Real()), "centre of the box or disc; [] means size/2 in every coordinate (the seed's [0, 10]^M)")
    size: float = param(10.0, Real(0, lo_open=True), "side of the box, or diameter of the disc")
    file: str = param("", Text(), "placement 'file': .npy or CSV with N x M positions (relative to the config file)")
    draw: str = param("per_run", Choice(("per_run", "fixed")), "'per_run': each run its own placement; 'fixed': one placement (from seed) for all runs")
    seed: int = param(0, Int(0, MAX_SEED), "seed of the fixed placement (draw = 'fixed'); apart from every run's noise")
    speed: float = param(1.0, Real(0), "|v_{k,0}|: initial velocities have random directions and this speed")
    w: tuple = param([], ListOf(Real()), "w_{k,-1} for every node; [] means 0")
    vg: str = param("v0", Choice(("v0", "zero")), "v^g_{k,-1}: 'v0' (the node's own v_{k,0}) or 'zero'")

    def check(self):
        """Refuse placement 'file' without a file (ConfigError)."""
        if self.placement == "file" and not self.file:
            raise ConfigError("initial.file", "placement 'file' needs a file of positions")


@dataclass(frozen=True)
class TargetSection(Section):
    """[target]: the target w°(i) that the network estimates and pursues, and its trajectory."""
    name: ClassVar[str] = "target"
    doc: ClassVar[str] = "The target w°(i) that the network estimates and pursues; time t = i motion.dt, speeds per unit time."
    position: tuple = param((), ListOf(Real()), "w°(0), one coordinate per dimension; [] means 120 in every dimension")
    trajectory: str = param("static", Choice(lambda: tuple(t for t in TRAJECTORIES if t != "jump")),
                            "'static', 'constant_velocity', 'circle', 'waypoints', 'random_walk' or 'evasive'")
    velocity: tuple = param([], ListOf(Real()), "constant_velocity: v°; [] means 0")
    radius: float = param(30.0, Real(0, lo_open=True), "circle: its radius; the circle's centre is position - (radius, 0[, 0])")
    angular_speed: float = param(0.02, Real(), "circle: radians per unit time (negative: clockwise)", row=True)
    waypoints: tuple = param([], ListOf(ListOf(Real())), "waypoints: the points visited after position, in order")
    loop: bool = param(False, Bool(), "waypoints: go back to position and round again (false: stop at the last)")
    speed: float = param(1.0, Real(0), "waypoints, evasive: the target's speed", row=True)
    q2: float = param(0.01, Real(0), "random_walk: w°(i) = w°(i-1) + q_i, q_i ~ N(0, q2 I) per iteration", row=True)
    max_turn: float = param(0.5, Real(0), "evasive: the largest turn, radians per unit time")
    flee_from: str = param("centroid", Choice(("centroid", "nearest")), "evasive: run from the live nodes' centroid or the nearest live node")
    capture_radius: float = param(10.0, Real(0, lo_open=True), "capture: the centroid within this distance of w°(i)")

    def check(self):
        """Refuse trajectory 'waypoints' without waypoints (ConfigError)."""
        if self.trajectory == "waypoints" and not self.waypoints:
            raise ConfigError("target.waypoints", "trajectory 'waypoints' needs at least one waypoint")


#: the keys a target of [targets] list takes: those of [target] but the capture radius (one for all)
TARGET_KEYS = tuple(f.name for f in dataclasses.fields(TargetSection) if f.name != "capture_radius")


class TargetList(tuple):
    """The targets of ``targets.list``: a tuple of :class:`TargetSection`, one per target, each with
    its own start and trajectory. ``to_plain()`` gives the tables TOML holds (position and the keys
    that differ from their defaults)."""

    def to_plain(self) -> list:
        """The targets as a list of plain tables.

        Returns
        -------
        list of dict
            One {key: value} per target: its position and every key off its default.
        """
        default = TargetSection()
        out = []
        for t in self:
            table = {"position": list(t.position)}
            for k in TARGET_KEYS:
                v = getattr(t, k)
                if k != "position" and v != getattr(default, k):
                    table[k] = list(v) if isinstance(v, tuple) else v
            out.append(table)
        return out


class _TargetTable:
    """An item of ``targets.list``: a table of a target's keys (checked by :class:`TargetTables`)."""

    def describe(self) -> str:
        """What the constraint allows, as the message fragment of a :class:`ConfigError`.

        Returns
        -------
        str
            "must be a table of a target's keys".
        """
        return "must be a table of a target's keys"


class TargetTables(ListOf):
    """The constraint of ``targets.list``: [] (one target, the [target] section) or two or more
    tables, each a target with its ``position`` and any trajectory key of [target], every value
    checked by that key's own constraint under the path ``targets.list[j].KEY`` (a list whose
    items are tables: a :class:`ListOf` to whatever walks the constraints)."""

    def __init__(self):
        super().__init__(_TargetTable(), min_len=0)

    def describe(self) -> str:
        """What the constraint allows, as the message fragment of a :class:`ConfigError`.

        Returns
        -------
        str
            "must be [] or a list of two or more tables ...".
        """
        return "must be [] or a list of two or more tables, one per target, each with its position and [target] trajectory keys"

    def __call__(self, value, path):
        if isinstance(value, TargetList):
            return value
        if isinstance(value, (str, bytes, dict)) or not isinstance(value, (list, tuple)):
            raise ConfigError(path, f"{self.describe()}, got {value!r}")
        spec = {f.name: f for f in dataclasses.fields(TargetSection)}
        out = []
        for j, t in enumerate(value):
            where = f"{path}[{j}]"
            if isinstance(t, TargetSection):
                out.append(t)
                continue
            if not isinstance(t, dict):
                raise ConfigError(where, f"must be a table of a target's keys ({', '.join(TARGET_KEYS)}), got {t!r}")
            for k in t:
                if k not in TARGET_KEYS:
                    close = difflib.get_close_matches(k, TARGET_KEYS, n=1)
                    hint = f"did you mean {where}.{close[0]}?" if close else "allowed: " + ", ".join(TARGET_KEYS)
                    raise ConfigError(f"{where}.{k}", f"unknown key; {hint}")
            if "position" not in t:
                raise ConfigError(f"{where}.position", "every target needs its position w°(0)")
            checked = {k: spec[k].metadata["check"](v, f"{where}.{k}") for k, v in t.items()}
            if checked.get("trajectory") == "waypoints" and not checked.get("waypoints"):
                raise ConfigError(f"{where}.waypoints", "trajectory 'waypoints' needs at least one waypoint")
            out.append(dataclasses.replace(TargetSection(), **checked))
        if len(out) == 1:
            raise ConfigError(path, "needs two or more targets (one target is the [target] section), got 1")
        return TargetList(out)


@dataclass(frozen=True)
class TargetsSection(Section):
    """[targets]: two or more targets at once; node k measures, estimates and pursues target k mod T."""
    name: ClassVar[str] = "targets"
    doc: ClassVar[str] = ("Several targets (a swarm that splits between them): node k is assigned target k mod T and "
                          "measures it; [] means the one target of [target]. TOML: [[targets.list]] tables, or "
                          "list = [{position = [...]}, ...].")
    list: tuple = field(default_factory=lambda: TargetList(()),
                        metadata={"check": TargetTables(), "row": False, "units": None,
                                  "doc": "the targets, each a table with position and any [target] trajectory key "
                                         "(trajectory, velocity, radius, angular_speed, waypoints, loop, speed, q2, max_turn, "
                                         "flee_from); target.capture_radius is every target's"})


@dataclass(frozen=True)
class SensingSection(Section):
    """[sensing]: the measurement model, d_k(i) = u_{k,i} w° + n_k(i) with sigma^2_k(i) = kappa ||w° - x_{k,i}||^2 (model.md 1.1, E9)."""
    name: ClassVar[str] = "sensing"
    doc: ClassVar[str] = "Measurement model (model.md 1.1, E9)."
    model: str = param(
        "range", Choice(tuple(MEASUREMENT_MODELS)),
        "'range': the seed's d_k(i) = u_{k,i} w° + n (range and direction); "
        "'position': Tu & Sayed's noisy target position q = w° + eta",
    )
    kappa: float = param(0.01, Real(0), "noise variance sigma^2_k(i) = kappa * |w° - x_{k,i}|^2 (per coordinate for 'position')", row=True)
    sigma_theta: float = param(0.0, Real(0), "std of the angle noise on the direction u (radians); 0 = true direction", row=True)
    eps: float = param(1e-9, Real(0, lo_open=True), "a node closer to w° than this skips its adaptation term (direction undefined)")


@dataclass(frozen=True)
class NeighborsSection(Section):
    """[neighbors]: the geometric neighbourhood G_{k,i}, n_nn nearest within R (model.md E11, E15)."""
    name: ClassVar[str] = "neighbors"
    doc: ClassVar[str] = "Geometric neighbourhood G_{k,i} (model.md E11, E15)."
    rule: str = param("nearest", Choice(RULES), "'nearest': the n_nn nearest others within radius; 'radius': all within radius")
    n_nn: int = param(4, Int(1, MAX_NODES), "n_nn, the cap on other nodes for rule 'nearest'")
    radius: float = param(6.0, Real(0, lo_open=True), "R, communication and sensing radius", row=True)
    backend: str = param("auto", Choice(("auto",) + BACKENDS),
                         "neighbour search: 'dense' pairwise, 'cells' (cell lists), 'kdtree' (scipy cKDTree); 'auto': dense up to 256 nodes, cells above")


@dataclass(frozen=True)
class DiffusionSection(Section):
    """[diffusion]: steps mu, delta and the weights A, C of the diffusion of w and v^g (model.md 1.2, 1.3, E10, E13)."""
    name: ClassVar[str] = "diffusion"
    doc: ClassVar[str] = "Diffusion of w and v^g (model.md 1.2, 1.3, E10, E13, 4)."
    mu: float = param(0.5, Real(0, lo_open=True), "mu, the fixed step size of the target estimate (atc, cta, selective, noncooperative, centralized)", row=True)
    delta: float = param(0.5, Real(0, lo_open=True), "delta, the step size of the centre-of-gravity velocity estimate v^g", row=True)
    share_data: bool = param(True, Bool(), "neighbours exchange raw data for the adapt step (C = A's rule); false: C^w = C^v = I")
    combination: str = param("uniform", Choice(lambda: tuple(COMBINATION_RULES) + (ADAPTIVE_RULE,)),
                             "combination rule for A^w and A^v (and C when data are shared; uniform C for the adaptive rule)")
    nu: float = param(0.1, Real(0, 1, lo_open=True), "nu, the forgetting factor of the adaptive relative-variance rule", row=True)
    trim: float = param(0.2, Real(0, 0.5, hi_open=True), "trimmed-mean combiner (atc-trimmed): drop this fraction of the values at each end")


@dataclass(frozen=True)
class StepSizeSection(Section):
    """[stepsize]: the variable step size mu_{k,i} (alpha, beta, gamma, mu_0, mu_max, mu_min, s; model.md E2-E7) and each step rule's own parameters."""
    name: ClassVar[str] = "stepsize"
    doc: ClassVar[str] = "Step rules: the seed's distance-based variable step size (proposed, vss; model.md E2-E7), Kwong-Johnston's, and each rule's own parameters in [stepsize.RULE]."
    alpha: float = param(1.05, Real(1), "alpha, far-field growth factor: mu <- min(alpha mu, mu_max)", row=True)
    beta: float = param(0.85, Real(0, 1, hi_open=True), "beta, near-field forgetting factor: mu <- clip(beta mu + gamma e^2)", row=True)
    gamma: float = param(0.001, Real(0), "gamma, near-field error gain", row=True)
    mu0: float = param(0.5, Real(0, lo_open=True), "mu_{k,-1}, the initial step size", row=True)
    mu_max: float = param(1.0, Real(0, lo_open=True), "mu_max, upper clip", row=True)
    mu_min: float = param(0.05, Real(0, lo_open=True), "mu_min, lower clip", row=True)
    s: float = param(400.0, Real(0, lo_open=True), "s, far-field threshold on the squared distance", row=True)
    far_test: str = param("estimate", Choice(("estimate", "range")), "'estimate': |w_{k,i-1} - x_{k,i}|^2 > s; 'range': (measured range)^2 > s")
    rules: RuleValues = rule_tables()

    def check(self):
        """Refuse mu_min > mu_max, and mu_0 outside [mu_min, mu_max] (ConfigError)."""
        if self.mu_min > self.mu_max:
            raise ConfigError("stepsize.mu_min", f"must be <= stepsize.mu_max ({self.mu_max:g}), got {self.mu_min:g}")
        if not self.mu_min <= self.mu0 <= self.mu_max:
            raise ConfigError("stepsize.mu0", f"must lie in [stepsize.mu_min, stepsize.mu_max] = [{self.mu_min:g}, {self.mu_max:g}], got {self.mu0:g}")


@dataclass(frozen=True)
class SelectiveSection(Section):
    """[selective]: selective cooperation, the sigma^2-hat estimate with forgetting factor eta (model.md E4, E12)."""
    name: ClassVar[str] = "selective"
    doc: ClassVar[str] = "Selective cooperation (algorithms proposed, selective; model.md E4, E12)."
    eta: float = param(0.9, Real(0, 1, hi_open=True), "eta, forgetting factor of the noise-variance estimate sigma^2-hat", row=True)
    oracle_variance: bool = param(False, Bool(), "rank neighbours by the true kappa |x - w°|^2 instead of the estimate")


@dataclass(frozen=True)
class MotionSection(Section):
    """[motion]: the motion law v = xi1 h(w - x) + xi2 v^g + xi3 delta, x <- x + dt v (model.md 1.4, E14-E16)."""
    name: ClassVar[str] = "motion"
    doc: ClassVar[str] = "Motion law v = xi1 h(w - x) + xi2 v^g + xi3 delta (+ xi_g g/|g|), x <- x + dt v (model.md 1.4, E14-E16)."
    xi1: float = param(0.8, Real(0), "xi1, weight of the pull towards the target estimate", row=True)
    xi2: float = param(0.5, Real(0), "xi2, weight of the centre-of-gravity velocity estimate v^g", row=True)
    xi3: float = param(0.8, Real(0), "xi3, weight of the spacing spring", row=True)
    xi_g: float = param(0.0, Real(0), "Tu & Sayed's alpha: weight of the move toward lower noise g/|g| (0 in the seed)", row=True)
    dt: float = param(0.5, Real(0, lo_open=True), "Delta t, the time step", row=True)
    r: float = param(2.0, Real(0), "r, the desired spacing between neighbours", row=True)
    h: str = param("unit", Choice(PULLS), "pull h(y): 'unit' y/|y| (seed); 'saturated' y if |y| <= s_h else s_h y/|y| (Tu & Sayed)")
    s_h: float = param(1.0, Real(0, lo_open=True), "s_h, saturation radius of h = 'saturated'", row=True)
    normalize_spacing: bool = param(False, Bool(), "divide the spacing sum by the number of geometric neighbours")


@dataclass(frozen=True)
class SimulationSection(Section):
    """[simulation]: the algorithms, runs, T iterations, seed, snapshots and divergence guard."""
    name: ClassVar[str] = "simulation"
    doc: ClassVar[str] = "What to run."
    algorithms: tuple = param(["atc", "proposed"], ListOf(Choice(lambda: names_for("mobile")), min_len=1),
                              "algorithms to compare: " + ", ".join(names_for("mobile")))
    runs: int = param(50, Int(1, MAX_RUNS), "Monte Carlo runs (run j uses child j of SeedSequence(seed))")
    iterations: int = param(400, Int(1, MAX_ITERATIONS), "T, iterations i = 0 .. T-1")
    seed: int = param(2016, Int(0, MAX_SEED), "root seed")
    snapshots: tuple = param([1, 50, 150, 300], ListOf(Int(0, MAX_ITERATIONS)),
                             "iterations at which run 0's positions are stored (sorted; a repeat is stored once)")
    record_every: int = param(0, Int(0, MAX_ITERATIONS),
                              "k: store the first run's positions and velocities at i = 0, k, 2k, ... for `diffswarm animate`; 0: off")
    divergence_factor: float = param(1e8, Real(0), "a run has diverged when its MSD passes this multiple of max(its first value, 1); 0: only when it overflows")

    def check(self):
        """Sort and deduplicate the snapshots; refuse a divergence factor in (0, 1), a repeated
        algorithm and a snapshot at or past T (ConfigError).
        """
        object.__setattr__(self, "snapshots", tuple(sorted(set(self.snapshots))))
        if 0 < self.divergence_factor < 1:
            raise ConfigError("simulation.divergence_factor", f"must be 0 (off) or >= 1, got {self.divergence_factor:g}")
        if len(set(self.algorithms)) != len(self.algorithms):
            raise ConfigError("simulation.algorithms", f"lists an algorithm twice: {list(self.algorithms)}")
        late = [s for s in self.snapshots if s >= self.iterations]
        if late:
            raise ConfigError("simulation.snapshots", f"every entry must be < simulation.iterations ({self.iterations}), got {late[0]}")


SECTIONS = (NetworkSection, InitialSection, TargetSection, TargetsSection, SensingSection, NeighborsSection, DiffusionSection,
            StepSizeSection, OrdersSection, SelectiveSection, MotionSection, MobileFaultsSection, AdversariesSection,
            MobileCommunicationSection, SimulationSection)


@dataclass(frozen=True)
class Config(Scenario):
    """A complete mobile scenario. Build it with defaults, from a dict or TOML, or from a preset."""

    network: NetworkSection = field(default_factory=NetworkSection)
    initial: InitialSection = field(default_factory=InitialSection)
    target: TargetSection = field(default_factory=TargetSection)
    targets: TargetsSection = field(default_factory=TargetsSection)
    sensing: SensingSection = field(default_factory=SensingSection)
    neighbors: NeighborsSection = field(default_factory=NeighborsSection)
    diffusion: DiffusionSection = field(default_factory=DiffusionSection)
    stepsize: StepSizeSection = field(default_factory=StepSizeSection)
    orders: OrdersSection = field(default_factory=OrdersSection)
    selective: SelectiveSection = field(default_factory=SelectiveSection)
    motion: MotionSection = field(default_factory=MotionSection)
    faults: MobileFaultsSection = field(default_factory=MobileFaultsSection)
    adversaries: AdversariesSection = field(default_factory=AdversariesSection)
    communication: MobileCommunicationSection = field(default_factory=MobileCommunicationSection)
    simulation: SimulationSection = field(default_factory=SimulationSection)

    def __post_init__(self):
        tg = self.target
        M = self.network.dim
        if len(tg.position) == 0:
            object.__setattr__(self, "target", dataclasses.replace(tg, position=(120.0,) * M))
        elif len(tg.position) != M:
            raise ConfigError("target.position", f"must have network.dim = {M} coordinates, got {len(tg.position)}")
        if len(tg.velocity) not in (0, M):
            raise ConfigError("target.velocity", f"must be [] or have network.dim = {M} coordinates, got {len(tg.velocity)}")
        for j, p in enumerate(tg.waypoints):
            if len(p) != M:
                raise ConfigError(f"target.waypoints[{j}]", f"must have network.dim = {M} coordinates, got {len(p)}")
        for j, t in enumerate(self.targets.list):
            where = f"targets.list[{j}]"
            if len(t.position) != M:
                raise ConfigError(f"{where}.position", f"must have network.dim = {M} coordinates, got {len(t.position)}")
            if len(t.velocity) not in (0, M):
                raise ConfigError(f"{where}.velocity", f"must be [] or have network.dim = {M} coordinates, got {len(t.velocity)}")
            for q, p in enumerate(t.waypoints):
                if len(p) != M:
                    raise ConfigError(f"{where}.waypoints[{q}]", f"must have network.dim = {M} coordinates, got {len(p)}")
        if len(self.targets.list) > self.network.nodes:
            raise ConfigError("targets.list", f"has {len(self.targets.list)} targets for network.nodes = {self.network.nodes} "
                              "nodes: every target needs a node (node k measures target k mod T)")
        self.faults.check_nodes(self.network.nodes)
        self.adversaries.check_nodes(self.network.nodes, M)
        for name in ("centre", "w"):
            val = getattr(self.initial, name)
            if len(val) not in (0, M):
                raise ConfigError(f"initial.{name}", f"must be [] or have network.dim = {M} coordinates, got {len(val)}")
        check_combinations([ALGORITHMS[a] for a in self.simulation.algorithms], self.diffusion.combination, "diffusion.combination")

    def _follow(self, new):
        if "network" in new and "target" not in new and len(self.target.position) != new["network"].dim:
            new["target"] = dataclasses.replace(self.target, position=())  # a default target follows the dimension
        return new

    @property
    def w_o(self) -> tuple:
        """The target w° as a tuple of M floats."""
        return self.target.position

    @property
    def n_targets(self) -> int:
        """T, the number of targets: len(targets.list), or 1 (the [target] section)."""
        return max(len(self.targets.list), 1)
