"""Named scenarios (model.md 1.6, 2.1)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from .mobile import Config

if TYPE_CHECKING:
    from .static import StaticConfig


def paper() -> Config:
    """The seed paper's setup with model.md's resolutions (defaults table 2.1): N = 50, M = 2,
    w° = [120, 120], kappa = 0.01, xi = (0.8, 0.5, 0.8), 4 nearest within R = 6, mu = 0.5, 50 runs x 400.

    Returns
    -------
    Config
        The scenario.
    """
    return Config()


def paper_3d() -> Config:
    """The seed's setup in 3-D (model.md E8): cube [0, 10]^3, w° = [120, 120, 120] (our choice).

    Returns
    -------
    Config
        The scenario.
    """
    return Config().replace(**{"network.dim": 3})


def tu_sayed() -> Config:
    """The TU Darmstadt reproduction of Tu & Sayed 2011 (model.md 1.6, [TUD14]): noisy-position
    q-form, C = I, 10 nearest within 11, lambda = alpha = beta = gamma = 0.5, kappa = 0.0005,
    target [100, 100], saturated pull (s_h = 1).

    Returns
    -------
    Config
        The scenario.
    """
    return Config().replace(**{
        "sensing.model": "position", "sensing.kappa": 0.0005,
        "target.position": [100.0, 100.0],
        "neighbors.n_nn": 10, "neighbors.radius": 11.0,
        "diffusion.share_data": False, "diffusion.mu": 0.5,
        "motion.xi1": 0.5, "motion.xi2": 0.5, "motion.xi3": 0.5, "motion.xi_g": 0.5, "motion.h": "saturated",
        "simulation.algorithms": ["atc", "noncooperative"], "simulation.snapshots": [50, 150, 300],
    })


def static() -> StaticConfig:
    """A static network (model.md 3, 5.4): connected random geometric graph of 10 nodes, M = 2,
    Gaussian regressors, sigma_v^2 = 0.1, Metropolis A, C = I, mu = 0.05; all four strategies.

    Returns
    -------
    StaticConfig
        The scenario.
    """
    from .static import StaticConfig

    return StaticConfig().replace(**{"diffusion.mu": [0.05], "simulation.iterations": 1500, "simulation.steady_fraction": 0.5})


def tracking() -> StaticConfig:
    """A static network tracking a random walk of w° (q2 = 1e-5 per iteration): the step size that
    minimises the tracking MSD (about 0.028 for ATC) balances noise against lag.

    Returns
    -------
    StaticConfig
        The scenario.
    """
    return static().replace(**{"data.q2": 1e-5, "diffusion.mu": [0.028], "simulation.algorithms": ["noncooperative", "atc", "cta"],
                               "simulation.iterations": 3000, "simulation.steady_fraction": 0.6, "simulation.runs": 100})


def _base(**changes) -> Config:
    return Config().replace(**{"simulation.snapshots": [1, 100, 300, 599], "simulation.iterations": 600, **changes})


def pursuit() -> Config:
    """The seed's swarm after a target that circles (radius 40, 0.015 rad per unit time: speed 0.6,
    the swarm's cruising speed is 1.6), 600 iterations; ATC against the proposed algorithm.

    Returns
    -------
    Config
        The scenario.
    """
    return _base(**{"target.trajectory": "circle", "target.radius": 40.0, "target.angular_speed": 0.015})


def pursuit_evasive() -> Config:
    """A target that runs from the swarm's centroid at speed 1.0 (turning at most 0.5 rad per unit
    time), starting at [60, 60].

    Returns
    -------
    Config
        The scenario.
    """
    return _base(**{"target.trajectory": "evasive", "target.position": [60.0, 60.0], "target.speed": 1.0,
                    "target.max_turn": 0.5})


def faults() -> Config:
    """The seed's scenario with everything failing at once: nodes 0-9 down during i = 100..249,
    random failures (p_fail 0.002, p_recover 0.02: about 9 % of the nodes down), links down with
    probability 0.1, 5 % of the measurements with 10 x the noise.

    Returns
    -------
    Config
        The scenario.
    """
    return _base(**{"faults.nodes": list(range(10)), "faults.fail_at": 100, "faults.recover_at": 250,
                    "faults.p_fail": 0.002, "faults.p_recover": 0.02, "faults.p_link": 0.1,
                    "faults.p_outlier": 0.05, "faults.outlier_scale": 10.0, "simulation.iterations": 400,
                    "simulation.snapshots": [1, 150, 300, 399]})


def attack() -> Config:
    """10 % of the nodes (drawn per run) share a decoy point [0, 120] instead of their estimate;
    uniform ATC, the proposed algorithm (selective cooperation), adaptive relative-variance
    weights, and the median and trimmed-mean combiners.

    Returns
    -------
    Config
        The scenario.
    """
    return _base(**{"adversaries.fraction": 0.1, "adversaries.attack": "decoy", "adversaries.decoy": [0.0, 120.0],
                    "simulation.algorithms": ["atc", "proposed", "atc-adaptive", "atc-median", "atc-trimmed"],
                    "simulation.iterations": 400, "simulation.snapshots": [1, 150, 300, 399]})


def split() -> Config:
    """A swarm that splits between two well-separated targets, [40, 140] and [140, 40] (141 apart,
    either side of the diagonal the swarm starts on): node k measures target k mod 2; adaptive
    clustering (Zhao & Sayed 2015) against ATC, 400 iterations. The spacing law is normalised, with
    R = 3.5 and xi3 = 0.5: with the seed's spring (R = 6, xi3 = 0.8, a sum over the neighbours) a
    node caught among the other task's nodes is held there, since the spring pulls with up to
    xi3 (R - r) = 3.2 per neighbour against the unit pull xi1 = 0.8 towards the node's own estimate;
    here its largest pull, xi3 (R - r) = 0.75, is below xi1, and its largest push, xi3 r = 1, above.

    Returns
    -------
    Config
        The scenario.
    """
    return _base(**{"targets.list": [{"position": [40.0, 140.0]}, {"position": [140.0, 40.0]}],
                    "motion.normalize_spacing": True, "motion.xi3": 0.5, "neighbors.radius": 3.5,
                    "simulation.algorithms": ["atc", "clustering"],
                    "simulation.iterations": 400, "simulation.snapshots": [0, 60, 150, 399]})


PRESETS = {"paper": paper, "paper-3d": paper_3d, "tu-sayed": tu_sayed, "static": static, "tracking": tracking,
           "pursuit": pursuit, "pursuit-evasive": pursuit_evasive, "faults": faults, "attack": attack, "split": split}
