"""Classical input shapers designed from the arm's modes (beside ``shaping``'s optimal pre-shaping).

modes / linear model -> (this module) impulse sequences -> shaped references -> controllers

An input shaper is a train of impulses A_i at times t_i (sum A_i = 1); a command
convolved with it excites a mode of frequency omega_n and damping ratio zeta with the
residual vibration (Singer and Seering 1990, eq. 5)

    V = exp(-zeta omega_n t_n) sqrt(C^2 + S^2),
    C = sum A_i exp(zeta omega_n t_i) cos(omega_d t_i),  S = sum A_i exp(zeta omega_n t_i) sin(omega_d t_i),

relative to the unshaped command given at the last impulse t_n (so that the
mode's own decay over the delay does not count), omega_d = omega_n sqrt(1 - zeta^2).  With
K = exp(-zeta pi / sqrt(1 - zeta^2)) and the damped period T_d = 2 pi / omega_d:

* ZV: [1, K] / (1 + K) at [0, T_d / 2]: V = 0 at the design mode;
* ZVD: [1, 2K, K^2] / (1 + K)^2 at [0, T_d / 2, T_d]: also dV/domega = 0 there;
* EI (extra-insensitive, Singhose, Seering and Singer 1994): three impulses with
  V = V_tol (5 % by default) at the design mode, dV/domega = 0 there, and V = 0 at one
  frequency on either side: a wider band below V_tol for the same delay as ZVD.
  Undamped it is [(1 + V_tol)/4, (1 - V_tol)/2, (1 + V_tol)/4] at [0, T/2, T]; damped,
  the seven conditions (sum A = 1, C = S = 0 at the two zeros, V and dV/domega at the
  design mode) are solved from that start with ``scipy.optimize.fsolve``.

Several modes: convolve their shapers (``Shaper.convolve``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.optimize

from flexarm_pin.errors import ConfigError

SHAPERS = ("zv", "zvd", "ei")
EI_TOLERANCE = 0.05  # V_tol of the EI shaper: 5 % residual vibration at the design mode
EI_ZETA_STEP = 0.02  # continuation step in zeta of the damped EI design


def _check_mode(frequency_hz: float, zeta: float) -> tuple[float, float]:
    if not (np.isfinite(frequency_hz) and frequency_hz > 0):
        raise ConfigError(f"shaper frequency must be positive and finite (Hz), got {frequency_hz!r}")
    if not (np.isfinite(zeta) and 0 <= zeta < 1):
        raise ConfigError(f"shaper damping ratio must be in [0, 1), got {zeta!r}")
    return 2 * np.pi * float(frequency_hz), float(zeta)


@dataclass(frozen=True)
class Shaper:
    """Impulse train: amplitudes A_i (sum 1) at times t_i (s, ascending from 0)."""

    amplitudes: tuple[float, ...]
    times: tuple[float, ...]
    name: str = "shaper"

    def __post_init__(self) -> None:
        a, t = np.asarray(self.amplitudes, dtype=float), np.asarray(self.times, dtype=float)
        if a.ndim != 1 or a.shape != t.shape or a.size < 1:
            raise ConfigError("a shaper needs as many amplitudes as times, at least one")
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(t))) or t[0] != 0 or np.any(np.diff(t) < 0):
            raise ConfigError("shaper times must be finite, ascending and start at 0")
        if abs(a.sum() - 1.0) > 1e-9:
            raise ConfigError(f"shaper amplitudes must sum to 1, got {a.sum()!r}")
        object.__setattr__(self, "amplitudes", tuple(a.tolist()))
        object.__setattr__(self, "times", tuple(t.tolist()))

    @property
    def duration(self) -> float:
        """The delay the shaper adds to a move, s (its last impulse time)."""
        return self.times[-1]

    def convolve(self, other: Shaper) -> Shaper:
        """The shaper of both in series (e.g. one per mode)."""
        a = np.multiply.outer(self.amplitudes, other.amplitudes).ravel()
        t = np.add.outer(self.times, other.times).ravel()
        order = np.argsort(t, kind="stable")
        return Shaper(tuple(a[order]), tuple(t[order]), f"{self.name}*{other.name}")

    def apply(self, t, x) -> np.ndarray:
        """sum_i A_i x(t - t_i) on the grid t (s); x (K, ...) is held at x[0] before t[0].

        Linear interpolation between samples.  A move that ends before t[-1] - duration
        ends shaped within the grid.
        """
        t = np.asarray(t, dtype=float)
        x = np.asarray(x, dtype=float)
        flat = x.reshape(len(t), -1)
        out = np.zeros_like(flat)
        for a, ti in zip(self.amplitudes, self.times, strict=True):
            out += a * np.column_stack([np.interp(t - ti, t, col) for col in flat.T])
        return out.reshape(x.shape)

    def residual_vibration(self, frequency_hz, zeta: float) -> np.ndarray:
        """V of the module docstring at each frequency (Hz), for a mode of damping ratio zeta."""
        omega = 2 * np.pi * np.asarray(frequency_hz, dtype=float)
        return _vibration(np.asarray(self.amplitudes), np.asarray(self.times), omega, zeta)


def _vibration(a: np.ndarray, t: np.ndarray, omega, zeta: float) -> np.ndarray:
    omega = np.asarray(omega, dtype=float)[..., None]
    wd = omega * np.sqrt(1 - zeta**2)
    decay = np.exp(zeta * omega * t)
    c = np.sum(a * decay * np.cos(wd * t), axis=-1)
    s = np.sum(a * decay * np.sin(wd * t), axis=-1)
    return np.exp(-zeta * omega[..., 0] * t[-1]) * np.hypot(c, s)


def zv(frequency_hz: float, zeta: float = 0.0) -> Shaper:
    """Zero-vibration shaper of one mode (frequency in Hz, damping ratio zeta)."""
    omega, zeta = _check_mode(frequency_hz, zeta)
    K = np.exp(-zeta * np.pi / np.sqrt(1 - zeta**2))
    half = np.pi / (omega * np.sqrt(1 - zeta**2))
    return Shaper((1 / (1 + K), K / (1 + K)), (0.0, half), "ZV")


def zvd(frequency_hz: float, zeta: float = 0.0) -> Shaper:
    """Zero-vibration-and-derivative shaper of one mode."""
    omega, zeta = _check_mode(frequency_hz, zeta)
    K = np.exp(-zeta * np.pi / np.sqrt(1 - zeta**2))
    half = np.pi / (omega * np.sqrt(1 - zeta**2))
    return Shaper(tuple(np.array([1, 2 * K, K**2]) / (1 + K) ** 2), (0.0, half, 2 * half), "ZVD")


def ei(frequency_hz: float, zeta: float = 0.0, *, tolerance: float = EI_TOLERANCE) -> Shaper:
    """Extra-insensitive shaper of one mode: V = ``tolerance`` at the mode, zero on either side."""
    omega, zeta = _check_mode(frequency_hz, zeta)
    if not (np.isfinite(tolerance) and 0 < tolerance < 1):
        raise ConfigError(f"EI tolerance must be in (0, 1), got {tolerance!r}")
    v = tolerance
    period = 2 * np.pi / omega
    if zeta == 0.0:
        return Shaper(((1 + v) / 4, (1 - v) / 2, (1 + v) / 4), (0.0, period / 2, period), "EI")
    # V depends on omega t only: solve for a 1 Hz mode (times in periods), then scale.
    # Start: the undamped form, whose zeros sit where cos(pi r) = -(1 - V)/(1 + V), r = omega / omega_n.
    x = np.arccos(-(1 - v) / (1 + v)) / np.pi
    start = np.array([(1 + v) / 4, (1 - v) / 2, 0.5, 1.0, x, 2 - x])
    unit = 2 * np.pi

    def conditions(p, zeta):
        a1, a2, t2, t3, r_lo, r_hi = p
        a = np.array([a1, a2, 1 - a1 - a2])
        t = np.array([0.0, t2, t3])
        rows = []
        for r in (r_lo, r_hi):  # V = 0: both sums vanish
            w = r * unit
            wd, decay = w * np.sqrt(1 - zeta**2), np.exp(zeta * w * t)
            rows += [np.sum(a * decay * np.cos(wd * t)), np.sum(a * decay * np.sin(wd * t))]
        h = 1e-6 * unit
        rows.append(_vibration(a, t, unit, zeta) - v)
        rows.append((_vibration(a, t, unit + h, zeta) - _vibration(a, t, unit - h, zeta)) / (2 * h) * unit)
        return rows

    # continuation in zeta from the undamped solution (fsolve alone fails for some zeta > 0.15)
    solution = start
    for z in np.linspace(0.0, zeta, int(np.ceil(zeta / EI_ZETA_STEP)) + 1)[1:]:
        solution = scipy.optimize.fsolve(conditions, solution, args=(z,), xtol=1e-12, full_output=True)[0]
    a1, a2, t2, t3 = solution[:4]
    # fsolve may stop "without progress" at round-off: judge the conditions themselves
    if np.max(np.abs(conditions(solution, zeta))) > 1e-9 or not 0 < t2 < t3 or min(a1, a2, 1 - a1 - a2) <= 0:
        raise ConfigError(f"no EI shaper found for zeta = {zeta:g} (V_tol = {v:g})")
    return Shaper((a1, a2, 1 - a1 - a2), (0.0, t2 * period, t3 * period), "EI")


def make_shaper(name: str, frequency_hz: float, zeta: float = 0.0) -> Shaper:
    """``"zv"``, ``"zvd"`` or ``"ei"`` for one mode."""
    makers = {"zv": zv, "zvd": zvd, "ei": ei}
    if name not in makers:
        raise ConfigError(f"shaper must be one of {SHAPERS}, got {name!r}")
    return makers[name](frequency_hz, zeta)
