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
    networks: tuple = ("mobile", "static")  # where it makes sense


ALGORITHMS: dict[str, Algorithm] = {}


def register(alg: Algorithm) -> Algorithm:
    ALGORITHMS[alg.name] = alg
    return alg


for _a in (
    Algorithm("atc", "ATC (baseline)"),
    Algorithm("proposed", "proposed (VSS + selective)", step_size="distance", selective=True, networks=("mobile",)),
    Algorithm("vss", "variable step only", step_size="distance", networks=("mobile",)),
    Algorithm("selective", "selective cooperation only", selective=True),
    Algorithm("noncooperative", "non-cooperative", cooperative=False),
    Algorithm("cta", "CTA (combine then adapt)", order="cta"),
    Algorithm("centralized", "centralised (fusion centre)", order="centralized"),
):
    register(_a)


def names_for(network: str) -> tuple:
    """The registered algorithms that make sense on a 'mobile' or 'static' network."""
    return tuple(n for n, a in ALGORITHMS.items() if network in a.networks)
