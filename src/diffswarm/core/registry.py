"""Registries by name: how a new step-size policy, trajectory or fault model joins the engine."""

from __future__ import annotations


class Registry(dict):
    """name -> function. ``register(name)`` is the decorator that adds one.

    Parameters
    ----------
    what : str
        What the registry holds (used in messages), e.g. 'step-size rule'.
    """

    def __init__(self, what: str):
        super().__init__()
        self.what = what

    def register(self, name: str):
        """Decorator that adds a function under ``name``.

        Parameters
        ----------
        name : str
            The name the function is registered under (replaces an earlier one).

        Returns
        -------
        callable
            The decorator; it returns the function unchanged.
        """
        def deco(fn):
            self[name] = fn
            return fn

        return deco
