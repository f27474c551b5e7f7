"""Pursuit in a changing world: what a scenario with a moving target, faults, adversaries or
imperfect links is compared against (its presets: pursuit, pursuit-evasive, faults, attack in
:mod:`diffswarm.scenario.presets`).

A scenario whose target moves is compared with the same scenario and a target that stands still
at its start; one with faults with the same scenario where nothing fails; one with adversaries
with the same scenario where nobody lies; one with noisy, quantised or asynchronous links
([communication]) with the same scenario over perfect, synchronous links. Each comparison runs on the same seed, so every run
sees the same placement and noise (common random numbers) and a difference is the change's own.
"""

from __future__ import annotations

import dataclasses

from .scenario.communication import MobileCommunicationSection
from .scenario.mobile import Config
from .scenario.world import AdversariesSection, MobileFaultsSection

#: the kinds of change, in the order their figures are drawn
KINDS = ("pursuit", "faults", "attack", "links")


def changes(cfg: Config) -> tuple:
    """The kinds of change a scenario has: a moving target, faults, adversaries.

    Parameters
    ----------
    cfg : Config
        The scenario.

    Returns
    -------
    tuple of str
        Its kinds of change, of :data:`KINDS` (empty: the paper's world).
    """
    out = []
    if cfg.target.trajectory != "static":
        out.append("pursuit")
    if cfg.faults.active:
        out.append("faults")
    if cfg.adversaries.active:
        out.append("attack")
    if cfg.communication.active:
        out.append("links")
    return tuple(out)


def baseline(cfg: Config, kind: str) -> Config:
    """The scenario without the change ``kind``: a still target at the start, nothing failing,
    nobody lying, or perfect synchronous links; everything else (seed, runs, algorithms) the same.

    Parameters
    ----------
    cfg : Config
        The scenario.
    kind : {"pursuit", "faults", "attack", "links"}
        The change to remove.

    Returns
    -------
    Config
        The scenario without it.
    """
    if kind == "pursuit":
        return dataclasses.replace(cfg, target=dataclasses.replace(cfg.target, trajectory="static"))
    if kind == "faults":
        return dataclasses.replace(cfg, faults=MobileFaultsSection(failed_motion=cfg.faults.failed_motion))
    if kind == "attack":
        return dataclasses.replace(cfg, adversaries=AdversariesSection())
    if kind == "links":
        return dataclasses.replace(cfg, communication=MobileCommunicationSection())
    raise ValueError(f"unknown kind of change {kind!r}; one of {KINDS}")


def baselines(cfg: Config, simulate, **kw) -> dict:
    """{kind: Dataset of the baseline} for every change the scenario has (``simulate``: the simulator).

    Parameters
    ----------
    cfg : Config
        The scenario.
    simulate : callable
        The simulator, ``simulate(config, **kw)`` (e.g. :func:`diffswarm.simulate`).
    **kw
        Passed to ``simulate``.

    Returns
    -------
    dict
        {kind: baseline Dataset}, one per change of :func:`changes`.
    """
    return {k: simulate(baseline(cfg, k), **kw) for k in changes(cfg)}
