"""Registries by name: how a new step-size policy, trajectory or fault model joins the engine."""

from __future__ import annotations


class Registry(dict):
    """name -> function. ``register(name)`` is the decorator that adds one."""

    def __init__(self, what: str):
        super().__init__()
        self.what = what

    def register(self, name: str):
        def deco(fn):
            self[name] = fn
            return fn

        return deco
