"""How many numba threads a simulation uses, and a governor that gives way to other work.

A setting is a number N (exactly N threads, at most NUMBA_NUM_THREADS) or ``"auto"`` (the default).
It comes from, in order: the ``threads`` argument (``--threads`` on the command line), the
``DIFFSWARM_THREADS`` environment variable, ``"auto"``.

``auto`` uses every core while the machine is otherwise idle and one thread fewer for each other
task that is running, at least one. The count of other running tasks is the kernel's instantaneous
count of runnable tasks (``/proc/loadavg``) minus this process's own running threads, sampled
when a simulation starts and every :data:`CHECK_SECONDS` while it runs. Why: numba's OpenMP
threads wait for each other at the end of every compiled loop, and a thread that shares its core
with another process makes the whole team wait for its time slice (with one busy process on 2
cores, 2 threads ran the paper workload 2.1x slower than 1). The costs are lopsided, so the
:class:`Governor` gives a thread up after :data:`DROP` samples that show another task and takes
one back only after :data:`HOLD` samples in a row show a free core, then keeps it only if the
iterations it measures are faster (a trial; a run starts on one thread, whose first 50 ms are
the first trial's reference); each lost bet doubles the wait. Without ``/proc``
(not Linux) the load counts as none and the trials decide.

The numbers never depend on the thread count: each node's row is computed by one thread.
"""

from __future__ import annotations

import numbers
import os
import threading
import time
from collections import deque
from contextlib import contextmanager

import numpy as np

from ..errors import ConfigError

ENV = "DIFFSWARM_THREADS"
CHECK_SECONDS = 0.05  #: how often auto samples the load
DROP = 2  #: successive samples with another task on a core that drop its thread
HOLD = 10  #: samples (0.5 s) that must all show a free core before a thread is added
HOLD_MAX = 320  #: the longest hold after lost bets (16 s)
START_HOLD = 2  #: at the start: the samples of the first measured stretch (0 and 50 ms)
TRIAL_ITERATIONS = 3  #: a measured stretch: at least this many iterations (and TRIAL_SECONDS long)
TRIAL_SECONDS = 0.05  #: a measured stretch: at least this long (s; and TRIAL_ITERATIONS iterations)
GAIN = 0.9  #: added threads stay if the median iteration takes at most GAIN x the one before

_ONLINE = os.cpu_count()  # the machine's cores (read once: os.cpu_count reads sysfs each call)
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
    try:  # binary reads, and the caller's own thread is not read (it runs): ~40 % cheaper
        with open("/proc/loadavg", "rb") as f:
            runnable = int(f.read().split()[3].split(b"/")[0])
        me, own = str(threading.get_native_id()), 1
        for task in os.scandir("/proc/self/task"):
            if task.name == me:
                continue
            try:
                with open(task.path + "/stat", "rb") as f:
                    stat = f.read()
            except OSError:
                continue
            if stat[stat.rindex(b")") + 2:][:1] == b"R":
                own += 1
    except (OSError, ValueError, IndexError):
        return None
    try:
        allowed = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        allowed = None
    return on_our_cores(max(0, runnable - own), allowed, _ONLINE)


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
    on exit): fixed, or (auto) by :func:`others_running` and by what more threads are measured to
    buy. ``sample`` is the load probe and ``clock`` the time source (both replaceable, for tests).

    ``auto`` gives way at once and takes cores back slowly: a thread is dropped when
    :data:`DROP` successive samples show another task on its core, and added only when the last
    ``hold`` samples (:data:`HOLD`, 0.5 s, at first) all show a free core. Added threads are on
    trial: after a measured stretch (:data:`TRIAL_ITERATIONS` iterations and
    :data:`TRIAL_SECONDS`) they stay only if the median iteration took at most :data:`GAIN` times
    the median of the stretch before. A lost bet (a failed trial, or load back within the hold)
    doubles ``hold``, up to :data:`HOLD_MAX`. A run starts on one thread; its first stretch is
    the first trial's reference, and :data:`START_HOLD` samples free it.

    Parameters
    ----------
    threads : int or str, optional
        The setting (default: :func:`setting`).
    sample : callable, optional
        () -> int or None, the count of other running tasks (default :func:`others_running`;
        None, unknown, counts as none).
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
        self.seen: deque[int] = deque(maxlen=DROP)
        self.quiet: deque[int] = deque(maxlen=HOLD_MAX)  # the counts the samples since the last switch leave room for
        self.hold = HOLD
        self.count = self.top
        self.stretch: deque[tuple[float, float]] = deque(maxlen=512)  # (end, seconds) of iterations at this count
        self.start = 0.0  # when this count was set
        self.trial: tuple[int, float] | None = None  # (the count before, its median) while on trial
        self.since = 0.0  # when the count last went up
        self.last: float | None = None  # the previous tick
        self.next_check = 0.0
        self.iterations: dict[int, int] = {}  # thread count -> iterations run with it
        self.switches: list[tuple[float, int, str]] = []  # (time, new count, why)
        if self.setting != "auto":
            numba.set_num_threads(min(self.setting, numba.config.NUMBA_NUM_THREADS))
            return
        # one thread first, to measure what more would buy: the samples while it is measured decide
        now = self.clock()
        self.hold = START_HOLD
        self._set(1, now, "start")
        self._look(now)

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
        """Called once per iteration (auto only): time the iteration that ended, sample the load
        every CHECK_SECONDS, and decide the count for the next one.

        Parameters
        ----------
        force : bool, optional
            Sample now, whatever the time since the last sample.
        """
        if self.setting != "auto":
            return
        now = self.clock()
        if self.last is not None:
            self.stretch.append((now, now - self.last))
        self.last = now
        if force or now >= self.next_check:
            self._look(now)
            room = max(self.threads_for(n) for n in self.seen)
            if room < self.count:
                self._give_way(room, now, "load")
        self._decide(now)
        self.iterations[self.count] = self.iterations.get(self.count, 0) + 1

    def _look(self, now: float) -> None:
        self.next_check = now + CHECK_SECONDS
        n = self.sample()
        self.seen.append(0 if n is None else n)
        room = self.threads_for(self.seen[-1])
        # a hold counts samples in a row, since the last switch, that all leave room for more threads
        if room > self.count:
            self.quiet.append(room)
        else:
            self.quiet.clear()

    def _measured(self, now: float) -> bool:
        return len(self.stretch) >= TRIAL_ITERATIONS and now - self.start >= TRIAL_SECONDS

    def _median(self, now: float) -> float:
        # the iterations of the last HOLD samples' span (at least TRIAL_ITERATIONS): the recent speed
        recent = [dt for end, dt in self.stretch if end >= now - HOLD * CHECK_SECONDS]
        if len(recent) < TRIAL_ITERATIONS:
            recent = [dt for _, dt in list(self.stretch)[-TRIAL_ITERATIONS:]]
        return float(np.median(recent))

    def _decide(self, now: float) -> None:
        if self.trial is not None:
            if self._measured(now):
                before, median = self.trial
                if self._median(now) <= GAIN * median:
                    self.trial = None
                    self.switches.append((now, self.count, "kept: faster"))
                else:
                    self._give_way(before, now, "slower")
            return
        if self.count >= self.top or not self._measured(now):
            return
        if len(self.quiet) >= self.hold:
            self.trial = (self.count, self._median(now))
            self.since = now
            self._set(min(list(self.quiet)[-self.hold:]), now, "trial")
        elif self.hold < HOLD:
            self.hold = HOLD  # the start's short hold is spent

    def _give_way(self, count: int, now: float, why: str) -> None:
        lost = self.trial is not None or now - self.since < self.hold * CHECK_SECONDS
        self.hold = min(HOLD_MAX, 2 * self.hold) if lost else HOLD
        self.trial = None
        self._set(count, now, why)

    def _set(self, count: int, now: float, why: str) -> None:
        self.count, self.start = count, now
        self.stretch.clear()
        self.quiet.clear()
        self.switches.append((now, count, why))
        if count != self._numba.get_num_threads():
            self._numba.set_num_threads(count)


__all__ = ["CHECK_SECONDS", "DROP", "ENV", "GAIN", "Governor", "HOLD", "HOLD_MAX", "START_HOLD", "TRIAL_ITERATIONS", "TRIAL_SECONDS", "most", "others_running", "parse", "set_default", "setting", "use"]
