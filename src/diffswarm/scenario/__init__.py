"""Scenarios: the declarative schema, the mobile and static scenarios, presets and overrides."""

from .mobile import Config
from .schema import load_config
from .static import StaticConfig

__all__ = ["Config", "StaticConfig", "load_config"]
