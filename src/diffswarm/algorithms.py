"""The algorithms, by name: each is a composition of the shared stages.

An algorithm = a step-size policy (:mod:`~diffswarm.stages.stepsize`) + a neighbour filter
(:mod:`~diffswarm.stages.neighbors`) + an order of adapt and combine (ATC, CTA or centralised,
:mod:`~diffswarm.stages.diffusion`) + optionally its own combination rule and adapt mode (own or
shared data); what it leaves as None comes from the scenario. Everything else (sensing, spacing
neighbourhood, motion law) is shared, so a comparison differs only in the named modifications
(model.md E11, E15). Register a new one with :func:`register`:

    register(Algorithm("atc-metropolis", "ATC, Metropolis weights", combination="metropolis"))
"""

from __future__ import annotations

from dataclasses import dataclass

from .errors import ConfigError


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
    networks: tuple = ("mobile",)  # where it runs: "static" too for fixed steps without a per-iteration filter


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
):
    register(_a)


def check_combinations(algorithms, adaptive: bool, field: str) -> None:
    """Combinations the stages cannot run: the adaptive rule learns from ATC's psi (no CTA), and it is
    a scenario-wide choice (an algorithm may pick any other rule, not this one)."""
    from .stages.weights import ADAPTIVE_RULE

    for a in algorithms:
        if a.combination == ADAPTIVE_RULE:
            raise ConfigError(field, f"algorithm {a.name!r}: the adaptive rule is chosen by the scenario, not by an algorithm")
        if adaptive and a.combination is not None:
            raise ConfigError(field, f"algorithm {a.name!r} chooses its own rule {a.combination!r}; "
                              "the adaptive rule cannot be mixed with it")
        if adaptive and a.order == "cta":
            raise ConfigError(field, f"'{ADAPTIVE_RULE}' learns from psi of adapt-then-combine; it is not defined "
                              f"for {a.name!r} (combine then adapt)")


def names_for(network: str) -> tuple:
    """The registered algorithms that make sense on a 'mobile' or 'static' network."""
    return tuple(n for n, a in ALGORITHMS.items() if network in a.networks)
