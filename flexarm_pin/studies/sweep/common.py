"""Small helpers shared by the sweep modules: strict table checks, the key of a record, one-line errors."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from flexarm_pin.core.jsonio import json_default, sha256
from flexarm_pin.errors import ConfigError


def check_table(table: Any, allowed: set[str] | None, where: str) -> dict:
    if not isinstance(table, dict):
        raise ConfigError(f"{where or 'the study'} must be a table")
    if allowed is not None:
        unknown = sorted(set(table) - allowed)
        if unknown:
            name = f"{where}.{unknown[0]}" if where else unknown[0]
            raise ConfigError(f"unknown key {name} (allowed: {', '.join(sorted(allowed))})")
    return table


def choice(table: dict, key: str, default: str, allowed: tuple, where: str) -> str:
    """table[key] (default if absent), or a ValueError unless it is one of ``allowed``."""
    value = table.get(key, default)
    if value not in allowed:
        raise ConfigError(f"{where}.{key} must be one of {allowed}, got {value!r}")
    return value


DIGEST_CHARS = 16  # hex characters of a record's key: 64 bits, no collision among a study's points


def digest(obj: Any) -> str:
    """The key of a JSON-able record: the leading DIGEST_CHARS of the SHA-256 of its canonical JSON."""
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False, default=json_default)
    return sha256(text)[:DIGEST_CHARS]


def one_line(e: BaseException) -> str:
    text = str(e).strip()
    return text.splitlines()[0] if text else type(e).__name__


def fmt_value(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return Path(v).name if isinstance(v, str) and os.sep in v else str(v)  # a swept file: its name
