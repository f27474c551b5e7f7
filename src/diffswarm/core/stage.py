"""A stage: a function of the state names it reads, with its parameters bound, and what it
declares about itself (its writes), read when a composition is built (:mod:`diffswarm.engine`)."""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class Stage:
    """A function of the state names it reads; its parameters are bound already.

    Parameters
    ----------
    name : str
        Its label (what :func:`insert` and the errors call it).
    fn : callable
        ``fn(**reads) -> {name: value}``.
    reads : tuple
        The state names it reads (its unbound arguments).
    keeps : str, optional
        The state name of its own memory (its argument and output ``memory``).
    writes : tuple or None
        The names it returns; None: not declared (not checked).
    """

    name: str
    fn: Callable
    reads: tuple
    keeps: str | None = None
    writes: tuple | None = None

    def __call__(self, ns: dict) -> dict:
        if self.keeps is None:
            return self.fn(**{k: ns[k] for k in self.reads})
        out = self.fn(**{k: ns[self.keeps if k == "memory" else k] for k in self.reads})
        if "memory" in out:
            out[self.keeps] = out.pop("memory")
        return out

    @property
    def needs(self) -> tuple:
        """The state names it reads, its memory under its ``keeps`` name."""
        return tuple(self.keeps if (k == "memory" and self.keeps) else k for k in self.reads)

    @property
    def outputs(self) -> tuple:
        """The state names it writes (its memory under its ``keeps`` name); () when undeclared."""
        return tuple(self.keeps if (k == "memory" and self.keeps) else k for k in (self.writes or ()))


def stage(fn: Callable, /, *, label: str | None = None, keeps: str | None = None, writes=None, **params) -> Stage:
    """Bind ``params`` to ``fn``; every other argument is read from the state by its name.

    Parameters
    ----------
    fn : callable
        The stage function; it returns a dict of what it changes.
    label : str, optional
        Its name (default: the function's name).
    keeps : str, optional
        See :class:`Stage`.
    writes : tuple of str, optional
        The names it returns (default: what ``@writes`` declared on ``fn``, else undeclared).
    **params
        Values bound to its parameters.

    Returns
    -------
    Stage
    """
    if not callable(fn):
        raise TypeError(f"a stage must be a function, got {fn!r}")
    sig = inspect.signature(fn)
    unknown = set(params) - set(sig.parameters)
    if unknown:
        raise TypeError(f"{getattr(fn, '__name__', fn)} has no parameter(s) {sorted(unknown)}")
    reads = tuple(n for n in sig.parameters if n not in params)
    writes = getattr(fn, "writes", None) if writes is None else tuple(writes)
    return Stage(label or fn.__name__, functools.partial(fn, **params) if params else fn, reads, keeps, writes)


def writes(*names: str):
    """Declare the state names a stage function returns (its outputs), e.g. ``@writes("obs")``.

    The engine checks, when a composition is built, that every name a stage reads is state or is
    written by an earlier stage, and, in the first iteration, that a stage returns only what it
    declares.

    Parameters
    ----------
    *names : str
        The state names the function returns.

    Returns
    -------
    callable
        The decorator; it sets ``fn.writes`` and returns ``fn``.
    """

    def deco(fn):
        fn.writes = tuple(names)
        return fn

    return deco
