"""Checks of values read from a TOML table, shared by every reader of one (arm files, scenarios,
studies, identification configs): each error is one line naming the key."""

from __future__ import annotations

import math
from typing import Any

from flexarm_pin.errors import ConfigError


def check_keys(table: Any, allowed: set[str], where: str) -> dict:
    """``table`` itself if it is a table (a dict) with no key outside ``allowed``; ``where`` names it in the error."""
    if not isinstance(table, dict):
        raise ConfigError(f"{where} must be a table")
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ConfigError(f"unknown key {where}.{unknown[0]} (allowed: {', '.join(sorted(allowed))})")
    return table


def read_number(table: dict, key: str, where: str) -> float:
    """``table[key]`` as a float if it is a number (not a bool), else an error naming ``where.key``."""
    x = table[key]
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise ConfigError(f"{where}.{key} must be a number, got {x!r}")
    return float(x)


def read_pair(table: dict, key: str, where: str) -> tuple[float, float]:
    """``table[key]`` as two finite floats, else an error naming ``where.key``."""
    x = table[key]
    if not isinstance(x, list) or len(x) != 2 or any(isinstance(a, bool) or not isinstance(a, (int, float)) for a in x):
        raise ConfigError(f"{where}.{key} must be an array of two numbers, got {x!r}")
    if not all(math.isfinite(a) for a in x):
        raise ConfigError(f"{where}.{key} must be finite, got {x!r}")
    return (float(x[0]), float(x[1]))
