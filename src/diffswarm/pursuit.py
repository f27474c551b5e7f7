"""Pursuit in a changing world: what a scenario with a moving target, faults or adversaries is
compared against, and the presets that show it.

A scenario whose target moves is compared with the same scenario and a target that stands still
at its start; one with faults with the same scenario where nothing fails; one with adversaries
with the same scenario where nobody lies. Each comparison runs on the same seed, so every run
sees the same placement and noise (common random numbers) and a difference is the change's own.
"""

from __future__ import annotations

import dataclasses

from .scenario.mobile import Config
from .scenario.world import AdversariesSection, MobileFaultsSection

#: the kinds of change, in the order their figures are drawn
KINDS = ("pursuit", "faults", "attack")


def changes(cfg: Config) -> tuple:
    """The kinds of change a scenario has: a moving target, faults, adversaries."""
    f = cfg.faults
    out = []
    if cfg.target.trajectory != "static":
        out.append("pursuit")
    if f.nodes or f.p_fail > 0 or f.p_link > 0 or f.p_outlier > 0:
        out.append("faults")
    if cfg.adversaries.active:
        out.append("attack")
    return tuple(out)


def baseline(cfg: Config, kind: str) -> Config:
    """The scenario without the change ``kind``: a still target at the start, nothing failing, or
    nobody lying; everything else (seed, runs, algorithms) the same."""
    if kind == "pursuit":
        return dataclasses.replace(cfg, target=dataclasses.replace(cfg.target, trajectory="static"))
    if kind == "faults":
        return dataclasses.replace(cfg, faults=MobileFaultsSection(failed_motion=cfg.faults.failed_motion))
    if kind == "attack":
        return dataclasses.replace(cfg, adversaries=AdversariesSection())
    raise ValueError(f"unknown kind of change {kind!r}; one of {KINDS}")


def baselines(cfg: Config, simulate, **kw) -> dict:
    """{kind: Dataset of the baseline} for every change the scenario has (``simulate``: the simulator)."""
    return {k: simulate(baseline(cfg, k), **kw) for k in changes(cfg)}


# ----------------------------------------------------------------------------------------------
# presets (registered in diffswarm.scenario.presets)


def _base(**changes) -> Config:
    return Config().replace(**{"simulation.snapshots": [1, 100, 300, 599], "simulation.iterations": 600, **changes})


def pursuit() -> Config:
    """The seed's swarm after a target that circles (radius 40, 0.015 rad per unit time: speed 0.6,
    the swarm's cruising speed is 1.6), 600 iterations; ATC against the proposed algorithm."""
    return _base(**{"target.trajectory": "circle", "target.radius": 40.0, "target.angular_speed": 0.015})


def pursuit_evasive() -> Config:
    """A target that runs from the swarm's centroid at speed 1.0 (turning at most 0.5 rad per unit
    time), starting at [60, 60]."""
    return _base(**{"target.trajectory": "evasive", "target.position": [60.0, 60.0], "target.speed": 1.0,
                    "target.max_turn": 0.5})


def faults() -> Config:
    """The seed's scenario with everything failing at once: nodes 0-9 down during i = 100..249,
    random failures (p_fail 0.002, p_recover 0.02: about 9 % of the nodes down), links down with
    probability 0.1, 5 % of the measurements with 10 x the noise."""
    return _base(**{"faults.nodes": list(range(10)), "faults.fail_at": 100, "faults.recover_at": 250,
                    "faults.p_fail": 0.002, "faults.p_recover": 0.02, "faults.p_link": 0.1,
                    "faults.p_outlier": 0.05, "faults.outlier_scale": 10.0, "simulation.iterations": 400,
                    "simulation.snapshots": [1, 150, 300, 399]})


def attack() -> Config:
    """10 % of the nodes (drawn per run) share a decoy point [0, 120] instead of their estimate;
    uniform ATC, the proposed algorithm (selective cooperation), adaptive relative-variance
    weights, and the median and trimmed-mean combiners."""
    return _base(**{"adversaries.fraction": 0.1, "adversaries.attack": "decoy", "adversaries.decoy": [0.0, 120.0],
                    "simulation.algorithms": ["atc", "proposed", "atc-adaptive", "atc-median", "atc-trimmed"],
                    "simulation.iterations": 400, "simulation.snapshots": [1, 150, 300, 399]})
