"""The algorithms, by name: each is a composition of the shared stages.

An algorithm = a step-size policy (:mod:`~diffswarm.stages.stepsize`) + a neighbour filter
(:mod:`~diffswarm.stages.neighbors`) + an order of adapt and combine (ATC, CTA or centralised,
:mod:`~diffswarm.stages.diffusion`) + optionally its own combination rule and adapt mode (own or
shared data) and its combiner (A's weights, or a robust median / trimmed mean); what it leaves
as None comes from the scenario. Everything else (sensing, spacing
neighbourhood, motion law) is shared, so a comparison differs only in the named modifications
(model.md E11, E15). Register a new one with :func:`register`:

    register(Algorithm("atc-metropolis", "ATC, Metropolis weights", combination="metropolis"))
"""

from __future__ import annotations

from dataclasses import dataclass

from .errors import ConfigError
from .stages.weights import ADAPTIVE_RULE


@dataclass(frozen=True)
class Algorithm:
    name: str
    label: str
    step_size: str = "fixed"  # key of STEP_SIZE_POLICIES
    selective: bool = False  # combine only with neighbours of lower or equal sigma^2-hat (model.md E12)
    cooperative: bool = True  # False: A = C = I for both w and v^g
    order: str = "atc"  # "atc", "cta" or "centralized"
    combination: str | None = None  # None: the scenario's combination rule
    share_data: bool | None = None  # None: the scenario's choice (C = A's rule, or C = I)
    combiner: str = "weights"  # how the combine step merges w: "weights" (A), "median" or "trimmed_mean"
    networks: tuple = ("mobile",)  # where it runs: "static" too for fixed steps without a per-iteration filter

    def rule(self, scenario_rule: str) -> str:
        """A's rule on this algorithm's rows."""
        return self.combination or scenario_rule

    def combine_mode(self, scenario_rule: str) -> str:
        """What its combine step does: 'adaptive' (A learned from psi), or its combiner."""
        return "adaptive" if self.rule(scenario_rule) == ADAPTIVE_RULE else self.combiner


def any_adaptive(algorithms, scenario_rule: str) -> bool:
    """Does any of these algorithms learn A (and so need the adaptive rule's pair memory)?"""
    return any(a.combine_mode(scenario_rule) == "adaptive" for a in algorithms)


ALGORITHMS: dict[str, Algorithm] = {}
BOTH = ("mobile", "static")


def register(alg: Algorithm) -> Algorithm:
    ALGORITHMS[alg.name] = alg
    return alg


for _a in (
    Algorithm("atc", "ATC (baseline)", networks=BOTH),
    Algorithm("proposed", "proposed (VSS + selective)", step_size="distance", selective=True, networks=("mobile",)),
    Algorithm("vss", "variable step only", step_size="distance", networks=("mobile",)),
    Algorithm("kwong-johnston", "ATC with Kwong-Johnston VSS-LMS", step_size="kwong_johnston"),
    Algorithm("selective", "selective cooperation only", selective=True),
    Algorithm("noncooperative", "non-cooperative", cooperative=False, networks=BOTH),
    Algorithm("cta", "CTA (combine then adapt)", order="cta", networks=BOTH),
    Algorithm("centralized", "centralised (fusion centre)", order="centralized", networks=BOTH),
    Algorithm("atc-adaptive", "ATC, adaptive relative-variance weights", combination=ADAPTIVE_RULE, networks=BOTH),
    Algorithm("atc-median", "ATC, coordinate-wise median combiner", combiner="median", networks=BOTH),
    Algorithm("atc-trimmed", "ATC, trimmed-mean combiner", combiner="trimmed_mean", networks=BOTH),
):
    register(_a)


def check_combinations(algorithms, rule: str, field: str) -> None:
    """Combinations the stages cannot run: the adaptive rule learns from psi of adapt-then-combine,
    so it is not defined for combine-then-adapt (``rule``: the scenario's rule)."""
    for a in algorithms:
        if a.rule(rule) == ADAPTIVE_RULE and a.order == "cta":
            raise ConfigError(field, f"'{ADAPTIVE_RULE}' learns from psi of adapt-then-combine; it is not defined "
                              f"for {a.name!r} (combine then adapt)")


def names_for(network: str) -> tuple:
    """The registered algorithms that make sense on a 'mobile' or 'static' network."""
    return tuple(n for n, a in ALGORITHMS.items() if network in a.networks)
