"""Small helpers shared by the sweep modules: strict table checks, hashes, JSON, one-line errors."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

import numpy as np


def check_table(table: Any, allowed: set[str] | None, where: str) -> dict:
    if not isinstance(table, dict):
        raise ValueError(f"{where or 'the study'} must be a table")
    if allowed is not None:
        unknown = sorted(set(table) - allowed)
        if unknown:
            name = f"{where}.{unknown[0]}" if where else unknown[0]
            raise ValueError(f"unknown key {name} (allowed: {', '.join(sorted(allowed))})")
    return table


def choice(table: dict, key: str, default: str, allowed: tuple, where: str) -> str:
    """table[key] (default if absent), or a ValueError unless it is one of ``allowed``."""
    value = table.get(key, default)
    if value not in allowed:
        raise ValueError(f"{where}.{key} must be one of {allowed}, got {value!r}")
    return value


def digest(obj: Any) -> str:
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False, default=json_default)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def sha256(data: str | bytes) -> str:
    return hashlib.sha256(data.encode() if isinstance(data, str) else data).hexdigest()


def json_default(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    if isinstance(x, Path):
        return str(x)
    if isinstance(x, tuple):
        return list(x)
    raise TypeError(f"cannot record {type(x).__name__}")


def one_line(e: BaseException) -> str:
    text = str(e).strip()
    return text.splitlines()[0] if text else type(e).__name__


def fmt_value(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return Path(v).name if isinstance(v, str) and os.sep in v else str(v)  # a swept file: its name
