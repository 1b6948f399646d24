"""The package's exception types: what went wrong, by kind, so that callers and the CLI can tell them apart.

- ``ConfigError``: bad input (a key, a value, a file); the message names it.  Also a ``ValueError``.
- ``ModelError``: a model that is not physical or cannot be built (e.g. a singular mass matrix).
- ``SimulationError``: a run that could not go on.  ``SimulationDiverged``, ``SimulationStalled`` and
  ``SimulationInterrupted`` (Ctrl-C) carry ``.result``: what was computed before it stopped, or None.
- ``FitError``: an identification or optimization that could not produce an answer.

The CLI maps ``ConfigError`` to one line and exit 2, ``SimulationInterrupted`` to exit 130, and the other
``FlexarmError`` kinds to one line and exit 1; any other exception is a bug and keeps its traceback.
"""

from __future__ import annotations

from typing import Any


class FlexarmError(Exception):
    """Base of every error this package raises on purpose."""


class ConfigError(FlexarmError, ValueError):
    """Bad input: an unknown or malformed key, an out-of-range value, a missing or unreadable file."""


class ModelError(FlexarmError, ValueError):
    """Invalid physics: a model that cannot be built or has no meaning (e.g. non-positive mass)."""


class SimulationError(FlexarmError, RuntimeError):
    """A simulation that stopped before its end; ``result`` holds what was computed (or None)."""

    def __init__(self, message: str, result: Any = None) -> None:
        super().__init__(message)
        self.result = result


class SimulationDiverged(SimulationError):
    """The state became non-finite or the step size collapsed: the run cannot be continued."""


class SimulationStalled(SimulationError):
    """The run made no progress (e.g. the step size fell below its floor) before its end time."""


class SimulationInterrupted(SimulationError):
    """Ctrl-C stopped the run; ``result`` keeps the samples computed so far."""


class FitError(FlexarmError, RuntimeError):
    """An identification or optimization that could not produce an answer."""
