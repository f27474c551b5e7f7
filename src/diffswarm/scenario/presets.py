"""Named scenarios (model.md 1.6, 2.1)."""

from __future__ import annotations

from .mobile import Config


def paper() -> Config:
    """The seed paper's setup with model.md's resolutions (defaults table 2.1): N = 50, M = 2,
    w° = [120, 120], kappa = 0.01, xi = (0.8, 0.5, 0.8), 4 nearest within R = 6, mu = 0.5, 50 runs x 400."""
    return Config()


def paper_3d() -> Config:
    """The seed's setup in 3-D (model.md E8): cube [0, 10]^3, w° = [120, 120, 120] (our choice)."""
    return Config().replace(**{"network.dim": 3})


def tu_sayed() -> Config:
    """The TU Darmstadt reproduction of Tu & Sayed 2011 (model.md 1.6, [TUD14]): noisy-position
    q-form, C = I, 10 nearest within 11, lambda = alpha = beta = gamma = 0.5, kappa = 0.0005,
    target [100, 100], saturated pull (s_h = 1)."""
    return Config().replace(**{
        "sensing.model": "position", "sensing.kappa": 0.0005,
        "target.position": [100.0, 100.0],
        "neighbors.n_nn": 10, "neighbors.radius": 11.0,
        "diffusion.share_data": False, "diffusion.mu": 0.5,
        "motion.xi1": 0.5, "motion.xi2": 0.5, "motion.xi3": 0.5, "motion.xi_g": 0.5, "motion.h": "saturated",
        "simulation.algorithms": ["atc", "noncooperative"], "simulation.snapshots": [50, 150, 300],
    })


def static():
    """A static network (model.md 3, 5.4): connected random geometric graph of 10 nodes, M = 2,
    Gaussian regressors, sigma_v^2 = 0.1, Metropolis A, C = I, mu = 0.05; all four strategies."""
    from .static import StaticConfig

    return StaticConfig().replace(**{"strategy.mu": [0.05], "simulation.iterations": 1500, "simulation.steady_fraction": 0.5})


def tracking():
    """A static network tracking a random walk of w° (q2 = 1e-5 per iteration): the step size that
    minimises the tracking MSD (about 0.028 for ATC) balances noise against lag."""
    return static().replace(**{"data.q2": 1e-5, "strategy.mu": [0.028], "strategy.names": ["noncooperative", "atc", "cta"],
                               "simulation.iterations": 3000, "simulation.steady_fraction": 0.6, "simulation.runs": 100})


def _world(name):
    def make():
        from .. import pursuit

        return getattr(pursuit, name)()

    make.__doc__ = f"See :func:`diffswarm.pursuit.{name}`."
    return make


pursuit, pursuit_evasive, faults, attack = (_world(n) for n in ("pursuit", "pursuit_evasive", "faults", "attack"))

PRESETS = {"paper": paper, "paper-3d": paper_3d, "tu-sayed": tu_sayed, "static": static, "tracking": tracking,
           "pursuit": pursuit, "pursuit-evasive": pursuit_evasive, "faults": faults, "attack": attack}
