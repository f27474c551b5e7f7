"""What goes wrong during a run, for mobile and static scenarios alike: failures and adversaries
(:mod:`diffswarm.stages.faults`). Every default means "nothing fails, nobody lies"."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from ..errors import ConfigError
from ..stages.faults import ATTACKS, FAILED_MOTION
from .schema import MAX_ITERATIONS, MAX_NODES, Choice, Int, ListOf, Real, Section, param


@dataclass(frozen=True)
class FaultsSection(Section):
    """[faults]: scheduled and random node failures, link drops and sensor outliers."""
    name: ClassVar[str] = "faults"
    doc: ClassVar[str] = "Failures: a failed node neither senses nor communicates (docs/design.md, 'Pursuit in a changing world')."
    nodes: tuple = param([], ListOf(Int(0, MAX_NODES)), "scheduled failures: these node ids fail at fail_at")
    fail_at: int = param(0, Int(0, MAX_ITERATIONS), "iteration at which the scheduled nodes fail")
    recover_at: int = param(-1, Int(-1, MAX_ITERATIONS), "iteration at which they come back (-1: never)")
    p_fail: float = param(0.0, Real(0, 1), "random failures: each live node fails with this probability per iteration (Markov chain)", row=True)
    p_recover: float = param(0.0, Real(0, 1), "... and each failed node recovers with this probability per iteration", row=True)
    p_link: float = param(0.0, Real(0, 1), "each link is down with this probability per iteration (both directions)", row=True)
    p_outlier: float = param(0.0, Real(0, 1), "sensor outliers: a measurement's noise is scaled by outlier_scale with this probability", row=True)
    outlier_scale: float = param(10.0, Real(0, lo_open=True), "the factor on an outlier's noise", row=True)

    def check(self):
        """Refuse recover_at <= fail_at (unless -1) and a node listed twice (ConfigError)."""
        if self.recover_at >= 0 and self.recover_at <= self.fail_at:
            raise ConfigError("faults.recover_at", f"must be -1 or > faults.fail_at ({self.fail_at}), got {self.recover_at}")
        if len(set(self.nodes)) != len(self.nodes):
            raise ConfigError("faults.nodes", f"lists a node twice: {list(self.nodes)}")

    @property
    def active(self) -> bool:
        """Does anything fail (a scheduled node, random failures, links, outliers)?"""
        return bool(self.nodes) or self.p_fail > 0 or self.p_link > 0 or self.p_outlier > 0

    def check_nodes(self, N: int, field: str = "network.nodes"):
        """Refuse scheduled node ids k >= N.

        Parameters
        ----------
        N : int
            The number of nodes.
        field : str, optional
            The field that holds N, for the message.
        """
        _check_ids(self.nodes, N, "faults.nodes", field)


@dataclass(frozen=True)
class MobileFaultsSection(FaultsSection):
    """[faults] of a mobile network: also what a failed node's motion does."""
    failed_motion: str = param("stop", Choice(FAILED_MOTION), "a failed mobile node 'stop's or 'drift's at its last velocity")


@dataclass(frozen=True)
class AdversariesSection(Section):
    """[adversaries]: nodes that share false intermediate estimates (decoy, bias or noise attack)."""
    name: ClassVar[str] = "adversaries"
    doc: ClassVar[str] = "Nodes that share false intermediate estimates while they sense and move honestly."
    nodes: tuple = param([], ListOf(Int(0, MAX_NODES)), "these node ids lie (or give fraction)")
    fraction: float = param(0.0, Real(0, 1, hi_open=True), "this fraction of the nodes lies, drawn per run (0: none)")
    attack: str = param("decoy", Choice(ATTACKS), "'decoy': share a fixed false point; 'bias': estimate + bias; 'noise': estimate + sigma z")
    decoy: tuple = param([], ListOf(Real()), "the decoy point; [] means the origin")
    bias: tuple = param([], ListOf(Real()), "the bias added to the estimate; [] means 30 in every coordinate")
    sigma: float = param(10.0, Real(0), "std of the noise added to the estimate (attack 'noise')")
    start_at: int = param(0, Int(0, MAX_ITERATIONS), "iteration from which they lie")

    def check(self):
        """Refuse both nodes and fraction, and a node listed twice (ConfigError)."""
        if self.nodes and self.fraction > 0:
            raise ConfigError("adversaries.fraction", "give adversaries.nodes or adversaries.fraction, not both")
        if len(set(self.nodes)) != len(self.nodes):
            raise ConfigError("adversaries.nodes", f"lists a node twice: {list(self.nodes)}")

    @property
    def active(self) -> bool:
        """Does any node lie (listed nodes or a fraction > 0)?"""
        return bool(self.nodes) or self.fraction > 0

    def check_nodes(self, N: int, M: int, field: str = "network.nodes", dim_field: str = "network.dim"):
        """Refuse node ids k >= N, no honest node left, and a decoy or bias not of M coordinates.

        Parameters
        ----------
        N : int
            The number of nodes.
        M : int
            The dimension of w.
        field : str, optional
            The field that holds N, for messages.
        dim_field : str, optional
            The field that holds M, for messages.
        """
        _check_ids(self.nodes, N, "adversaries.nodes", field)
        if len(self.nodes) >= N and N > 0:
            raise ConfigError("adversaries.nodes", f"lists every node ({N}): at least one must be honest")
        if self.fraction > 0 and round(self.fraction * N) >= N:
            raise ConfigError("adversaries.fraction", f"{self.fraction:g} of {N} nodes leaves no honest node")
        for name in ("decoy", "bias"):
            v = getattr(self, name)
            if len(v) not in (0, M):
                raise ConfigError(f"adversaries.{name}", f"must be [] or have {dim_field} = {M} coordinates, got {len(v)}")

    def point(self, name: str, M: int) -> tuple:
        """The attack's vector, its default filled in.

        Parameters
        ----------
        name : str
            'decoy' or 'bias'.
        M : int
            The dimension of w.

        Returns
        -------
        tuple of float
            The M coordinates (default: the origin for 'decoy', 30 in every coordinate for 'bias').
        """
        v = getattr(self, name)
        return v if v else ((0.0,) * M if name == "decoy" else (30.0,) * M)


def _check_ids(nodes, N: int, path: str, field: str) -> None:
    bad = [k for k in nodes if k >= N]
    if bad:
        raise ConfigError(path, f"node ids must be < {field} ({N}), got {bad[0]}")
