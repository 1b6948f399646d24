"""Prescribed motor motion: motors whose angle follows a given theta(t) exactly (a side input
of the integrator, beside the controllers).

parameters -> URDF -> Pinocchio model -> torques, controllers, prescribed motion -> integrator

A prescribed motor is a kinematic constraint, not a servo: its joint angle is put on
theta(t) at the end of every integration step (``stepper.ImexBdf``), and the torque the
drive needs is an output.  The other motors stay torque-driven.  A motion is any callable
t -> (theta, dtheta, ddtheta) (rad, rad/s, rad/s^2, one entry per driven motor) or an
``AngleTable``, a C2 cubic spline through tabulated angles.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numba import njit

from flexarm_pin.core.fileio import read_csv_table
from flexarm_pin.errors import ConfigError

Motion = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]
"""t (s) -> (theta, dtheta, ddtheta), each (n,): angles, rates and accelerations of the driven motors."""

_ANGLE_COLUMN = re.compile(r"theta_(\d+)$")
_TORQUE_COLUMN = re.compile(r"tau_(\d+)$")


@dataclass(frozen=True, eq=False)
class AngleTable:
    """Tabulated motor angles, interpolated by a C2 cubic spline (scipy ``CubicSpline``, not-a-knot ends).

    Defined on [t[0], t[-1]]: a run must lie inside it (``covers``), unless ``after_end``
    is "hold": after its last time the motors stay at its last angles, at rest (a table that
    ends with the motors still turning stops them at once).  "zero" has no meaning for
    angles (a jump to zero), so such a table, too, must last the run.
    """

    t: np.ndarray  # (K,), s, strictly increasing, K >= 2
    theta: np.ndarray  # (K, n), rad
    after_end: str | None = None  # "hold" | "zero" ([input] after_end); only "hold" extends the table
    _c: np.ndarray = field(init=False, repr=False)  # (4, K-1, n), the spline's coefficients

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        theta = np.asarray(self.theta, dtype=float)
        if theta.ndim == 1:
            theta = theta[:, None]
        if t.ndim != 1 or t.size < 2:
            raise ConfigError(f"motor angle table needs at least two rows, got t of shape {t.shape}")
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise ConfigError("motor angle table: the time column must be finite and strictly increasing")
        if theta.ndim != 2 or theta.shape[0] != t.size:
            raise ConfigError(f"motor angle table needs theta of shape ({t.size}, n), got {theta.shape}")
        if not np.all(np.isfinite(theta)):
            raise ConfigError("motor angle table holds non-finite angles")
        if self.after_end not in (None, "hold", "zero"):
            raise ConfigError(f"motor angle table after_end must be 'hold' or 'zero', got {self.after_end!r}")
        from scipy.interpolate import CubicSpline  # scipy.interpolate (and scipy.optimize) only with an angle table

        spline = CubicSpline(t, theta, axis=0, bc_type="not-a-knot" if t.size > 3 else "natural")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "theta", theta)
        # piecewise cubic coefficients (4, K-1, n), highest power first, evaluated compiled:
        # the stepper asks once per step, and a PPoly call costs about as much as a small arm's step
        object.__setattr__(self, "_c", np.ascontiguousarray(spline.c))

    @property
    def n_motors(self) -> int:
        return self.theta.shape[1]

    @classmethod
    def from_csv(cls, path: str | Path, *, after_end: str | None = None) -> tuple[AngleTable, tuple[int, ...]]:
        """Read ``t,theta_<i>[,theta_<j>...]`` (s, rad; motors 1-based): the table and its 0-based motors."""
        header, data = read_csv_table(path, "motor angle table")
        motors = _column_motors(header, _ANGLE_COLUMN, "theta_<i>", path)
        try:
            table = cls(data[:, 0], data[:, 1:], after_end)
        except ValueError as e:
            raise ConfigError(f"{path}: {e}") from e
        return table, tuple(m - 1 for m in motors)

    def covers(self, duration: float) -> None:
        """Raise a ValueError unless the table spans [0, duration] s (from 0 on, if it holds after its end)."""
        if self.t[0] > 0.0 or (self.t[-1] < duration and self.after_end != "hold"):
            hint = ': extend it, or hold its last angles with [input] after_end = "hold"' if self.t[0] <= 0.0 else ""
            raise ConfigError(
                f"motor angle table covers t = {self.t[0]:g} .. {self.t[-1]:g} s, the run needs 0 .. {duration:g} s{hint}"
            )

    def rows(self, t: float) -> np.ndarray:
        """Rows (theta, dtheta, ddtheta) at t (s), (3, n), unchecked (the stepper asks once per step)."""
        if t > self.t[-1] and self.after_end == "hold":
            out = np.zeros((3, self.n_motors))
            out[0] = self.theta[-1]
            return out
        return _cubic(self._c, self.t, float(t))

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(theta, dtheta, ddtheta) at t (s), each (n,)."""
        out = self.rows(t)
        return out[0], out[1], out[2]


@njit(cache=True)
def _cubic(c, knots, t):
    """Rows (theta, dtheta, ddtheta) at t of the piecewise cubic c (4, K-1, n) on knots (K,)."""
    k = min(max(np.searchsorted(knots, t, side="right") - 1, 0), knots.shape[0] - 2)
    x = t - knots[k]
    n = c.shape[2]
    out = np.empty((3, n))
    for i in range(n):
        c3, c2, c1, c0 = c[0, k, i], c[1, k, i], c[2, k, i], c[3, k, i]
        out[0, i] = ((c3 * x + c2) * x + c1) * x + c0
        out[1, i] = (3.0 * c3 * x + 2.0 * c2) * x + c1
        out[2, i] = 6.0 * c3 * x + 2.0 * c2
    return out


@dataclass(frozen=True, eq=False)
class PrescribedMotion:
    """Motors driven along a motion, exactly.

    Attributes
    ----------
    motors : tuple of int
        The driven motors, 0-based (motor i drives link i + 1), ascending.
    motion : Motion
        t -> (theta, dtheta, ddtheta), one entry per driven motor (an ``AngleTable`` or any callable).
    """

    motors: tuple[int, ...]
    motion: Motion

    def __post_init__(self) -> None:
        motors = tuple(int(m) for m in self.motors)
        if not motors or list(motors) != sorted(set(motors)) or motors[0] < 0:
            raise ConfigError(f"prescribed motors must be distinct, ascending 0-based indices, got {self.motors!r}")
        object.__setattr__(self, "motors", motors)
        if not callable(self.motion):
            raise ConfigError("a prescribed motion must be callable t -> (theta, dtheta, ddtheta)")

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(theta, dtheta, ddtheta) at t, checked: each a finite (n,) array."""
        out = tuple(np.asarray(x, dtype=float).reshape(-1) for x in self.motion(t))
        if len(out) != 3 or any(x.shape != (len(self.motors),) for x in out):
            raise ConfigError(f"a prescribed motion must return (theta, dtheta, ddtheta) with {len(self.motors)} values each")
        if not all(np.all(np.isfinite(x)) for x in out):
            raise ConfigError(f"the prescribed motion is not finite at t = {t:g} s")
        return out

    def at(self, t: float) -> np.ndarray:
        """Rows (theta, dtheta, ddtheta) at t, (3, n); an ``AngleTable`` unchecked (the stepper asks once per step)."""
        if isinstance(self.motion, AngleTable):
            return self.motion.rows(t)
        return np.array(self(t))

    def check_arm(self, n_motors: int) -> None:
        if self.motors[-1] >= n_motors:
            raise ConfigError(f"prescribed motor {self.motors[-1] + 1} does not exist: the arm has {n_motors} motors")


def _column_motors(header: list[str], pattern: re.Pattern, form: str, path) -> list[int]:
    """1-based motor numbers of the columns after ``t``, ascending and distinct."""
    if len(header) < 2 or header[0] != "t":
        raise ConfigError(f"{path}: header must be t,{form}[,...], got {','.join(header)!r}")
    motors = []
    for name in header[1:]:
        m = pattern.match(name)
        if m is None or int(m.group(1)) < 1:
            raise ConfigError(f"{path}: column {name!r} must be named {form} with i = 1, 2, ...")
        motors.append(int(m.group(1)))
    if motors != sorted(set(motors)):
        raise ConfigError(f"{path}: motor columns must be distinct and in ascending order, got {header[1:]}")
    return motors


def torque_columns(path: str | Path) -> tuple[np.ndarray, list[int], np.ndarray]:
    """A torque table ``t,tau_<i>[,...]`` naming some motors: times (K,), 1-based motors, torques (K, m)."""
    header, data = read_csv_table(path, "torque table")
    motors = _column_motors(header, _TORQUE_COLUMN, "tau_<i>", path)
    return data[:, 0], motors, data[:, 1:]


# The stepper's arithmetic on the driven joints (``stepper.ImexBdf.attempt``), compiled: as numpy
# fancy indexing it costs about a tenth of a step on small arms.


@njit(cache=True)
def hold_driven(exact, dv, driven, nv, yh, u):
    """Put the driven joints' angles and rates (rows 0, 1 of ``exact``) in yh, zero their motors' torques in u."""
    for i in range(dv.shape[0]):
        yh[dv[i]] = exact[0, i]
        yh[nv + dv[i]] = exact[1, i]
        u[driven[i]] = 0.0


@njit(cache=True)
def lock_driven(exact, dv, lock, diag, rhs):
    """Armature A on the driven joints and the torque A ddtheta (row 2 of ``exact``) that moves them."""
    for i in range(dv.shape[0]):
        diag[dv[i]] += lock[i]
        rhs[dv[i]] += lock[i] * exact[2, i]


@njit(cache=True)
def release_driven(exact, dv, nv, lock, a, yb, drive):
    """Drive torques A (ddtheta - a) into ``drive``; then the driven joints' angles, rates (in y1, yb)
    and accelerations (in a, which deviate by drive / A, 1e-7 of them) set to the motion's."""
    for i in range(dv.shape[0]):
        drive[i] = lock[i] * (exact[2, i] - a[dv[i]])
        a[dv[i]] = exact[2, i]
        yb[dv[i]] = exact[0, i]
        yb[nv + dv[i]] = exact[1, i]
