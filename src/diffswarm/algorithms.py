"""The algorithms, by name: what each one changes in the shared engine.

An algorithm is a step-size policy (:mod:`diffswarm.network.stepsize`) plus a choice of combining
neighbourhood. Everything else (sensing, spacing neighbourhood, motion law, weights) is shared,
so a comparison differs only in the named modifications (model.md E11, E15).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Algorithm:
    name: str
    step_size: str  # key of STEP_SIZE_POLICIES
    selective: bool  # combine only with neighbours of lower or equal sigma^2-hat (model.md E12)
    cooperative: bool  # False: A = C = I for both w and v^g
    label: str


ALGORITHMS: dict[str, Algorithm] = {
    a.name: a
    for a in (
        Algorithm("atc", "fixed", False, True, "ATC (baseline)"),
        Algorithm("proposed", "distance", True, True, "proposed (VSS + selective)"),
        Algorithm("vss", "distance", False, True, "variable step only"),
        Algorithm("selective", "fixed", True, True, "selective cooperation only"),
        Algorithm("noncooperative", "fixed", False, False, "non-cooperative"),
    )
}
