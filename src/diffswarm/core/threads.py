"""How many numba threads a simulation uses, and a governor that gives way to other work.

A setting is a number N (exactly N threads, at most NUMBA_NUM_THREADS) or ``"auto"`` (the default).
It comes from, in order: the ``threads`` argument (``--threads`` on the command line), the
``DIFFSWARM_THREADS`` environment variable, ``"auto"``.

``auto`` uses every core while the machine is otherwise idle and one thread fewer for each other
task that is running, at least one. The count of other running tasks is the kernel's instantaneous
count of runnable tasks (``/proc/loadavg``) minus this process's own running threads; the
governor samples it when a simulation starts and every :data:`CHECK_SECONDS` while it runs, and
takes the smallest of the last :data:`WINDOW` samples, so that one busy instant does not cost a
thread. Why: numba's OpenMP threads wait for each other at the end of every compiled loop, and a
thread that shares its core with another process makes the whole team wait for its time slice
(with one busy process on 2 cores, 2 threads ran the paper workload 2.1x slower than 1). Without
``/proc`` (not Linux) ``auto`` keeps every core.

The numbers never depend on the thread count: each node's row is computed by one thread.
"""

from __future__ import annotations

import numbers
import os
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..errors import ConfigError

ENV = "DIFFSWARM_THREADS"
CHECK_SECONDS = 0.05
WINDOW = 3

_setting: int | str | None = None  # this process's default (set_default); None: the environment, else auto
_local = threading.local()  # the active use() of each thread (numba's thread count is per thread too)


def parse(value, field: str = "threads") -> int | str:
    """A thread setting: an integer >= 1 or 'auto' (strings of digits are accepted).

    Parameters
    ----------
    value : int or str
        The setting to parse.
    field : str, optional
        The name reported in a :class:`ConfigError`.

    Returns
    -------
    int or str
        The thread count, or ``"auto"``.
    """
    if isinstance(value, str):
        v = value.strip().lower()
        if v == "auto":
            return "auto"
        if v.isascii() and v.isdigit() and int(v) >= 1:  # isdigit alone takes '²' and other scripts' digits
            return int(v)
    elif isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_)) and value >= 1:
        return int(value)
    raise ConfigError(field, f"must be an integer >= 1 or 'auto', got {value!r}")


def setting(threads=None) -> int | str:
    """The effective setting: ``threads`` if given, else the active :func:`use`, else
    DIFFSWARM_THREADS, else 'auto'.

    Parameters
    ----------
    threads : int or str, optional
        An explicit setting (overrides everything else).

    Returns
    -------
    int or str
        The thread count, or ``"auto"``.
    """
    if threads is not None:
        return parse(threads)
    active = getattr(_local, "setting", None)
    if active is not None:
        return active
    if _setting is not None:
        return _setting
    env = os.environ.get(ENV)
    if env is not None and env.strip():
        return parse(env, ENV)
    return "auto"


def most() -> int:
    """The most threads numba can use here (NUMBA_NUM_THREADS, at most the usable cores).

    Returns
    -------
    int
        min(NUMBA_NUM_THREADS, usable cores), at least 1.
    """
    import numba

    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    return max(1, min(numba.config.NUMBA_NUM_THREADS, cores))


def set_default(threads) -> None:
    """This process's setting from now on (e.g. 1 in a sweep's worker processes).

    Parameters
    ----------
    threads : int or str
        A thread count or ``"auto"``.
    """
    global _setting
    _setting = parse(threads)


@contextmanager
def use(threads=None):
    """Within the block, simulations in this thread use this setting (None: leave it as it is);
    numba's thread count is restored afterwards.

    Parameters
    ----------
    threads : int or str, optional
        The setting inside the block (None: unchanged).

    Yields
    ------
    None
    """
    import numba

    before, saved = getattr(_local, "setting", None), numba.get_num_threads()
    if threads is not None:
        _local.setting = parse(threads)
    try:
        yield
    finally:
        _local.setting = before
        numba.set_num_threads(saved)


def others_running() -> int | None:
    """Tasks running now on the cores this process may use, besides its own threads (None: unknown).

    /proc/loadavg counts the whole machine: with an affinity to some of the cores (a cgroup
    cpuset, taskset), the count is scaled to the share of the cores this process may use.

    Returns
    -------
    int or None
        The count of other runnable tasks on this process's cores, or None without /proc.
    """
    try:
        runnable = int(Path("/proc/loadavg").read_text().split()[3].split("/")[0])
        own = 0
        for task in os.scandir("/proc/self/task"):
            try:
                stat = Path(task.path, "stat").read_text()
            except OSError:
                continue
            if stat[stat.rindex(")") + 2] == "R":
                own += 1
    except (OSError, ValueError, IndexError):
        return None
    try:
        allowed = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        allowed = None
    return on_our_cores(max(0, runnable - own), allowed, os.cpu_count())


def on_our_cores(others: int, allowed: int | None, online: int | None) -> int:
    """The machine-wide count of other running tasks, scaled to this process's share of the cores
    (all of them, or an unknown share: unscaled).

    Parameters
    ----------
    others : int
        Other runnable tasks on the whole machine.
    allowed : int or None
        Cores this process may use (None: unknown).
    online : int or None
        Cores of the machine (None: unknown).

    Returns
    -------
    int
        others * allowed / online, rounded down (``others`` when unscaled).
    """
    if not allowed or not online or allowed >= online:
        return others
    return int(others * allowed / online)


class Governor:
    """Sets numba's thread count during a simulation (a context: the count before is restored
    on exit): fixed, or (auto) by :func:`others_running`. ``sample`` is the load probe (for
    tests); ``clock`` the time source.

    Parameters
    ----------
    threads : int or str, optional
        The setting (default: :func:`setting`).
    sample : callable, optional
        () -> int or None, the count of other running tasks (default :func:`others_running`).
    clock : callable, optional
        () -> seconds, the time source.
    """

    def __init__(self, threads=None, sample=None, clock=time.monotonic):
        import numba

        self._numba = numba
        self.saved = numba.get_num_threads()
        self.setting = setting(threads)
        self.top = most()
        self.sample, self.clock = sample or (lambda: others_running()), clock
        self.seen: list[int] = []
        self.next_check = 0.0
        if self.setting != "auto":
            numba.set_num_threads(min(self.setting, numba.config.NUMBA_NUM_THREADS))
        else:
            self.tick(force=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._numba.set_num_threads(self.saved)

    def threads_for(self, others: int) -> int:
        """The thread count with ``others`` other running tasks: one fewer per task, at least one.

        Parameters
        ----------
        others : int
            Other running tasks on this process's cores.

        Returns
        -------
        int
            max(1, top - others), at most ``top``.
        """
        return max(1, min(self.top, self.top - others))

    def tick(self, force: bool = False) -> None:
        """Called once per iteration: re-sample the load every CHECK_SECONDS (auto only).

        Parameters
        ----------
        force : bool, optional
            Sample now, whatever the time since the last sample.
        """
        if self.setting != "auto":
            return
        now = self.clock()
        if not force and now < self.next_check:
            return
        self.next_check = now + CHECK_SECONDS
        n = self.sample()
        if n is None:
            self._numba.set_num_threads(self.top)
            return
        self.seen = (self.seen + [n])[-WINDOW:]
        want = self.threads_for(min(self.seen))
        if want != self._numba.get_num_threads():
            self._numba.set_num_threads(want)


__all__ = ["CHECK_SECONDS", "ENV", "Governor", "WINDOW", "most", "others_running", "parse", "set_default", "setting", "use"]
