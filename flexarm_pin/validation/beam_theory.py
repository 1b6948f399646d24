"""Continuum references for a single uniform link: the yardstick of validation.

parameters -> URDF -> Pinocchio model -> ... ; this module stands beside that chain.

The lumped model (a Hencky bar chain) is checked against the continuous beam it
approximates.  Everything here is independent of the chain and of Pinocchio (numpy
and scipy only):

- small vibrations of a clamped-free Euler-Bernoulli beam with a tip body
  (`cantilever_modes`, `cantilever_frequencies`);
- large static deflection of an inextensible, unshearable cantilever (the elastica)
  under a dead tip force (`elastica_tip_force`, elliptic integrals or shooting) and
  under an end couple (`elastica_end_moment`, a circular arc).

Conventions: the beam is clamped at the origin along +x and bends in the x-y plane;
``s`` is the arclength from the clamp, ``theta(s)`` the angle of the tangent,
counter-clockwise from +x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Integral, Real

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq
from scipy.special import ellipeinc, ellipj, ellipkinc, ellipkm1

from flexarm_pin.errors import ConfigError

ELASTICA_METHODS = ("elliptic", "shooting")

# Grid of the root scan of the frequency equation, in beta L: geometric below 1 (the
# lowest roots crowd towards 0 under a heavy tip body), uniform above.
_SCAN_RATIO = 1.002
_SCAN_STEP = 0.002
_SCAN_CHUNK = 4.0  # extent of beta L scanned at a time while roots are missing
_ROOT_XTOL = 1e-14  # brentq's absolute tolerance on every root found here
_ROOT_RTOL = 4 * np.finfo(float).eps  # and its relative one, the smallest brentq accepts

_ODE_TOLERANCES = {"method": "DOP853", "rtol": 1e-12, "atol": 1e-14}


def _check_real(name: str, value, *, sign: str) -> float:
    """`value` as a float; `sign` is "any", "positive" or "non-negative"."""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ConfigError(f"{name} must be a real number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f"{name} must be finite, got {value!r}")
    if (sign == "positive" and value <= 0.0) or (sign == "non-negative" and value < 0.0):
        raise ConfigError(f"{name} must be {sign}, got {value!r}")
    return value


def _check_count(name: str, value, *, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise ConfigError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise ConfigError(f"{name} must be at least {minimum}, got {value!r}")
    return int(value)


# --------------------------------------------------------------------------------------
# Vibration of a cantilever with a tip body
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CantileverModes:
    """Lowest natural modes of a clamped-free beam with a tip body.

    Attributes
    ----------
    beta_L : ndarray, shape (count,)
        Roots beta L of the frequency equation, ascending, dimensionless.
    frequencies_hz : ndarray, shape (count,)
        Natural frequencies f = (beta L)^2 sqrt(EI / (m L^3)) / (2 pi), Hz.
    """

    beta_L: np.ndarray
    frequencies_hz: np.ndarray

    def __post_init__(self) -> None:
        for array in (self.beta_L, self.frequencies_hz):
            array.setflags(write=False)


def _frequency_equation(b: np.ndarray, alpha: float, j: float) -> np.ndarray:
    """Left side of the frequency equation of `cantilever_modes` over cosh b, b = beta L.

    The division keeps it of order one for large b without moving its roots.
    """
    decay = np.exp(-b)
    sech = 2.0 * decay / (1.0 + decay**2)  # no overflow, unlike 1 / cosh(b)
    tanh, c, s = np.tanh(b), np.cos(b), np.sin(b)
    return sech + c + alpha * b * (c * tanh - s) - j * b**3 * (c * tanh + s) + alpha * j * b**4 * (sech - c)


def _frequency_roots(alpha: float, j: float, count: int) -> list[float]:
    """At least ``count`` lowest roots b = beta L of the frequency equation, ascending (``cantilever_modes``'s Solution)."""

    def residual(b: float) -> float:
        return float(_frequency_equation(np.asarray(b), alpha, j))

    low = 0.5 * (1.0 / 12.0 + alpha / 3.0 + j) ** -0.25  # < 0.94
    n_geometric = math.ceil(math.log(1.0 / low) / math.log(_SCAN_RATIO))
    segment = np.append(low * _SCAN_RATIO ** np.arange(n_geometric), 1.0)
    roots: list[float] = []
    while len(roots) < count:
        values = _frequency_equation(segment, alpha, j)
        # A root on a grid point is kept once: as the left end of its interval.
        brackets = np.flatnonzero((values[:-1] == 0.0) | (values[:-1] * values[1:] < 0.0))
        roots += [brentq(residual, segment[i], segment[i + 1], xtol=_ROOT_XTOL, rtol=_ROOT_RTOL) for i in brackets]
        segment = segment[-1] + _SCAN_STEP * np.arange(round(_SCAN_CHUNK / _SCAN_STEP) + 1)
    return roots


def cantilever_modes(
    *,
    length: float,
    mass: float,
    EI: float,
    tip_mass: float = 0.0,
    tip_inertia: float = 0.0,
    count: int = 3,
) -> CantileverModes:
    """Natural modes of a uniform clamped-free Euler-Bernoulli beam with a tip body.

    Derivation. With mu = m / L the mass per length, harmonic motion
    w(x) cos(omega t) obeys EI w'''' = mu omega^2 w, so w is a combination of
    cosh, sinh, cos, sin of beta x with beta^4 = mu omega^2 / EI.  The clamp,
    w(0) = w'(0) = 0, leaves w = A (cosh - cos)(beta x) + B (sinh - sin)(beta x).
    The tip body (point mass M_t, rotary inertia J_t about the tip) gives, from
    Hamilton's principle,

        EI w''(L)  =  omega^2 J_t w'(L)     (moment balance of the tip body),
        EI w'''(L) = -omega^2 M_t w(L)      (force balance of the tip body).

    With b = beta L, alpha = M_t / m and j = J_t / (m L^2) (so that
    omega^2 M_t / (EI beta^3) = alpha b and omega^2 J_t / (EI beta) = j b^3),
    a non-zero (A, B) exists if and only if

        1 + cosh b cos b + alpha b (cos b sinh b - sin b cosh b)
          - j b^3 (cos b sinh b + sin b cosh b) + alpha j b^4 (1 - cosh b cos b) = 0.

    Without a tip body this is 1 + cosh b cos b = 0 (b = 1.8751, 4.6941, 7.8548, ...).

    Solution. The equation, divided by cosh b, is sampled on a fine grid in b
    (geometric, ratio 1.002, below b = 1; step 0.002 above) starting below a
    rigorous lower bound of the first root, the trace (Dunkerley) bound
    1 / b_1^4 <= 1/12 + alpha / 3 + j; every sign change is refined with `brentq`.

    Parameters
    ----------
    length : float
        Beam length L, m; positive.
    mass : float
        Total beam mass m, kg; positive.
    EI : float
        Bending stiffness, N m^2; positive.
    tip_mass : float, optional
        Point mass M_t at the free end, kg; non-negative.
    tip_inertia : float, optional
        Rotary inertia J_t of the tip body about the free end, kg m^2; non-negative.
    count : int, optional
        Number of modes, at least 1.

    Returns
    -------
    CantileverModes
        ``beta_L`` and ``frequencies_hz``, each of shape (count,), ascending.

    Raises
    ------
    ConfigError (a ValueError)
        If an argument is not finite or out of range; the message names it.
    """
    length = _check_real("length", length, sign="positive")
    mass = _check_real("mass", mass, sign="positive")
    EI = _check_real("EI", EI, sign="positive")
    tip_mass = _check_real("tip_mass", tip_mass, sign="non-negative")
    tip_inertia = _check_real("tip_inertia", tip_inertia, sign="non-negative")
    count = _check_count("count", count, minimum=1)

    alpha = tip_mass / mass
    j = tip_inertia / (mass * length**2)
    beta_L = np.array(_frequency_roots(alpha, j, count)[:count])
    frequencies_hz = beta_L**2 * math.sqrt(EI / (mass * length**3)) / (2.0 * math.pi)
    return CantileverModes(beta_L=beta_L, frequencies_hz=frequencies_hz)


def cantilever_frequencies(
    *,
    length: float,
    mass: float,
    EI: float,
    tip_mass: float = 0.0,
    tip_inertia: float = 0.0,
    count: int = 3,
) -> np.ndarray:
    """Lowest natural frequencies of a clamped-free beam with a tip body, Hz.

    Same arguments and model as `cantilever_modes`, which also gives beta L.

    Returns
    -------
    ndarray, shape (count,)
        Natural frequencies, Hz, ascending.
    """
    return cantilever_modes(
        length=length, mass=mass, EI=EI, tip_mass=tip_mass, tip_inertia=tip_inertia, count=count
    ).frequencies_hz


# --------------------------------------------------------------------------------------
# Large static deflection: the elastica
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ElasticaResult:
    """Deformed shape of a cantilever clamped at the origin along +x.

    Attributes
    ----------
    s : ndarray, shape (K,)
        Arclength samples from the clamp (0) to the tip (L), m.
    xy : ndarray, shape (K, 2)
        Position (x, y) of the centre line at ``s``, m.
    theta : ndarray, shape (K,)
        Tangent angle at ``s``, rad, counter-clockwise from +x (not wrapped).
    """

    s: np.ndarray
    xy: np.ndarray
    theta: np.ndarray

    def __post_init__(self) -> None:
        for array in (self.s, self.xy, self.theta):
            array.setflags(write=False)

    @property
    def tip(self) -> np.ndarray:
        """(x, y) of the free end, m, shape (2,)."""
        return self.xy[-1]

    @property
    def tip_rotation(self) -> float:
        """Tangent angle at the free end, rad."""
        return float(self.theta[-1])


def _elastica_elliptic(load: float, angle: float, s: np.ndarray):
    """Principal elastica of unit length, dimensionless load, angle in (-pi, 0).

    With phi = theta - angle, the beam obeys phi'' = load sin(phi),
    phi(0) = -angle, phi'(1) = 0.  Writing psi = pi - phi and
    sin(psi / 2) = p sin(u), m = p^2, the arclength is
    sqrt(load) s = F(u, m) - F(u0, m), with sin(u0) = sin(psi0 / 2) / p and
    u = pi/2 at the tip: sqrt(load) = K(m) - F(u0, m) fixes m.  Along the force
    (unit vector e_F) and across it (e_F turned by +90 degrees) the centre line is

        xi  = s - (2 / k) (E(u, m) - E(u0, m)),
        eta = (2 p / k) (cos u0 - cos u),          k = sqrt(load).
    """
    k = math.sqrt(load)
    sin_half0 = math.sin(0.5 * (math.pi + angle))  # sin(psi0 / 2), in (0, 1)

    def amplitude0(m1: float) -> float:
        return math.asin(min(1.0, sin_half0 / math.sqrt(1.0 - m1)))

    def mismatch(log_m1: float) -> float:
        m1 = math.exp(log_m1)
        return float(ellipkm1(m1) - ellipkinc(amplitude0(m1), 1.0 - m1)) - k

    # m1 = 1 - m lies in (0, cos^2(psi0 / 2)); at the upper end the beam is straight
    # (mismatch -k), and K(m) ~ log(4 / sqrt(m1)) grows without bound as m1 -> 0.
    high = 2.0 * math.log(math.cos(0.5 * (math.pi + angle)))
    low = min(high, math.log(16.0) - 2.0 * (k + math.atanh(sin_half0) + 1.0))
    while mismatch(low) <= 0.0:
        low -= 2.0
    m1 = math.exp(brentq(mismatch, low, high, xtol=_ROOT_XTOL, rtol=_ROOT_RTOL))
    m, p = 1.0 - m1, math.sqrt(1.0 - m1)
    u0 = amplitude0(m1)

    sn, cn, dn, u = ellipj(ellipkinc(u0, m) + k * s, m)
    xi = s - (2.0 / k) * (ellipeinc(u, m) - ellipeinc(u0, m))
    eta = (2.0 * p / k) * (math.cos(u0) - cn)
    # psi / 2 from its sine p sn and cosine dn: well conditioned as psi -> pi.
    theta = math.pi + angle - 2.0 * np.arctan2(p * sn, dn)
    ca, sa = math.cos(angle), math.sin(angle)
    return np.column_stack((ca * xi - sa * eta, sa * xi + ca * eta)), theta


def _elastica_shooting(load: float, angle: float, s: np.ndarray):
    """Principal elastica of unit length by shooting on the clamp curvature.

    theta' = kappa, kappa' = load sin(theta - angle), theta(0) = 0, kappa(1) = 0,
    angle in (-pi, 0).  On the principal branch theta decreases monotonically from
    0 towards the force direction and kappa rises from kappa(0) < 0 to its first
    zero exactly at the tip; kappa(0) lies in (-2 sqrt(load) sin(-angle / 2), 0),
    the lower end being the separatrix that tends to theta = angle.  Counting only
    the first zero of kappa keeps the residual single-rooted on that interval,
    whereas kappa(1) alone also vanishes on looped (non-principal) equilibria.
    """

    def bending(_s, z):  # z = (theta, kappa)
        return (z[1], load * np.sin(z[0] - angle))

    def shape(_s, z):  # z = (theta, kappa, x, y)
        return (z[1], load * np.sin(z[0] - angle), np.cos(z[0]), np.sin(z[0]))

    def straightened(_s, z):
        return z[1]

    straightened.terminal = True  # type: ignore[attr-defined]  # solve_ivp reads its events' attributes
    straightened.direction = 1.0  # type: ignore[attr-defined]

    def residual(kappa0: float) -> float:
        sol = solve_ivp(bending, (0.0, 1.0), (0.0, kappa0), events=straightened, **_ODE_TOLERANCES)
        if sol.status == 1:  # kappa reached zero before the tip: clamp curvature too small
            return load * (1.0 - float(sol.t_events[0][0]))
        return float(sol.y[1, -1])

    # kappa0 = 0 is the upper end: scipy counts the event at s = 0 (kappa starts at 0
    # and rises), so the residual there is +load.
    separatrix = -2.0 * math.sqrt(load) * math.sin(-0.5 * angle)
    kappa0 = brentq(residual, separatrix, 0.0, xtol=_ROOT_XTOL, rtol=_ROOT_RTOL)
    sol = solve_ivp(shape, (0.0, 1.0), (0.0, kappa0, 0.0, 0.0), t_eval=s, **_ODE_TOLERANCES)
    return sol.y[2:].T, sol.y[0]


def _principal_elastica(load: float, angle: float, method: str, s: np.ndarray):
    """(xy, theta) of ``elastica_tip_force`` in units of L at the arclengths s / L, for P L^2 / EI = ``load``."""
    if load == 0.0 or angle == 0.0:  # unloaded, or pulled along its axis: stays straight
        return np.column_stack((s, np.zeros_like(s))), np.zeros_like(s)
    # Solve with the force pointing below the beam; mirror about the x axis for a > 0.
    mirror = 1.0 if angle < 0.0 else -1.0
    solver = _elastica_elliptic if method == "elliptic" else _elastica_shooting
    xy, theta = solver(load, mirror * angle, s)
    return xy * (1.0, mirror), theta * mirror


def elastica_tip_force(
    *,
    length: float,
    EI: float,
    force: float,
    angle: float = -math.pi / 2,
    method: str = "elliptic",
    samples: int = 101,
) -> ElasticaResult:
    """Large deflection of a cantilever under a dead tip force (inextensible elastica).

    The beam is clamped at the origin along +x.  A force of magnitude P and fixed
    direction (cos a, sin a) acts at the tip.  The bending moment at s is
    EI theta'(s) = ((r(L) - r(s)) x F)_z, so

        EI theta'' = P sin(theta - a),     theta(0) = 0,   theta'(L) = 0,

    (for a = -pi/2, theta'' = (P / EI) cos theta > 0 and theta' = -P (L - s) / EI in
    the linear limit: the beam bends down).  The principal equilibrium, on which
    theta goes monotonically from 0 towards a, is returned; for large loads there
    are also looped equilibria, which are not.  Small loads give the linear result
    tip deflection P L^3 / (3 EI) across the beam.

    Parameters
    ----------
    length : float
        Beam length L, m; positive.
    EI : float
        Bending stiffness, N m^2; positive.
    force : float
        Magnitude P of the tip force, N; non-negative.
    angle : float, optional
        Direction a of the force, rad from +x, in the open interval (-pi, pi).
        The default -pi/2 is perpendicular to the undeformed beam, along -y.
        a = +-pi (pure axial compression, Euler buckling) is excluded: it has no
        unique equilibrium.
    method : {"elliptic", "shooting"}, optional
        ``"elliptic"``: closed form in incomplete elliptic integrals (the modulus
        from `brentq`).  ``"shooting"``: `solve_ivp` (DOP853, rtol 1e-12) on the ODE
        above with `brentq` on theta'(0); intended for P L^2 / EI up to a few tens
        (the principal solution nears a separatrix, where shooting loses digits as
        exp(sqrt(P L^2 / EI))).  The two agree to about 1e-10 L.  The elliptic
        form loses relative accuracy as the force nears the beam axis in tension
        (m -> 1 as angle -> 0): about 1e-8 relative at |angle| = 1e-3 rad, growing
        like 1 / angle^2; shooting does not.
    samples : int, optional
        Number K of arclength samples, evenly spaced from 0 to L, at least 2.

    Returns
    -------
    ElasticaResult
        Shape sampled at K points; ``tip`` (m) and ``tip_rotation`` (rad).

    Raises
    ------
    ConfigError (a ValueError)
        If an argument is not finite or out of range; the message names it.

    References
    ----------
    K. E. Bisshopp and D. C. Drucker, "Large deflection of cantilever beams",
    Quarterly of Applied Mathematics 3 (1945) 272-275: the elliptic solution for
    a = -pi/2 and its table of tip displacements.
    """
    length = _check_real("length", length, sign="positive")
    EI = _check_real("EI", EI, sign="positive")
    force = _check_real("force", force, sign="non-negative")
    angle = _check_real("angle", angle, sign="any")
    if not -math.pi < angle < math.pi:
        raise ConfigError(f"angle must lie in the open interval (-pi, pi), got {angle!r}")
    if method not in ELASTICA_METHODS:
        raise ConfigError(f"method must be one of {ELASTICA_METHODS}, got {method!r}")
    samples = _check_count("samples", samples, minimum=2)

    s = np.linspace(0.0, 1.0, samples)
    xy, theta = _principal_elastica(force * length**2 / EI, angle, method, s)
    return ElasticaResult(s=length * s, xy=length * xy, theta=theta)


def elastica_end_moment(*, length: float, EI: float, moment: float, samples: int = 101) -> ElasticaResult:
    """Large deflection of a cantilever under an end couple: a circular arc.

    The bending moment is M everywhere, so the curvature is M / EI and
    theta(s) = M s / EI, x(s) = sin(theta) EI / M, y(s) = (1 - cos(theta)) EI / M,
    for any M (a half circle at M = pi EI / L, tip at (0, 2 L / pi); a full circle
    at M = 2 pi EI / L, tip back at the clamp).  Evaluated without cancellation
    as M -> 0.

    Parameters
    ----------
    length : float
        Beam length L, m; positive.
    EI : float
        Bending stiffness, N m^2; positive.
    moment : float
        End couple M, N m, counter-clockwise positive (bends towards +y).
    samples : int, optional
        Number K of arclength samples, evenly spaced from 0 to L, at least 2.

    Returns
    -------
    ElasticaResult
        Shape sampled at K points; ``tip`` (m) and ``tip_rotation`` = M L / EI (rad).

    Raises
    ------
    ConfigError (a ValueError)
        If an argument is not finite or out of range; the message names it.
    """
    length = _check_real("length", length, sign="positive")
    EI = _check_real("EI", EI, sign="positive")
    moment = _check_real("moment", moment, sign="any")
    samples = _check_count("samples", samples, minimum=2)

    s = np.linspace(0.0, length, samples)
    theta = moment / EI * s
    # sin(t) / c = s sinc(t), (1 - cos t) / c = s (t / 2) sinc(t / 2)^2, with t = c s.
    x = s * np.sinc(theta / np.pi)
    y = s * 0.5 * theta * np.sinc(0.5 * theta / np.pi) ** 2
    return ElasticaResult(s=s, xy=np.column_stack((x, y)), theta=theta)
