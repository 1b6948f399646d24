"""The package's exception types: what went wrong, by kind, so that callers and the CLI can tell them apart.

- ``ConfigError``: bad input (a key, a value, a file); the message names it.  Also a ``ValueError``.
- ``ModelError``: a model that is not physical or cannot be built (e.g. a singular mass matrix).
- ``SimulationError``: a run that could not go on.  ``SimulationDiverged``, ``SimulationStalled`` (a kind
  of divergence: a run that crawls) and ``SimulationInterrupted`` (Ctrl-C) carry ``.t``, the time they
  stopped at (s), and ``.result``: what was computed before (a ``RunResult``), or None.
- ``FitError``: an identification or optimization that could not produce an answer.

``SimulationInterrupted`` is also a ``KeyboardInterrupt``, so that every handler of Ctrl-C catches it
(and ``except Exception`` does too: it is a ``SimulationError``).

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
    """A simulation that stopped before its end at time ``t`` (s); ``result`` holds what was computed (or None).

    Picklable (for worker processes) without its ``result``.
    """

    def __init__(self, message: str, result: Any = None, *, t: float = float("nan")) -> None:
        super().__init__(message)
        self.t = t
        self.result = result

    def __reduce__(self):
        return (type(self), (str(self),), {"t": self.t})


class SimulationDiverged(SimulationError):
    """The integration produced a non-finite or runaway state at time ``t`` (s), for ``reason``.

    ``result`` holds the run until the last finite sample (``RunResult``, status "diverged", its
    ``meta["diagnosis"]`` the message), or None.
    """

    def __init__(self, t: float, reason: str, result: Any = None) -> None:
        super().__init__(f"simulation diverged at t = {t:.6g} s: {reason}", result, t=t)
        self.reason = reason

    def __reduce__(self):
        return (type(self), (self.t, self.reason))


class SimulationStalled(SimulationDiverged):
    """The integration crawls: steps far below what the arm needs, or no progress for seconds of wall.

    A kind of ``SimulationDiverged`` (the run cannot be continued either).  ``result`` holds the run
    until then (``RunResult``, status "stalled", its ``meta["diagnosis"]`` the message).
    """

    def __init__(self, t: float, reason: str, result: Any = None) -> None:
        SimulationError.__init__(self, f"simulation stalled at t = {t:.6g} s: {reason}", result, t=t)
        self.reason = reason


class SimulationInterrupted(SimulationError, KeyboardInterrupt):
    """Ctrl-C stopped the run at time ``t`` (s); ``result`` keeps the samples computed so far
    (``RunResult``, status "interrupted")."""

    def __init__(self, t: float, result: Any = None) -> None:
        super().__init__(f"simulation interrupted at t = {t:.6g} s", result, t=t)

    def __reduce__(self):
        return (type(self), (self.t,))


class FitError(FlexarmError, RuntimeError):
    """An identification or optimization that could not produce an answer."""
