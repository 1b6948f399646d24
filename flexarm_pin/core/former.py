"""The names a former module gave, read from a package that took its place, with a DeprecationWarning."""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Callable
from typing import Any


def moved_names(package: str, message: str, moved: dict[str, str]) -> Callable[[str], Any]:
    """A module ``__getattr__`` for ``package``: a name of ``moved`` (name -> the module that defines it now)
    warns with ``message`` and is read from there; any other name is an AttributeError."""

    def read_moved(name: str) -> Any:
        if name in moved:
            warnings.warn(message, DeprecationWarning, stacklevel=2)
            return getattr(importlib.import_module(moved[name]), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return read_moved
