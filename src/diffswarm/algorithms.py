"""The algorithms, by name: each is a composition of the shared stages.

An algorithm = a step rule (:mod:`~diffswarm.stages.stepsize`) + a neighbour filter
(:mod:`~diffswarm.stages.neighbors`) + an update order (:mod:`~diffswarm.stages.orders`: ATC, CTA,
consensus, centralised, or a registered one) + optionally its own combination rule and adapt mode
(own or shared data) and its combiner (A's weights, or a robust median / trimmed mean); what it
leaves as None comes from the scenario. Everything else (sensing, spacing neighbourhood, motion
law) is shared, so a comparison differs only in the named modifications (model.md E11, E15).
Register a new one with :func:`register`:

    register(Algorithm("atc-metropolis", "ATC, Metropolis weights", combination="metropolis"))

Whether the LMS theory (model.md 3, :mod:`diffswarm.theory`) describes an algorithm follows from
what it declares (:meth:`Algorithm.theory_gap`): its order has an error recursion, its step rule is
the fixed LMS step, its weights are fixed (not learned, not robust) and its neighbourhoods are not
filtered per iteration.
"""

from __future__ import annotations

from dataclasses import dataclass

from .errors import ConfigError
from .stages import (  # noqa: F401  (they register the field's orders)
    clustering,
    economical,  # noqa: F401  (the communication-saving orders)
    incremental,
    multitask,
    rls,
    sparse,
)
from .stages.orders import ORDERS
from .stages.stepsize import STEP_SIZE_POLICIES
from .stages.weights import ADAPTIVE_RULE


@dataclass(frozen=True)
class Algorithm:
    """One algorithm: what it changes against the scenario's shared stages.

    Parameters
    ----------
    name, label : str
        Its name (the config's) and a label for figures.
    step_size : str
        A registered step rule.
    selective : bool
        Combine only with neighbours of lower or equal sigma^2-hat (model.md E12).
    cooperative : bool
        False: A = C = I for both w and v^g.
    order : str
        A registered update order.
    combination : str or None
        Its combination rule; None: the scenario's.
    share_data : bool or None
        Mobile networks: share raw data (C = A's rule) or not (C = I); None: the scenario's.
    combiner : str
        How the combine step merges w: "weights" (A), "median" or "trimmed_mean".
    networks : tuple
        The kinds it runs on: "mobile", "static".
    """

    name: str
    label: str
    step_size: str = "fixed"
    selective: bool = False
    cooperative: bool = True
    order: str = "atc"
    combination: str | None = None
    share_data: bool | None = None
    combiner: str = "weights"
    networks: tuple = ("mobile",)

    def rule(self, scenario_rule: str) -> str:
        """A's rule on this algorithm's rows.

        Parameters
        ----------
        scenario_rule : str
            The scenario's combination rule (``diffusion.combination``).

        Returns
        -------
        str
            Its own ``combination``, else ``scenario_rule``.
        """
        return self.combination or scenario_rule

    def combine_mode(self, scenario_rule: str) -> str:
        """What its combine step does: 'adaptive' (A learned from psi), or its combiner.

        Parameters
        ----------
        scenario_rule : str
            The scenario's combination rule (``diffusion.combination``).

        Returns
        -------
        str
            'adaptive', 'weights', 'median' or 'trimmed_mean'.
        """
        return "adaptive" if self.rule(scenario_rule) == ADAPTIVE_RULE else self.combiner

    @property
    def fusion_centre(self) -> bool:
        """Does it send data to a fusion centre (its order's declaration)?"""
        return ORDERS[self.order].fusion_centre

    def theory_gap(self, scenario_rule: str) -> str | None:
        """Why the LMS theory does not describe this algorithm, or None when it does.

        The theory needs an order that declares its error recursion, the fixed step, fixed
        combination weights (a non-cooperative or fusion-centre algorithm has them whatever the
        scenario's rule) and neighbourhoods that do not change per iteration.

        Parameters
        ----------
        scenario_rule : str
            The scenario's combination rule (``diffusion.combination``).

        Returns
        -------
        str or None
            The reason, or None.
        """
        o = ORDERS[self.order]
        if o.recursion is None and o.theory is None:
            return f"its update order {self.order!r} declares no error recursion or theory"
        if not STEP_SIZE_POLICIES[self.step_size].lms_theory:
            return f"its step rule {self.step_size!r} is not the fixed LMS step"
        if self.selective:
            return "its selective neighbourhoods change every iteration"
        if self.cooperative and not o.fusion_centre and self.combine_mode(scenario_rule) != "weights":
            return f"its combine step ({self.combine_mode(scenario_rule)}) has no fixed weights"
        return None


def any_adaptive(algorithms, scenario_rule: str) -> bool:
    """Does any of these algorithms learn A (and so need the adaptive rule's pair memory)?

    Parameters
    ----------
    algorithms : iterable of Algorithm
        The algorithms of a batch.
    scenario_rule : str
        The scenario's combination rule (``diffusion.combination``).

    Returns
    -------
    bool
        True when one of them combines with the adaptive rule.
    """
    return any(a.combine_mode(scenario_rule) == "adaptive" for a in algorithms)


#: the selectable algorithms, name -> :class:`Algorithm` (filled by :func:`register`)
ALGORITHMS: dict[str, Algorithm] = {}
BOTH = ("mobile", "static")


def register(alg: Algorithm) -> Algorithm:
    """Make ``alg`` selectable by name (its step rule and order must be registered).

    Parameters
    ----------
    alg : Algorithm
        The algorithm (replaces one of the same name).

    Returns
    -------
    Algorithm
        ``alg``.

    Raises
    ------
    ValueError
        If its order or step rule is not registered.
    """
    if alg.order not in ORDERS:
        raise ValueError(f"algorithm {alg.name!r}: order {alg.order!r} is not registered (registered: {', '.join(ORDERS)})")
    kinds = ORDERS[alg.order].kinds
    if kinds is not None and set(alg.networks) - set(kinds):
        raise ValueError(f"algorithm {alg.name!r}: order {alg.order!r} is defined on {', '.join(kinds)} networks only, "
                         f"not on {', '.join(sorted(set(alg.networks) - set(kinds)))}")
    if alg.step_size not in STEP_SIZE_POLICIES:
        raise ValueError(f"algorithm {alg.name!r}: step rule {alg.step_size!r} is not registered "
                         f"(registered: {', '.join(STEP_SIZE_POLICIES)})")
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
    Algorithm("consensus", "consensus LMS (Tu & Sayed 2012)", order="consensus", networks=BOTH),
    Algorithm("atc-nlms", "ATC diffusion NLMS", step_size="nlms", networks=BOTH),
    Algorithm("atc-za", "zero-attracting ATC (Liu, Li & Zhang 2012)", order="za", networks=("static",)),
    Algorithm("atc-rza", "reweighted zero-attracting ATC (Di Lorenzo & Sayed 2013)", order="rza", networks=("static",)),
    Algorithm("multitask", "multitask diffusion (Chen, Richard & Sayed 2014)", order="multitask", networks=("static",)),
    Algorithm("incremental", "incremental LMS (Lopes & Sayed 2007)", order="incremental", networks=("static",)),
    Algorithm("atc-rls", "diffusion RLS (Cattivelli, Lopes & Sayed 2008)", order="rls", networks=BOTH),
    Algorithm("clustering", "ATC with adaptive clustering (Zhao & Sayed 2015)", order="clustering", networks=("mobile", "static")),
    # communication-saving diffusion (issue 20, stages/economical.py)
    Algorithm("partial", "partial diffusion (Arablouei et al. 2014)", order="partial", networks=BOTH),
    Algorithm("compressed", "compressed diffusion (Harrane et al. 2016)", order="compressed", networks=BOTH),
    Algorithm("doubly-compressed", "doubly compressed diffusion (Harrane et al. 2016)", order="doubly_compressed", networks=BOTH),
    Algorithm("reduced", "reduced-communication diffusion (Arablouei et al. 2015)", order="reduced", networks=BOTH),
    Algorithm("censored", "event-triggered (censored) ATC", order="censored", networks=BOTH),
    Algorithm("single-neighbour", "single-neighbour diffusion (Zhao & Sayed 2012)", order="single", networks=BOTH),
):
    register(_a)


def check_combinations(algorithms, rule: str, field: str) -> None:
    """Combinations the stages cannot run: the adaptive rule learns from the psi of an order whose
    combine step acts on psi (ATC), so it is not defined for the others (``rule``: the scenario's rule).

    Parameters
    ----------
    algorithms : iterable of Algorithm
        The algorithms to run.
    rule : str
        The scenario's combination rule.
    field : str
        The config path named in the error.

    Raises
    ------
    ConfigError
        If an algorithm would use the adaptive rule with an order that combines something else than
        psi (a fusion centre has no combine step, so the rule never reaches it).
    """
    for a in algorithms:
        o = ORDERS[a.order]
        if a.rule(rule) == ADAPTIVE_RULE and not o.combines_psi and not o.fusion_centre:
            raise ConfigError(field, f"'{ADAPTIVE_RULE}' learns from psi of adapt-then-combine; it is not defined "
                              f"for {a.name!r} (order {a.order!r})")


def names_for(network: str) -> tuple:
    """The registered algorithms that make sense on a 'mobile' or 'static' network.

    Parameters
    ----------
    network : str
        'mobile' or 'static'.

    Returns
    -------
    tuple of str
        The algorithm names, in registration order.
    """
    return tuple(n for n, a in ALGORITHMS.items() if network in a.networks)
