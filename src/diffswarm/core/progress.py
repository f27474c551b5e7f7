"""A progress bar on stderr (tqdm), or nothing.

On a fresh install numba compiles the kernels during the first iteration (about 10 s; they are
cached on disk afterwards). A plain bar would then show one iteration per 10 s and an ETA of an
hour. So a bar whose first step is still running after :data:`SLOW` seconds while numba compiles
says "compiling kernels, first run only" (once per process), and a bar whose first step was slow,
for whatever reason, starts its clock and its rate after that step (its count never goes back).

A bar is drawn only where it can be redrawn in place: on a terminal, or as a notebook widget.
Where stderr is a file or a pipe (a log, a batch job) there is no bar and no carriage return:
the compiling message is one line, and a bar that lasted :data:`SLOW` seconds or more (a study's
always) ends with one line saying how far it got and how long it took.

Within :func:`one_bar`, the bars a command opens one after the other (a scenario and then its
baselines, a static network and then its tracking sweep) are one bar whose total grows: its
count goes up from 0 once and never restarts.
"""

from __future__ import annotations

import sys
import threading
import time
from contextlib import contextmanager

#: seconds a first step may take before the bar explains itself and restarts its clock after it
SLOW = 1.0
#: seconds between redraws of a bar (tqdm's mininterval)
REFRESH = 0.1
MESSAGE = "diffswarm: compiling kernels, first run only (numba caches them on disk) ..."

_said = threading.Event()  # the message is printed once per process
_group = None  # the bar of the command running inside one_bar, if any


class _Silent:
    n = 0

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


class _FirstStep:
    """What a drawn bar and a log's lines share: the slow first step is explained (if numba
    compiles) and kept out of the clock."""

    def __init__(self, clock):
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
        self._say(MESSAGE)

    def _end_first(self):
        with self._lock:
            self._first = False
        self._timer.cancel()
        self._compiles.remove()

    def update(self, n=1):
        if not self._first:
            self._advance(n)
            return
        slow = self._clock() - self._t0 >= SLOW
        self._end_first()
        if slow:
            self._restart_after(n)
        else:
            self._advance(n)


class _Bar(_FirstStep):
    """A tqdm bar that explains a slow first step (see the module docstring)."""

    def __init__(self, tqdm_bar, clock=time.monotonic):
        self.bar = tqdm_bar
        super().__init__(clock)

    def _say(self, text):
        self.bar.write(text, file=sys.stderr)

    def _advance(self, n):
        self.bar.update(n)

    def _restart_after(self, n):
        # count the slow step without letting it into the rate: the clock restarts after it. Not
        # tqdm's reset(), which draws the bar at 0 first (a resumed study's count would drop).
        b = self.bar
        done = b.n + n
        b.n = b.initial = b.last_print_n = done
        b.start_t = b.last_print_t = b._time() if hasattr(b, "_time") else time.time()
        for name in ("_ema_dn", "_ema_dt", "_ema_miniters"):
            if hasattr(b, name):
                setattr(b, name, type(getattr(b, name))(b.smoothing))
        b.refresh()

    def grow(self, total):
        """Add ``total`` steps to the bar (another part of the same command)."""
        self.bar.total = (self.bar.total or 0) + total
        self.bar.refresh()

    def close(self):
        self._end_first()
        self.bar.close()

    @property
    def n(self):
        return self.bar.n


class _Lines(_FirstStep):
    """No bar (stderr is a file or a pipe): whole lines only, see the module docstring."""

    def __init__(self, total, desc, unit, always, stream, initial=0, clock=time.monotonic):
        self.total, self.desc, self.unit, self.always, self.stream = total, desc, unit, always, stream
        self.n = initial
        super().__init__(clock)

    def _say(self, text):
        print(text, file=self.stream, flush=True)

    def _advance(self, n):
        self.n += n

    _restart_after = _advance

    def grow(self, total):
        """Add ``total`` steps (another part of the same command)."""
        self.total += total

    def close(self):
        self._end_first()
        seconds = self._clock() - self._t0
        if self.always or seconds >= SLOW:
            units = self.unit if self.total == 1 else self.unit + "s"
            self._say(f"{self.desc}: {self.n} of {self.total} {units} in {seconds:.1f} s")
        self.always = False  # said once


def _draws(tqdm_class, stream) -> bool:
    """Whether a bar can be redrawn in place: a notebook widget, or a terminal."""
    if tqdm_class.__module__.startswith("tqdm.notebook"):
        return True
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or closed
        return False


def _make(total, desc, enabled, unit, always, **kw):
    if not enabled:
        return _Silent()
    from tqdm.auto import tqdm

    stream = sys.stderr
    if not _draws(tqdm, stream):
        return _Lines(total, desc, {"it": "step"}.get(unit, unit), always, stream, kw.get("initial", 0))
    return _Bar(tqdm(total=total, desc=desc, unit=unit, leave=False, file=stream, mininterval=REFRESH, **kw))


class _Part:
    """One part of the bar of :func:`one_bar`: counts into it, and leaves it open when closed."""

    def __init__(self, whole):
        self.whole = whole

    def update(self, n=1):
        self.whole.update(n)

    def close(self):
        pass

    @property
    def n(self):
        return self.whole.n


class _Group:
    def __init__(self, desc, enabled):
        self.desc, self.enabled, self.whole = desc, enabled, None

    def part(self, total, enabled):
        if not (enabled and self.enabled):
            return _Silent()
        if self.whole is None:
            self.whole = _make(total, self.desc, True, "it", False, delay=SLOW)
            return _Part(self.whole)
        self.whole.grow(total)
        return _Part(self.whole)

    def close(self):
        if self.whole is not None:
            self.whole.close()


@contextmanager
def one_bar(desc: str, enabled: bool):
    """Within this context, every :func:`bar` is a part of one bar labelled ``desc``, whose
    total grows as the parts open (a command that runs a scenario and then its baselines shows
    one count that never restarts).

    Parameters
    ----------
    desc : str
        The bar's label.
    enabled : bool
        False: no bar at all inside the context.

    Returns
    -------
    contextmanager
        A context manager; the bar closes when it exits (nested uses join the outer bar).
    """
    global _group
    if _group is not None:  # nested: the outer bar stands
        yield
        return
    _group = _Group(desc, enabled)
    try:
        yield
    finally:
        group, _group = _group, None
        group.close()


def bar(total: int, desc: str, enabled: bool):
    """A tqdm bar of ``total`` iterations that appears after a second, or a silent stand-in
    (also where stderr is not a terminal; see the module docstring). Inside :func:`one_bar`,
    a part of that bar.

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
    if _group is not None:
        return _group.part(total, enabled)
    return _make(total, desc, enabled, "it", False, delay=SLOW)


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
    return _make(total, desc, enabled, "task", True, initial=done, smoothing=0.1)
