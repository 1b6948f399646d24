"""JSON records and their hashes: the one encoder of numpy values, paths and dataclasses, and the one SHA-256 helper.

Every JSON the package writes (run metadata, summaries, fit and sweep records) passes
``json_default`` as ``default=`` to ``json.dumps``; every hex digest it records comes from
``sha256``.
"""

from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path
from typing import Any

import numpy as np


def json_default(x: Any) -> Any:
    """What ``json.dumps`` cannot write itself, as JSON values: numpy arrays and scalars, paths, dataclasses.

    Use as ``json.dumps(obj, default=json_default)``; anything else is a TypeError naming its type.
    """
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    if isinstance(x, Path):
        return str(x)
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return dataclasses.asdict(x)
    raise TypeError(f"cannot write {type(x).__name__} as JSON")


def sha256(*parts: str | bytes) -> str:
    """SHA-256 (hex) of the parts in turn: bytes, or strings as UTF-8; the one digest of the package."""
    h = hashlib.sha256()
    for part in parts:
        h.update(part.encode() if isinstance(part, str) else part)
    return h.hexdigest()
