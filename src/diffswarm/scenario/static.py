"""The static-network scenario (:class:`StaticConfig`, model.md 3, 4): a fixed graph, regression
data, the algorithms to compare and their weights. What static and mobile networks share is spelt
the same (``simulation.algorithms``, ``diffusion.mu``, ``diffusion.combination``,
``diffusion.share_data``, ``diffusion.nu``, ``diffusion.trim``); a file of the old ``[strategy]``
vocabulary is refused with the new name of its field."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar, Self

from ..algorithms import ALGORITHMS, check_combinations, names_for
from ..errors import ConfigError
from ..stages.weights import ADAPTIVE_RULE, COMBINATION_RULES
from .communication import CommunicationSection
from .orders import OrdersSection
from .schema import (
    MAX_ITERATIONS,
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
from .world import AdversariesSection, FaultsSection

DEFAULT_ALGORITHMS = ("noncooperative", "atc", "cta", "centralized")


@dataclass(frozen=True)
class GraphSection(Section):
    """[graph]: the fixed graph of N nodes, a connected random geometric graph or a given adjacency."""
    name: ClassVar[str] = "graph"
    doc: ClassVar[str] = "The fixed graph: a connected random geometric graph from a seed, or your adjacency matrix."
    kind: str = param("geometric", Choice(("geometric", "adjacency")), "'geometric': nodes uniform in the unit square, linked within radius; 'adjacency': given below")
    nodes: int = param(10, Int(1, 10**5), "N (kind 'geometric')")
    radius: float = param(0.5, Real(0, lo_open=True), "link radius in the unit square (kind 'geometric')")
    seed: int = param(1, Int(0, MAX_SEED), "graph seed; redrawn (seed, attempt) until connected")
    adjacency: tuple = param([], ListOf(ListOf(Real())), "inline N x N 0/1 matrix (kind 'adjacency'), symmetric")
    adjacency_file: str = param("", Text(), ".npy or .csv file with the N x N matrix (kind 'adjacency'); relative to the config file")

    def check(self):
        """Refuse an adjacency given with graph.kind other than 'adjacency' (ConfigError)."""
        if self.kind != "adjacency" and (self.adjacency or self.adjacency_file):
            raise ConfigError("graph.kind", f"an adjacency is given but graph.kind is {self.kind!r}; set kind = \"adjacency\" to use it")


@dataclass(frozen=True)
class DataSection(Section):
    """[data]: the regression data d_k(i) = u_{k,i} w° + v_k(i), with M taps, sigma_u^2, sigma_v^2 and w°(i) (model.md 3.0)."""
    name: ClassVar[str] = "data"
    doc: ClassVar[str] = "Regression data d_k(i) = u_{k,i} w° + v_k(i) (model.md 3.0)."
    taps: int = param(2, Int(1, 10**4), "M, the length of w°")
    regressors: str = param("gaussian", Choice(("gaussian", "sphere", "identity")), "'gaussian' (R = sigma_u^2 I), 'sphere' (unit norm, R = I/M) or 'identity' (q-form)")
    sigma_u2: tuple = param([1.0], ListOf(Real(0, lo_open=True), min_len=1), "sigma_{u,k}^2: one value or one per node (gaussian)")
    sigma_v2: tuple = param([0.1], ListOf(Real(0), min_len=1), "sigma_{v,k}^2: one value or one per node")
    w_o: tuple = param([], ListOf(Real()), "w°; [] means all ones / sqrt(M)")
    change_at: int = param(-1, Int(-1, MAX_ITERATIONS), "iteration at which w° jumps to w_o_after (-1: never)")
    w_o_after: tuple = param([], ListOf(Real()), "w° after the jump; [] means -w°")
    q2: float = param(0.0, Real(0), "random walk w°(i) = w°(i-1) + q_i, q_i ~ N(0, q2 I) per iteration (0: w° fixed)", row=True)
    nonzero: int = param(0, Int(0, 10**4), "sparse w° (data.w_o = []): K nonzero taps 1/sqrt(K) at m_j = floor(j M / K), "
                         "j = 0..K-1, the others 0; 0: the dense w° = ones / sqrt(M)")
    clusters: tuple = param([], ListOf(Int(0, 10**5)), "multitask data: the cluster C(k) of every node (labels 0..C-1, "
                            "one per node), each cluster with its own w°_C; []: one task, every node w°")
    w_o_clusters: tuple = param([], ListOf(ListOf(Real())), "w°_C of each cluster C = 0..C-1 (M entries each); [] means "
                                "w°_C = w° + 0.1 C (1, -1, 1, ...) / sqrt(M)")

    def check(self):
        """Refuse a random walk of w° (q2 > 0) together with a jump, a sparse w° with a given w°,
        clusters with a moving w° and per-cluster w° of the wrong shape (ConfigError)."""
        if self.q2 > 0 and self.change_at >= 0:
            raise ConfigError("data.q2", "a random walk of w° and a jump (data.change_at) cannot be combined; choose one")
        if self.nonzero > self.taps:
            raise ConfigError("data.nonzero", f"must be <= data.taps = {self.taps}, got {self.nonzero}")
        if self.nonzero and self.w_o:
            raise ConfigError("data.nonzero", f"sets w° (K = {self.nonzero} nonzero taps), but data.w_o is given too; "
                              "give one of them")
        if self.w_o_clusters and not self.clusters:
            raise ConfigError("data.w_o_clusters", "gives a w° per cluster, but data.clusters is empty (one task)")
        if self.nonzero and self.w_o_clusters:  # every node would then measure its cluster's w°, none the sparse one
            raise ConfigError("data.nonzero", f"sets a sparse w° (K = {self.nonzero}), but data.w_o_clusters gives every "
                              "cluster its own w°; give one of them")
        if not self.clusters:
            return
        if self.change_at >= 0 or self.q2 > 0:
            raise ConfigError("data.clusters", "clusters with their own w° cannot be combined with a moving w° "
                              "(data.change_at or data.q2): give a fixed w° per cluster")
        n = max(self.clusters) + 1
        empty = sorted(set(range(n)) - set(self.clusters))
        if empty:
            raise ConfigError("data.clusters", f"labels must be 0..C-1 with every cluster used; cluster {empty[0]} has no node "
                              f"(got {list(self.clusters)})")
        if self.w_o_clusters:
            if len(self.w_o_clusters) != n:
                raise ConfigError("data.w_o_clusters", f"needs one w° per cluster ({n} clusters in data.clusters), "
                                  f"got {len(self.w_o_clusters)}")
            for c, w in enumerate(self.w_o_clusters):
                if len(w) != self.taps:
                    raise ConfigError("data.w_o_clusters", f"cluster {c}'s w° must have data.taps = {self.taps} entries, got {len(w)}")


@dataclass(frozen=True)
class StaticDiffusionSection(Section):
    """[diffusion]: the step sizes mu_k and the rules of A and C (model.md 3.3, 4)."""
    name: ClassVar[str] = "diffusion"
    doc: ClassVar[str] = "Diffusion of w: steps and weights (model.md 3.3, 4), spelt as on mobile networks."
    mu: tuple = param([0.01], ListOf(Real(0, lo_open=True), min_len=1), "mu_k, the step sizes: one value or one per node")
    combination: str = param("metropolis", Choice(lambda: tuple(COMBINATION_RULES) + (ADAPTIVE_RULE,)), "A's rule")
    share_data: bool = param(False, Bool(), "neighbours exchange raw data for the adapt step (C = data_combination's rule); false: C = I")
    data_combination: str = param("", Choice(lambda: ("",) + tuple(COMBINATION_RULES)),
                                  "C's rule when data are shared; '' means A's rule (uniform for the adaptive rule)")
    nu: float = param(0.1, Real(0, 1, lo_open=True), "nu, the forgetting factor of the adaptive relative-variance rule", row=True)
    trim: float = param(0.2, Real(0, 0.5, hi_open=True), "trimmed-mean combiner (atc-trimmed): drop this fraction of the values at each end")

    @property
    def data_rule(self) -> str | None:
        """C's rule (None: C = I)."""
        if not self.share_data:
            return None
        return self.data_combination or ("uniform" if self.combination == ADAPTIVE_RULE else self.combination)


@dataclass(frozen=True)
class StaticStepSizeSection(Section):
    """[stepsize]: the step rules' own parameters, one table [stepsize.RULE] each."""
    name: ClassVar[str] = "stepsize"
    doc: ClassVar[str] = "Step rules' own parameters, one table [stepsize.RULE] each (e.g. [stepsize.nlms] eps = 1e-6)."
    rules: RuleValues = rule_tables()


@dataclass(frozen=True)
class StaticSimulationSection(Section):
    """[simulation]: the algorithms, runs, T iterations, seed, steady-state window and theory."""
    name: ClassVar[str] = "simulation"
    doc: ClassVar[str] = "What to run."
    algorithms: tuple = param(list(DEFAULT_ALGORITHMS), ListOf(Choice(lambda: names_for("static")), min_len=1),
                              "algorithms to compare: " + ", ".join(names_for("static")))
    runs: int = param(50, Int(1, MAX_RUNS), "Monte Carlo runs (run j uses child j of SeedSequence(seed))")
    iterations: int = param(2000, Int(1, MAX_ITERATIONS), "iterations i = 0 .. T-1")
    seed: int = param(1, Int(0, MAX_SEED), "root seed of the data")
    steady_fraction: float = param(0.25, Real(0, 1, lo_open=True), "the simulated steady state averages the last fraction of the iterations")
    theory: bool = param(True, Bool(), "compute the theory curves where they apply")
    divergence_factor: float = param(1e8, Real(0), "a run has diverged when its MSD passes this multiple of max(its first value, 1); 0: only when it overflows")

    def check(self):
        """Refuse a divergence factor in (0, 1) and a repeated algorithm (ConfigError)."""
        if 0 < self.divergence_factor < 1:
            raise ConfigError("simulation.divergence_factor", f"must be 0 (off) or >= 1, got {self.divergence_factor:g}")
        if len(set(self.algorithms)) != len(self.algorithms):
            raise ConfigError("simulation.algorithms", f"lists an algorithm twice: {list(self.algorithms)}")


#: the fields of the [strategy] section before static and mobile networks shared one vocabulary
RENAMED = {"strategy.names": "simulation.algorithms", "strategy.mu": "diffusion.mu", "strategy.combination": "diffusion.combination",
           "strategy.data_sharing": "diffusion.share_data (true or false) and diffusion.data_combination (C's rule)",
           "strategy.nu": "diffusion.nu", "strategy.trim": "diffusion.trim"}


def _renamed(path: str) -> ConfigError:
    """The error for a field of the old vocabulary, naming its new one."""
    if path in RENAMED:
        return ConfigError(path, f"`{path}` is now `{RENAMED[path]}` (static and mobile networks share one vocabulary)")
    return ConfigError("strategy", "the [strategy] section is gone: its fields are now simulation.algorithms and the "
                       "[diffusion] section (" + ", ".join(f"{k} -> {v}" for k, v in RENAMED.items()) + ")")


@dataclass(frozen=True)
class StaticConfig(Scenario):
    """A static-network scenario (``diffswarm static``)."""

    command: ClassVar[str] = "static"
    kind: ClassVar[str] = "static"

    graph: GraphSection = field(default_factory=GraphSection)
    data: DataSection = field(default_factory=DataSection)
    diffusion: StaticDiffusionSection = field(default_factory=StaticDiffusionSection)
    stepsize: StaticStepSizeSection = field(default_factory=StaticStepSizeSection)
    orders: OrdersSection = field(default_factory=OrdersSection)
    faults: FaultsSection = field(default_factory=FaultsSection)
    adversaries: AdversariesSection = field(default_factory=AdversariesSection)
    communication: CommunicationSection = field(default_factory=CommunicationSection)
    simulation: StaticSimulationSection = field(default_factory=StaticSimulationSection)

    @classmethod
    def from_dict(cls, data: dict) -> Self:
        """Validate a nested dict as :meth:`Scenario.from_dict`, refusing the old [strategy] section.

        Parameters
        ----------
        data : dict
            {section: {key: value}}.

        Returns
        -------
        StaticConfig
            The validated scenario.
        """
        if isinstance(data, dict) and isinstance(data.get("strategy"), dict):  # a file of the old vocabulary
            raise _renamed(f"strategy.{next(iter(data['strategy']))}" if data["strategy"] else "strategy")
        return super().from_dict(data)

    def replace(self, **changes) -> Self:
        """A copy with some fields changed, as :meth:`Scenario.replace`; old [strategy] paths are refused.

        Parameters
        ----------
        **changes
            "section.field" -> new value.

        Returns
        -------
        StaticConfig
            The new, validated scenario.
        """
        for key in changes:
            if key == "strategy" or key.startswith("strategy."):
                raise _renamed(key if key in RENAMED else "strategy")
        return super().replace(**changes)

    def __post_init__(self):
        check_combinations([ALGORITHMS[n] for n in self.simulation.algorithms], self.diffusion.combination, "diffusion.combination")
        com = self.communication
        if com.active and any(ALGORITHMS[n].order == "incremental" for n in self.simulation.algorithms):
            key, value = next((k, getattr(com, k)) for k, off in com.OFF.items() if getattr(com, k) != off)
            raise ConfigError(f"communication.{key}", f"= {value!r}: incremental LMS hands its estimate along a cycle that "
                              "the communication stage does not model; run it with perfect links")
        T = self.simulation.iterations
        if self.data.change_at >= T:
            raise ConfigError("data.change_at", f"must be < simulation.iterations ({T}), got {self.data.change_at}")
        start = int(T * (1 - self.simulation.steady_fraction))  # the steady window is iterations start .. T-1
        if self.data.change_at > start:
            raise ConfigError("data.change_at", f"{self.data.change_at} falls inside the steady-state window (iterations "
                              f"{start}..{T - 1}, the last {self.simulation.steady_fraction:g} of them), which would average "
                              f"across the jump of w°: move the jump to i <= {start} or lower simulation.steady_fraction")
