"""How the integrator reads a controller: ``u = controller(t, q, v)``, sums of parts, and the motor feedback
each part declares (``feedback_gains()``) or that is estimated for it (``FiniteDifferenceGains``).

Below the controllers themselves (``control``): the stepper treats declared feedback implicitly, and
``integrate.simulate`` wraps every part that declares none (``with_feedback_gains``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from flexarm_pin.errors import ConfigError

Controller = Callable[[float, np.ndarray, np.ndarray], np.ndarray]
"""u = controller(t, q, v): commanded motor torques (N,), N m.

A controller may also declare its linear feedback on the motors with a method
``feedback_gains()`` returning None or (motor_v, kp, kd), (N,) each, meaning
du/dtheta = -diag(kp) and du/ddtheta = -diag(kd) on the joints motor_v (the arm's
motors); the stepper then treats that feedback implicitly (``control.JointPD``); one that declares
nothing gets it estimated (``FiniteDifferenceGains``, applied by ``integrate.simulate``).
"""


class Summable:
    """Controllers that add with ``+``: ``a + b`` is ``ControllerSum((a, b))``, sums flattened."""

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        raise NotImplementedError  # every controller defines it

    def __add__(self, other: Controller) -> ControllerSum:
        if not callable(other):
            return NotImplemented
        return ControllerSum(parts_of(self) + parts_of(other))

    def __radd__(self, other: Controller) -> ControllerSum:
        if not callable(other):
            return NotImplemented
        return ControllerSum(parts_of(other) + parts_of(self))


def parts_of(controller: Controller) -> tuple[Controller, ...]:
    """A sum's parts, or the controller alone."""
    return controller.parts if isinstance(controller, ControllerSum) else (controller,)


@dataclass(frozen=True, eq=False)
class ControllerSum(Summable):
    """u = sum of the parts' outputs, e.g. feedforward plus feedback (eq. 19)."""

    parts: tuple[Controller, ...]
    _versioned: tuple = field(init=False, repr=False)  # the parts whose gains can change (read at every step)

    def __post_init__(self) -> None:
        object.__setattr__(self, "parts", tuple(self.parts))
        if not self.parts:
            raise ConfigError("a controller sum needs at least one part")
        object.__setattr__(self, "_versioned", tuple(p for p in self.parts if hasattr(p, "gains_version")))

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return np.asarray(sum(part(t, q, v) for part in self.parts))  # parts is not empty: an array

    def feedback_gains(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The parts' declared motor feedback, summed; None if no part declares any."""
        gains = [g for g in (getattr(p, "feedback_gains", lambda: None)() for p in self.parts) if g is not None]
        if not gains:
            return None
        motor_v = gains[0][0]
        if any(not np.array_equal(g[0], motor_v) for g in gains):
            raise ConfigError("the parts of a controller sum feed back on different motor joints")
        return motor_v, sum(g[1] for g in gains), sum(g[2] for g in gains)

    @property
    def gains_version(self) -> int:
        """Changes whenever a part's feedback gains change (``FiniteDifferenceGains``)."""
        return sum(p.gains_version for p in self._versioned)


REFRESH_CALLS = 8  # controller calls between two finite-difference estimates of its motor feedback
FD_STEP = 1.5e-8  # relative perturbation of the motor angles and rates, about sqrt(machine epsilon)


class FiniteDifferenceGains(Summable):
    """A controller without declared feedback, its motor feedback estimated by finite differences.

    ``u = controller(t, q, v)`` unchanged; every ``refresh`` calls, the diagonal
    slopes kp_i = -du_i/dtheta_i and kd_i = -du_i/ddtheta_i on the motors are
    re-estimated by forward differences (2 N more calls) and offered to the
    implicit step through ``feedback_gains()``, like ``JointPD``'s.  Negative
    slopes (positive feedback) are clipped to zero, coupling between motors is
    left out: the step is linearly implicit (a W-method), so its order does not
    depend on the slopes, only its stability does.  The extra calls share ``t``
    with the real one just before them: a controller whose state changes with
    every call should declare ``feedback_gains()`` (None: explicit) instead.
    """

    def __init__(self, controller: Controller, motor_v, *, refresh: int = REFRESH_CALLS):
        if refresh < 1:
            raise ConfigError(f"refresh must be at least 1, got {refresh!r}")
        self.controller = controller
        self.motor_v = np.asarray(motor_v, dtype=int)
        self.refresh = refresh
        n = self.motor_v.size
        self.kp, self.kd = np.zeros(n), np.zeros(n)
        self.gains_version = 0  # bumped when the estimate changes: the stepper then re-reads it
        self._calls = 0

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        u = np.asarray(self.controller(t, q, v), dtype=float)
        if self._calls % self.refresh == 0:
            self._estimate(t, q, v, u)
        self._calls += 1
        return u

    def _estimate(self, t: float, q: np.ndarray, v: np.ndarray, u: np.ndarray) -> None:
        qp, vp = np.array(q, dtype=float), np.array(v, dtype=float)
        kp, kd = np.empty_like(self.kp), np.empty_like(self.kd)
        for i, j in enumerate(self.motor_v):
            for slope, x in ((kp, qp), (kd, vp)):
                x0 = x[j]
                h = FD_STEP * (1.0 + abs(x0))
                x[j] = x0 + h
                slope[i] = (u[i] - np.asarray(self.controller(t, qp, vp), dtype=float)[i]) / h
                x[j] = x0
        kp, kd = np.maximum(kp, 0.0), np.maximum(kd, 0.0)
        if not (np.allclose(kp, self.kp, rtol=1e-6, atol=0.0) and np.allclose(kd, self.kd, rtol=1e-6, atol=0.0)):
            self.kp, self.kd = kp, kd
            self.gains_version += 1

    def feedback_gains(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(motor_v, kp, kd) of the latest estimate, for the implicit step (``integrate``)."""
        return self.motor_v, self.kp, self.kd


def with_feedback_gains(controller: Controller, motor_v) -> Controller:
    """``controller`` with every part that declares no ``feedback_gains`` wrapped in ``FiniteDifferenceGains``.

    A ``ControllerSum`` is rebuilt from its parts, each treated alone; a part with
    a ``feedback_gains`` method (``JointPD``, ``TorqueTable``) is kept as it is.
    """
    if isinstance(controller, ControllerSum):
        return ControllerSum(tuple(with_feedback_gains(p, motor_v) for p in controller.parts))
    if hasattr(controller, "feedback_gains"):
        return controller
    return FiniteDifferenceGains(controller, motor_v)
