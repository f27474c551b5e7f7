"""A progress bar on stderr (tqdm), or nothing.

On a fresh install numba compiles the kernels during the first iteration (about 10 s; they are
cached on disk afterwards). A plain bar would then show one iteration per 10 s and an ETA of an
hour. So a bar whose first step is still running after :data:`SLOW` seconds while numba compiles
says "compiling kernels, first run only" (once per process), and a bar whose first step was slow,
for whatever reason, starts its clock and its rate after that step.
"""

from __future__ import annotations

import sys
import threading
import time

#: seconds a first step may take before the bar explains itself and restarts its clock after it
SLOW = 1.0
MESSAGE = "diffswarm: compiling kernels, first run only (numba caches them on disk) ..."

_said = threading.Event()  # the message is printed once per process


class _Silent:
    def update(self, n=1):
        pass

    def close(self):
        pass


class _Compiles:
    """Counts numba's compilations (cache misses only: a kernel loaded from the disk cache fires
    no "numba:compile" event) while installed."""

    def __init__(self):
        self.count = 0
        self._listener = None
        try:
            from numba.core import event
        except ImportError:  # no numba, nothing compiles
            return

        outer = self

        class Listener(event.Listener):
            def on_start(self, ev):
                outer.count += 1
                outer.started()

            def on_end(self, ev):
                pass

        self._listener = Listener()
        self._event = event
        event.register("numba:compile", self._listener)

    def started(self):  # replaced by the bar
        pass

    def remove(self):
        if self._listener is not None:
            self._event.unregister("numba:compile", self._listener)
            self._listener = None


class _Bar:
    """A tqdm bar that explains a slow first step (see the module docstring)."""

    def __init__(self, tqdm_bar, clock=time.monotonic):
        self.bar = tqdm_bar
        self._clock = clock
        self._t0 = clock()
        self._first = True
        self._lock = threading.Lock()
        self._compiles = _Compiles()
        self._compiles.started = self._maybe_say
        self._timer = threading.Timer(SLOW, self._maybe_say)
        self._timer.daemon = True
        self._timer.start()

    def _maybe_say(self):
        """Print the message if the first step is slow and numba is compiling (at most once per process)."""
        with self._lock:
            if not self._first or self._compiles.count == 0 or self._clock() - self._t0 < SLOW or _said.is_set():
                return
            _said.set()
        self.bar.write(MESSAGE, file=sys.stderr)

    def _end_first(self):
        with self._lock:
            self._first = False
        self._timer.cancel()
        self._compiles.remove()

    def update(self, n=1):
        if not self._first:
            self.bar.update(n)
            return
        slow = self._clock() - self._t0 >= SLOW
        self._end_first()
        if not slow:
            self.bar.update(n)
            return
        # count the slow step without letting it into the rate: restart the clock after it
        done = self.bar.n + n
        self.bar.reset()
        self.bar.initial = self.bar.n = self.bar.last_print_n = done
        self.bar.refresh()

    def close(self):
        self._end_first()
        self.bar.close()

    @property
    def n(self):
        return self.bar.n


def bar(total: int, desc: str, enabled: bool):
    """A tqdm bar of ``total`` iterations that appears after a second, or a silent stand-in.

    Parameters
    ----------
    total : int
        T, the iterations.
    desc : str
        The bar's label.
    enabled : bool
        False: return a silent stand-in.

    Returns
    -------
    object
        An object with ``update(n)`` and ``close()``.
    """
    if not enabled:
        return _Silent()
    from tqdm.auto import tqdm

    return _Bar(tqdm(total=total, desc=desc, unit="it", delay=SLOW, leave=False))


def tasks_bar(total: int, done: int, desc: str, enabled: bool):
    """A tqdm bar over the tasks of a study (those already done counted from the start), with ETA.

    Parameters
    ----------
    total : int
        All tasks of the study.
    done : int
        Tasks already done.
    desc : str
        The bar's label.
    enabled : bool
        False: return a silent stand-in.

    Returns
    -------
    object
        An object with ``update(n)`` and ``close()``.
    """
    if not enabled:
        return _Silent()
    from tqdm.auto import tqdm

    return _Bar(tqdm(total=total, initial=done, desc=desc, unit="task", leave=False, smoothing=0.1))
