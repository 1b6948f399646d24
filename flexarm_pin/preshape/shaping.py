"""Pre-shaped motor torques of eq. 17 (a side input of the control stage).

parameters -> URDF -> Pinocchio model -> torques and controllers -> integrator -> results
                                              ^
                   rigid tau_0 + window x basis correction  (this module)

    tau_i(t) = tau_0i(t) + w(t) sum_{h=0..n_d} a_h^(i) p_h(t)          (eq. 17)

with the Welch window w of eq. 18.  Every basis has n_d + 1 functions on the
task interval [0, t_f] and the same interface; they differ in conditioning:

* ``monomial``: p_h = t^h, t in s (the paper's choice; its Tables 1-2 are these a_h).
  Badly conditioned: t^6 and t^7 are nearly parallel on [0, 1.25] s.
* ``legendre``: p_h = P_h(2 t / t_f - 1), the same span of polynomials,
  orthogonal on [0, t_f]; coefficients convert exactly to the monomial ones.
* ``bspline``: n_d + 1 clamped cubic B-splines on uniform knots over [0, t_f]
  (local support; not a polynomial, so no monomial coefficients).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import Legendre, Polynomial
from scipy.interpolate import BSpline

from flexarm_pin.errors import ConfigError

BASES = ("monomial", "legendre", "bspline")
SPLINE_ORDER = 3  # cubic B-splines


def _as_times(t) -> np.ndarray:
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if t.ndim != 1:
        raise ConfigError(f"t must have shape (K,), got {t.shape}")
    return t


def welch_window(t, *, t_f: float) -> np.ndarray:
    """Welch window w = 4 (t / t_f)(1 - t / t_f) on [0, t_f], zero outside (eq. 18).

    Parameters
    ----------
    t : array_like, shape (K,)
        Times, s.
    t_f : float
        Task time, s.

    Returns
    -------
    ndarray, shape (K,)
        Dimensionless window, 1 at t_f / 2.
    """
    r = _as_times(t) / t_f
    return np.where((r >= 0.0) & (r <= 1.0), 4.0 * r * (1.0 - r), 0.0)


@dataclass(frozen=True)
class Basis:
    """Interpolation functions p_h, h = 0..n_d, of eq. 17 on [0, t_f].

    Build one with ``make_basis``.  Subclasses define ``values``.
    """

    degree: int  # n_d: the basis has n_d + 1 functions
    t_f: float  # s, task time
    name = ""
    polynomial = False  # True: the corrections are polynomials in t, with coefficients in t^h

    def __post_init__(self) -> None:
        if isinstance(self.degree, bool) or not isinstance(self.degree, (int, np.integer)) or self.degree < 0:
            raise ConfigError(f"basis degree must be a non-negative integer, got {self.degree!r}")
        if isinstance(self.t_f, bool) or not isinstance(self.t_f, (int, float)) or not (math.isfinite(self.t_f) and self.t_f > 0):
            raise ConfigError(f"basis t_f must be a positive number of seconds, got {self.t_f!r}")

    @property
    def size(self) -> int:
        """Number of functions, n_d + 1."""
        return self.degree + 1

    def values(self, t) -> np.ndarray:
        """p_h(t), shape (K, n_d + 1), for times t (K,) in s."""
        raise NotImplementedError

    def correction(self, t, coefficients) -> np.ndarray:
        """Windowed correction w(t) sum_h a_h^(i) p_h(t) of eq. 17.

        Parameters
        ----------
        t : array_like, shape (K,)
            Times, s.
        coefficients : array_like, shape (N, n_d + 1)
            a_h^(i) per motor i, h lowest first, N m (per unit of p_h).

        Returns
        -------
        ndarray, shape (K, N)
            Torque correction, N m; zero outside [0, t_f].
        """
        a = self.check_coefficients(coefficients)
        t = _as_times(t)
        return welch_window(t, t_f=self.t_f)[:, None] * (self.values(t) @ a.T)

    def check_coefficients(self, coefficients) -> np.ndarray:
        """``coefficients`` as a finite float array (N, n_d + 1), or a ValueError naming the shape."""
        a = np.asarray(coefficients, dtype=float)
        if a.ndim != 2 or a.shape[1] != self.size:
            raise ValueError(f"coefficients must have shape (N, {self.size}) for a degree-{self.degree} basis, got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError("coefficients must be finite")
        return a

    def power_coefficients(self, coefficients) -> np.ndarray:
        """The same correction's coefficients in the paper's basis t^h (t in s), (N, n_d + 1)."""
        raise ConfigError(f"the {self.name} basis is not polynomial: it has no coefficients in t^h")


@dataclass(frozen=True)
class MonomialBasis(Basis):
    """p_h = t^h, t in s (the paper's eq. 17)."""

    name = "monomial"
    polynomial = True

    def values(self, t) -> np.ndarray:
        return _as_times(t)[:, None] ** np.arange(self.size)

    def power_coefficients(self, coefficients) -> np.ndarray:
        return self.check_coefficients(coefficients).copy()


@dataclass(frozen=True)
class LegendreBasis(Basis):
    """p_h = P_h(2 t / t_f - 1): Legendre polynomials mapped onto [0, t_f]."""

    name = "legendre"
    polynomial = True

    def values(self, t) -> np.ndarray:
        x = 2.0 * _as_times(t) / self.t_f - 1.0
        return np.polynomial.legendre.legvander(x, self.degree)

    def power_coefficients(self, coefficients) -> np.ndarray:
        a = self.check_coefficients(coefficients)
        out = np.zeros_like(a)
        for i, row in enumerate(a):
            c = Legendre(row, domain=[0.0, self.t_f]).convert(kind=Polynomial, domain=[-1.0, 1.0], window=[-1.0, 1.0]).coef
            out[i, : len(c)] = c
        return out


@dataclass(frozen=True)
class BSplineBasis(Basis):
    """n_d + 1 clamped cubic B-splines on uniform knots over [0, t_f] (n_d >= 3)."""

    name = "bspline"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.degree < SPLINE_ORDER:
            raise ConfigError(f"the bspline basis needs degree >= {SPLINE_ORDER} (n_d + 1 >= 4 splines), got {self.degree}")

    @property
    def knots(self) -> np.ndarray:
        """Clamped knot vector over [0, t_f], s: n_d + 1 + 4 knots."""
        inner = np.linspace(0.0, self.t_f, self.size - SPLINE_ORDER + 1)
        return np.concatenate([np.zeros(SPLINE_ORDER), inner, np.full(SPLINE_ORDER, self.t_f)])

    def values(self, t) -> np.ndarray:
        t = _as_times(t)
        inside = (t >= 0.0) & (t <= self.t_f)
        out = np.zeros((len(t), self.size))
        if np.any(inside):
            out[inside] = BSpline.design_matrix(t[inside], self.knots, SPLINE_ORDER).toarray()
        return out


_CLASSES = {cls.name: cls for cls in (MonomialBasis, LegendreBasis, BSplineBasis)}


def make_basis(name: str, *, degree: int, t_f: float) -> Basis:
    """The basis called ``name`` (one of ``BASES``) with n_d = ``degree`` on [0, t_f] (s)."""
    if name not in _CLASSES:
        raise ConfigError(f"basis must be one of {BASES}, got {name!r}")
    return _CLASSES[name](degree=degree, t_f=t_f)
