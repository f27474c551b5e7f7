"""Memory pre-flight: estimate what a request needs, compare it with what the machine has, and
refuse a request that cannot fit before anything is allocated.

The estimates count the arrays that grow with the request (per-row state, neighbour tables, the
recorded curves, snapshots and paths, static graph arrays); Python's and the libraries' own
overhead (a few hundred MB) is left out, so a refusal is never a false alarm by more than that.
"""

from __future__ import annotations

import os

from ..errors import ConfigError

#: a request may use at most this fraction of the memory available when it starts
FRACTION = 0.8


def available_bytes() -> int | None:
    """Memory available to a new allocation (Linux MemAvailable; else free physical pages; None: unknown).

    Returns
    -------
    int or None
        Bytes available, or None when unknown.
    """
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def gib(n: float) -> str:
    """A byte count as text, in GiB from 0.1 GiB up, else in MiB.

    Parameters
    ----------
    n : float
        Bytes.

    Returns
    -------
    str
        E.g. "1.5 GiB" or "12.3 MiB".
    """
    return f"{n / 1024**3:.3g} GiB" if n >= 1024**3 / 10 else f"{n / 1024**2:.3g} MiB"


def check(parts: dict, fields: dict, available: int | None = None, hint: str = "chunk_runs") -> int:
    """Refuse (ConfigError naming the field behind the largest part) when the sum of ``parts``
    ({what: bytes}) passes FRACTION of the available memory; returns the total.

    Parameters
    ----------
    parts : dict
        what -> estimated bytes.
    fields : dict
        what -> the config field path to name in the error.
    available : int, optional
        Bytes available (default: :func:`available_bytes`).
    hint : str, optional
        The further remedy named in the message.

    Returns
    -------
    int
        The total estimated bytes.

    Raises
    ------
    ConfigError
        If the total passes FRACTION of the available memory.
    """
    total = int(sum(parts.values()))
    avail = available_bytes() if available is None else available
    if avail is not None and total > FRACTION * avail:
        biggest = max(parts, key=parts.get)
        detail = ", ".join(f"{k} {gib(v)}" for k, v in sorted(parts.items(), key=lambda kv: -kv[1])[:3])
        raise ConfigError(fields.get(biggest, "simulation"),
                          f"this request needs about {gib(total)} ({detail}) but {gib(avail)} is available; "
                          f"reduce the nodes, runs, iterations, snapshots or frames (or {hint})")
    return total


__all__ = ["FRACTION", "available_bytes", "check", "gib"]
