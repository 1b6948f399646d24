"""Controllers: u = controller(t, q, v), commanded motor torques (fourth stage).

Feedforward tables (``TorqueTable``; ``rigid.RigidFeedforward`` tabulates tau_0),
collocated PD feedback on the motor joints (``JointPD`` on a tabulated
``JointReference``; ``JointPD.tracking`` follows a desired path) and their sums,
written with ``+`` (a ``ControllerSum``): the closed loop of eq. 19 is
``TorqueTable(t, tau_d) + JointPD(...)``.  Each is a small frozen object with one
call signature, returning a new array.

The integrator treats the PD's feedback implicitly (``JointPD.feedback_gains``),
like the springs and dampers; any other controller gets its motor feedback
estimated by finite differences (``FiniteDifferenceGains``, applied by
``integrate.simulate``): the rate feedback of motor i acts across the joint
between link i's first rod and the rod before it; for motor 2 that is the last rod
of link 1, whose inertia about the elbow is of order 1e-7 kg m^2 on the paper's arm
(one rod's node mass at eta = 5 mm).  Explicit K_D dtheta there would need steps
of ~K_D / 1e-7 kg m^2 ~ 1e-7 s; implicit, it is unconditionally stable.
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from flexarm_pin.control.trajectories import TipPath, joint_desired
from flexarm_pin.core.fileio import read_csv_table
from flexarm_pin.errors import ConfigError
from flexarm_pin.simulation.feedback import (  # the integrator's view of a controller, re-exported here
    Controller,
    Summable,
    parts_of,
)
from flexarm_pin.simulation.integrate import sample_times

AFTER_END = ("hold", "zero")  # what a table gives after its last time (TorqueTable, prescribed.AngleTable, [input] after_end)


class _Linear:
    """Piecewise-linear interpolation of columns on a grid: values[k] + (t - grid[k]) slope[k].

    Called at every integration step and output sample, so kept to a bisection and float
    arithmetic on Python lists (the same IEEE operations as numpy's, without its per-call cost).
    """

    def __init__(self, grid: np.ndarray, *columns: np.ndarray):
        self.grid = grid.tolist()
        self.first, self.last = self.grid[0], self.grid[-1]  # s
        self.columns = columns
        self.slopes = tuple(np.diff(c, axis=0) / np.diff(grid)[:, None] for c in columns)
        self._rows = tuple((c.tolist(), s.tolist()) for c, s in zip(self.columns, self.slopes, strict=True))
        self._last_k = len(self.grid) - 2

    def __call__(self, t: float) -> list[np.ndarray]:
        """The columns at grid[0] <= t <= grid[-1]."""
        t = float(t)  # a numpy scalar makes every comparison of the bisection slower
        k = min(bisect_right(self.grid, t) - 1, self._last_k)
        dt = t - self.grid[k]
        return [np.array([x + dt * y for x, y in zip(c[k], s[k], strict=False)]) for c, s in self._rows]  # rows of N


def _check_table(t, columns: dict[str, object], owner: str) -> tuple[np.ndarray, list[np.ndarray]]:
    """Sample times (K,) and value columns (K, N) of a table, or a ValueError naming the bad one."""
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ConfigError(f"{owner} needs t of shape (K,) with K >= 2, got {t.shape}")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ConfigError(f"{owner} times must be finite and strictly increasing")
    out: list[np.ndarray] = []
    for name, x in columns.items():
        x = np.asarray(x, dtype=float)
        if x.ndim == 1:
            x = x[:, None]
        if x.ndim != 2 or x.shape[0] != t.shape[0] or (out and x.shape != out[0].shape):
            raise ConfigError(f"{owner} needs {name} of shape (K, N) with K = {t.size}, got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ConfigError(f"{owner} holds non-finite {name}")
        out.append(x)
    return t, out


@dataclass(frozen=True, eq=False)
class TorqueTable(Summable):
    """Open-loop motor torques from a table, linearly interpolated; zero before its first time,
    after its last time zero or its last row (``after_end``)."""

    t: np.ndarray  # (K,), s, strictly increasing
    tau: np.ndarray  # (K, N), N m
    after_end: str | None = None  # "zero" | "hold"; None: zero, and a scenario ending after the table is an error

    def __post_init__(self) -> None:
        if self.after_end is not None and self.after_end not in AFTER_END:
            raise ConfigError(f"torque table after_end must be one of {', '.join(AFTER_END)}, got {self.after_end!r}")
        t, (tau,) = _check_table(self.t, {"tau": self.tau}, "torque table")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "tau", tau)

    @cached_property
    def _interp(self) -> _Linear:
        return _Linear(self.t, self.tau)

    @property
    def n_motors(self) -> int:
        return self.tau.shape[1]

    def __call__(self, t: float, q=None, v=None) -> np.ndarray:
        interp = self._interp
        if t > interp.last:
            return self.tau[-1].copy() if self.after_end == "hold" else np.zeros(self.n_motors)
        if t < interp.first:
            return np.zeros(self.n_motors)
        return interp(t)[0]

    def feedback_gains(self) -> None:
        """None: open loop, no feedback for the implicit step."""
        return None

    @classmethod
    def from_csv(cls, path: str | Path, *, after_end: str | None = None) -> TorqueTable:
        """Read a CSV with header ``t,tau_1,...,tau_N``."""
        header, data = read_csv_table(path, "torque table")
        n = len(header) - 1
        if n < 1 or header != ["t"] + [f"tau_{i}" for i in range(1, n + 1)]:
            raise ConfigError(f"torque table {path}: header must be t,tau_1,...,tau_N, got {','.join(header)!r}")
        try:
            return cls(data[:, 0], data[:, 1:], after_end)
        except ValueError as e:
            raise ConfigError(f"torque table {path}: {e}") from e

    def to_csv(self, path: str | Path) -> None:
        header = ",".join(["t"] + [f"tau_{i}" for i in range(1, self.n_motors + 1)])
        np.savetxt(path, np.column_stack([self.t, self.tau]), delimiter=",", header=header, comments="", fmt="%.17g")


@dataclass(frozen=True, eq=False)
class JointReference:
    """Desired motor angles and rates, tabulated; linear interpolation, end values held outside."""

    t: np.ndarray  # (K,), s, strictly increasing
    theta: np.ndarray  # (K, N), rad, relative motor angles (eq. 1)
    dtheta: np.ndarray  # (K, N), rad/s

    def __post_init__(self) -> None:
        t, (theta, dtheta) = _check_table(self.t, {"theta": self.theta, "dtheta": self.dtheta}, "joint reference")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "theta", theta)
        object.__setattr__(self, "dtheta", dtheta)

    @cached_property
    def _interp(self) -> _Linear:
        return _Linear(self.t, self.theta, self.dtheta)

    @property
    def n_motors(self) -> int:
        return self.theta.shape[1]

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(theta_d, dtheta_d) at time t (s), each (N,)."""
        interp = self._interp
        theta, dtheta = interp(min(max(t, interp.first), interp.last))
        return theta, dtheta


def check_gains(name: str, gains, n_motors: int) -> np.ndarray:
    """PD gains as a float array (N,), or a ValueError naming ``name`` unless N finite values >= 0."""
    try:
        gain = np.asarray(gains, dtype=float)
    except (TypeError, ValueError) as e:
        raise ConfigError(f"PD gain {name} must be numbers, got {gains!r}") from e
    if gain.shape != (n_motors,):
        raise ConfigError(f"PD gain {name} must hold {n_motors} values (one per motor), got shape {gain.shape}")
    if not np.all(np.isfinite(gain)) or np.any(gain < 0):
        raise ConfigError(f"PD gain {name} must be finite and non-negative, got {gain.tolist()}")
    return gain


@dataclass(frozen=True, eq=False)
class JointPD(Summable):
    """Collocated PD on the motor joints: u = K_P (theta_d - theta) + K_D (dtheta_d - dtheta) (eq. 19).

    theta = q[motor_v], dtheta = v[motor_v] are what the motor encoders measure.
    """

    reference: JointReference
    motor_v: np.ndarray  # (N,), velocity indices of the motors (ArmModel.motor_v)
    kp: np.ndarray  # (N,), N m/rad
    kd: np.ndarray  # (N,), N m s/rad

    def __post_init__(self) -> None:
        n = self.reference.n_motors
        motor_v = np.asarray(self.motor_v, dtype=int)
        if motor_v.shape != (n,):
            raise ConfigError(f"PD motor_v must have shape ({n},) like its reference, got {motor_v.shape}")
        object.__setattr__(self, "motor_v", motor_v)
        for name in ("kp", "kd"):
            object.__setattr__(self, name, check_gains(name, getattr(self, name), n))

    @classmethod
    def tracking(cls, arm, path: TipPath, *, kp, kd, sample_dt: float = 1e-3) -> JointPD:
        """PD on ``arm``'s motors (an ``ArmModel``) following the rigid joint path of ``path``.

        The reference tabulates ``trajectories.joint_desired`` on ``sample_times(path.duration,
        sample_dt)`` (s); gains (N,) in N m/rad and N m s/rad.
        """
        t = sample_times(path.duration, sample_dt)
        theta, dtheta, _ = joint_desired(path, t)
        return cls(JointReference(t, theta, dtheta), arm.motor_v, kp=kp, kd=kd)

    @classmethod
    def holding(cls, arm, theta_ref, *, kp, kd) -> JointPD:
        """PD on ``arm``'s motors (an ``ArmModel``) holding the fixed motor angles ``theta_ref`` (N,), rad."""
        theta = np.asarray(theta_ref, dtype=float).reshape(1, -1).repeat(2, axis=0)
        return cls(JointReference(np.array([0.0, 1.0]), theta, np.zeros_like(theta)), arm.motor_v, kp=kp, kd=kd)

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        theta_d, dtheta_d = self.reference(t)
        return self.kp * (theta_d - q[self.motor_v]) + self.kd * (dtheta_d - v[self.motor_v])

    def feedback_gains(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(motor_v, K_P, K_D): du/dtheta = -K_P, du/ddtheta = -K_D, for the implicit step (``integrate``)."""
        return self.motor_v, self.kp, self.kd


def controller_reference(controller: Controller, t: float, n_motors: int) -> np.ndarray | None:
    """The motor angles (N,), rad, a controller holds at time t (s), or None if it names none.

    A controller names them with a ``reference`` attribute called as ``reference(t)`` that
    returns the angles, or ``(angles, rates)`` as a ``JointPD``'s ``JointReference`` does; in
    a ``ControllerSum`` the first part that names them counts, and a wrapper (``FiniteDifferenceGains``,
    a guarded user controller) passes on its ``controller``'s.
    """
    for part in parts_of(controller):
        reference = getattr(part, "reference", None)
        if not callable(reference):
            inner = getattr(part, "controller", None)
            found = None if inner is None or inner is part else controller_reference(inner, t, n_motors)
            if found is not None:
                return found
            continue
        value = reference(t)
        theta = np.asarray(value[0] if isinstance(value, tuple) else value, dtype=float)
        if theta.shape != (n_motors,) or not np.all(np.isfinite(theta)):
            raise ConfigError(
                f"the controller's reference({t:g}) must give {n_motors} finite motor angles (rad), got {theta.tolist()}"
            )
        return theta
    return None
