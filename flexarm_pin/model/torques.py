"""Joint torques computed by us and injected into Pinocchio (fourth stage).

Internal torques of the bar chain (eqs. 9-10) act on every joint with a spring
or damper; motor disturbances (eqs. 14-15) act on the motor joints.  Every
function is pure and vectorized over joints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexarm_pin.errors import ConfigError
from flexarm_pin.model.params import check_real

PAPER_COGGING_COEFFICIENTS = (-0.7937, -0.3586, -0.0341, 0.0039, -0.0016, -0.0064)


def spring_torque(stiffness: np.ndarray, q: np.ndarray) -> np.ndarray:
    """-kappa sin(phi) (eq. 9 differentiated), N m; q (..., nv) relative angles, rad."""
    return -stiffness * np.sin(q)


def spring_energy(stiffness: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Psi = sum kappa (1 - cos phi) (eq. 9), J; sums over the last axis."""
    return np.sum(stiffness * (1.0 - np.cos(q)), axis=-1)


def damper_torque(damping: np.ndarray, v: np.ndarray) -> np.ndarray:
    """-c dphi/dt (Rayleigh function of eq. 10), N m."""
    return -damping * v


@dataclass(frozen=True)
class FrictionParams:
    """Lund-Grenoble-type motor friction state model (eq. 14)."""

    stiffness: float = 1000.0  # N m/rad, k_f (docs/model.md default; the paper gives none)
    static_torque: float = 0.2  # N m, tau_S
    coulomb_torque: float = 0.1  # N m, tau_C
    stribeck_velocity: float = 0.1  # rad/s, nu_s

    def __post_init__(self) -> None:
        for name in ("stiffness", "static_torque", "coulomb_torque", "stribeck_velocity"):
            check_real("friction", name, getattr(self, name), positive=True)


def friction_limit(p: FrictionParams, w: np.ndarray) -> np.ndarray:
    """tau_L(w) = tau_C + (tau_S - tau_C) exp(-(w/nu_s)^2), N m (eq. 14)."""
    return p.coulomb_torque + (p.static_torque - p.coulomb_torque) * np.exp(-((w / p.stribeck_velocity) ** 2))


def friction_rate(p: FrictionParams, w: np.ndarray, z: np.ndarray) -> np.ndarray:
    """dtau_f/dt = k_f w (1 - tau_f sign(w) / tau_L(w)) (eq. 14), N m/s.

    w (N,) motor rates in rad/s, z (N,) friction torques tau_f in N m.
    """
    return p.stiffness * (w - np.abs(w) * z / friction_limit(p, w))


def friction_rate_jacobian(p: FrictionParams, w: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Partial derivatives of eq. 14's rate with respect to w and tau_f, (N,) each."""
    lim = friction_limit(p, w)
    e = np.exp(-((w / p.stribeck_velocity) ** 2))
    dlim = -2.0 * (p.static_torque - p.coulomb_torque) * w / p.stribeck_velocity**2 * e
    g_w = p.stiffness * (1.0 - np.sign(w) * z / lim + np.abs(w) * z * dlim / lim**2)
    g_z = -p.stiffness * np.abs(w) / lim
    return g_w, g_z


@dataclass(frozen=True)
class CoggingParams:
    """Cogging torque T_cg sum_k B_k sin(n_p k theta) (eq. 15)."""

    amplitude: float = 0.1  # N m, T_cg
    poles: int = 2  # n_p
    coefficients: tuple[float, ...] = PAPER_COGGING_COEFFICIENTS  # B_k, k = 1..

    def __post_init__(self) -> None:
        check_real("cogging", "amplitude", self.amplitude, positive=False)
        if isinstance(self.poles, bool) or not isinstance(self.poles, (int, np.integer)) or self.poles < 1:
            raise ConfigError(f"cogging.poles must be a positive integer, got {self.poles!r}")
        object.__setattr__(self, "coefficients", tuple(self.coefficients))
        if not self.coefficients:
            raise ConfigError("cogging.coefficients must not be empty")
        for b in self.coefficients:
            check_real("cogging", "coefficients", b, positive=None)

    @property
    def period(self) -> float:
        """Pole pitch 2 pi / n_p, rad."""
        return 2.0 * np.pi / self.poles


def cogging_torque(p: CoggingParams, theta: np.ndarray) -> np.ndarray:
    """T_cg sum_{k} B_k sin(n_p k theta) (eq. 15), N m; theta (...) motor angles, rad."""
    k = np.arange(1, len(p.coefficients) + 1)
    return p.amplitude * (np.sin(p.poles * np.multiply.outer(theta, k)) @ np.asarray(p.coefficients))


def cogging_slope(p: CoggingParams, theta: np.ndarray) -> np.ndarray:
    """d tau_cg / d theta of eq. 15, N m/rad."""
    k = np.arange(1, len(p.coefficients) + 1)
    return p.amplitude * (np.cos(p.poles * np.multiply.outer(theta, k)) @ (p.poles * k * np.asarray(p.coefficients)))


@dataclass(frozen=True)
class Disturbances:
    """Motor disturbances that act on the plant; None switches one off."""

    friction: FrictionParams | None = None
    cogging: CoggingParams | None = None

    @classmethod
    def paper(cls) -> Disturbances:
        return cls(friction=FrictionParams(), cogging=CoggingParams())
