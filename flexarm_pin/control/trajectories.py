"""Desired motions of the paper's two test cases (section 3, eqs. 20-22).

parameters -> URDF -> Pinocchio model -> torques -> integrator -> results
                                           ^
                        desired paths -----+  (this module)

A side input of the data flow, pure numpy: the desired joint path
(``joint_desired``) feeds the rigid inverse dynamics that gives tau_0 (eq. 17)
and the reference of the PD loop (eq. 19); the desired link ends
(``ends_desired``) are the x_d of the cost J (eq. 16).

The tip runs along a path p(s) under the Peisekah time law s(t) (eq. 21), then
holds its end point for ``extension`` seconds.  Both paper paths are written
through u = s / A_d in [0, 1]:

    linear (eq. 20):    p = ((l1 + l2)(1 - u), l1 u),    A_d = sqrt(l1^2 + (l1 + l2)^2) m
    parabolic (eq. 22): p = ((l1 + l2)(1 - u), l1 u^2),  A_d = 1 (s dimensionless)

The joint path is the 2R rigid inverse kinematics of p(s(t)), with exact
derivatives.  It starts in the unfolded singular configuration (theta_2 = 0);
see ``joint_desired`` for how that is handled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexarm_pin.errors import ConfigError
from flexarm_pin.model.params import ArmParams, check_real

DEFAULT_T_F = {"linear": 1.0, "parabolic": 1.25}  # s, the paper's task time of each path kind
DEFAULT_EXTENSION = 0.5  # s, time past t_f with the end point held
KINDS = tuple(DEFAULT_T_F)

# |sin theta_2| below which the joint rates take their limit 0.  Near t = 0,
# theta_2 ~ k t^2.5, so dtheta_2 ~ theta_2^0.6 and ddtheta_2 ~ theta_2^0.2: at
# theta_2 = 1e-100 both are ~1e-20 of their peak values, and above it every
# intermediate of the Jacobian solve is a normal float (no underflow).
_SIN_FLOOR = 1e-100


def peisekah(t, *, t_f: float, amplitude: float):
    """Peisekah polydyne time law and its first three time derivatives (eq. 21).

    s = A (126 r^5 - 420 r^6 + 540 r^7 - 315 r^8 + 70 r^9), r = t / t_f, with
    s = 0 for t < 0 and s = A for t > t_f.  Its derivatives up to the fourth
    vanish at both ends, so the clamped law is C^4 in t.

    Parameters
    ----------
    t : array_like, any shape
        Times, s.
    t_f : float
        Task time, s (> 0).
    amplitude : float
        A_d, the final value of s (units of s).

    Returns
    -------
    s, ds, dds, ddds : ndarray, shaped like ``t``
        s and its time derivatives (units of s per s^k).
    """
    check_real("peisekah", "t_f", t_f, positive=True)
    check_real("peisekah", "amplitude", amplitude, positive=None)
    r = np.clip(np.asarray(t, dtype=float) / t_f, 0.0, 1.0)
    q = 1.0 - r
    # Factored derivatives vanish at r = 0 and r = 1, so clamping r holds the law flat outside.
    s = amplitude * r**5 * (126.0 + r * (-420.0 + r * (540.0 + r * (-315.0 + 70.0 * r))))
    ds = amplitude / t_f * 630.0 * r**4 * q**4
    dds = amplitude / t_f**2 * 2520.0 * r**3 * q**3 * (1.0 - 2.0 * r)
    ddds = amplitude / t_f**3 * 2520.0 * r**2 * q**2 * (3.0 * (1.0 - 2.0 * r) ** 2 - 2.0 * r * q)
    return s, ds, dds, ddds


@dataclass(frozen=True)
class TipPath:
    """A desired tip path p(s) of a 2R arm under the Peisekah law (eqs. 20-22).

    The tip starts at full reach (l1 + l2, 0), the arm unfolded along +x, and
    ends at (0, l1) at t_f, where it is held for ``extension`` seconds.

    ``elbow`` picks the inverse-kinematics branch, fixed along the whole path
    (it cannot switch: the only singular point is the unfolded start): +1 gives
    theta_2 >= 0, link 2 turned counter-clockwise from link 1, the elbow on the
    clockwise side of the base-tip line; for the paper's arm (l1 = l2 = 0.5 m)
    the elbow ends at (0.433, 0.25) m in the linear case.  -1 is the mirror
    branch (theta_2 <= 0; elbow ends at (-0.433, 0.25) m).

    Build it with ``linear_path`` or ``parabolic_path``.
    """

    kind: str  # "linear" (eq. 20) or "parabolic" (eq. 22)
    l1: float  # m, length of link 1
    l2: float  # m, length of link 2
    t_f: float  # s, task time of the Peisekah law
    extension: float = 0.5  # s, time past t_f with the end point held
    elbow: int = 1  # +1: theta_2 >= 0, -1: theta_2 <= 0

    def __post_init__(self) -> None:
        owner = "TipPath"
        if self.kind not in KINDS:
            raise ConfigError(f"{owner}.kind must be one of {KINDS}, got {self.kind!r}")
        for name in ("l1", "l2", "t_f"):
            check_real(owner, name, getattr(self, name), positive=True)
        check_real(owner, "extension", self.extension, positive=False)
        is_int = isinstance(self.elbow, (int, np.integer)) and not isinstance(self.elbow, bool)
        if not is_int or self.elbow not in (1, -1):
            raise ConfigError(f"{owner}.elbow must be +1 or -1, got {self.elbow!r}")
        r_min = self._closest_approach()
        if r_min <= abs(self.l1 - self.l2):
            raise ConfigError(
                f"{owner}.l1/l2 put part of the path out of reach: closest tip distance "
                f"{r_min:.6g} m <= |l1 - l2| = {abs(self.l1 - self.l2):.6g} m"
            )

    @property
    def amplitude(self) -> float:
        """A_d, the final value of s: m for the linear path, 1 for the parabola (eqs. 20-22)."""
        if self.kind == "linear":
            return math.hypot(self.l1, self.l1 + self.l2)
        return 1.0

    @property
    def duration(self) -> float:
        """t_f + extension, s: the span simulated and integrated in the cost."""
        return self.t_f + self.extension

    def _height(self, u: np.ndarray):
        """y / l1 as a function of u = s / A_d, and its first two u-derivatives."""
        if self.kind == "linear":
            return u, np.ones_like(u), np.zeros_like(u)
        return u**2, 2.0 * u, np.full_like(u, 2.0)

    def tip_of_s(self, s):
        """Tip position on the path and its first two s-derivatives.

        Parameters
        ----------
        s : array_like, shape (K,)
            Path parameter, in [0, A_d] (units of ``amplitude``).

        Returns
        -------
        p, dp_ds, d2p_ds2 : ndarray, shape (K, 2)
            (x, y) of the tip, m, and its derivatives with respect to s.
        """
        reach, a = self.l1 + self.l2, self.amplitude
        u = np.asarray(s, dtype=float) / a
        h, h_u, h_uu = self._height(u)
        p = np.stack([reach * (1.0 - u), self.l1 * h], axis=1)
        dp_ds = np.stack([np.full_like(u, -reach / a), self.l1 * h_u / a], axis=1)
        d2p_ds2 = np.stack([np.zeros_like(u), self.l1 * h_uu / a**2], axis=1)
        return p, dp_ds, d2p_ds2

    def _reach_deficit(self, s: np.ndarray) -> np.ndarray:
        """(l1 + l2)^2 - |p|^2, m^2, (K,), free of cancellation as s -> 0.

        With x = L (1 - u): L^2 - x^2 = L^2 u (2 - u), so the deficit is
        L^2 u (2 - u) - y^2, both terms exact in u.
        """
        reach = self.l1 + self.l2
        u = s / self.amplitude
        return reach**2 * u * (2.0 - u) - (self.l1 * self._height(u)[0]) ** 2

    def _closest_approach(self) -> float:
        """Smallest distance of the path from the base, m (the inner workspace bound is |l1 - l2|)."""
        reach = self.l1 + self.l2
        if self.kind == "linear":
            # The foot of the perpendicular from the base lies inside the segment.
            return reach * self.l1 / math.hypot(reach, self.l1)
        # d|p|^2/du = 0 <=> 2 l1^2 u^3 + L^2 u - L^2 = 0: increasing cubic, one real root, in (0, 1).
        roots = np.roots([2.0 * self.l1**2, 0.0, reach**2, -(reach**2)])
        u = roots[np.argmin(np.abs(roots.imag))].real
        return math.hypot(reach * (1.0 - u), self.l1 * u**2)

    def ends_desired(self, t) -> np.ndarray:
        """Desired link ends at times t, (K, 2, 2), m: ``ends_desired(self, t)`` (what a run's results keep)."""
        return ends_desired(self, t)


def two_link_lengths(arm, *, where: str = "") -> tuple[float, float]:
    """(l1, l2), m, of a two-link arm: an ``ArmParams`` (its links' lengths) or an ``ArmModel`` (``link_lengths``).

    A ConfigError, prefixed with ``where`` if given, for any other number of links.
    """
    lengths = tuple(link.length for link in arm.links) if isinstance(arm, ArmParams) else tuple(arm.link_lengths)
    if len(lengths) != 2:
        prefix = f"{where}: " if where else ""
        raise ConfigError(f"{prefix}the paths of eqs. 20-22 need a two-link arm, got {len(lengths)} links")
    return lengths[0], lengths[1]


def _for_arm(make):
    """``make.for_arm(arm, **kw)``: the path on an arm's two link lengths (``two_link_lengths``)."""

    def for_arm(arm, **kw) -> TipPath:
        return make(*two_link_lengths(arm), **kw)

    for_arm.__doc__ = f"``{make.__name__}`` on the two link lengths of ``arm`` (an ``ArmModel``); keywords as there."
    make.for_arm = for_arm
    return make


@_for_arm
def linear_path(
    l1: float, l2: float, *, t_f: float = DEFAULT_T_F["linear"], extension: float = DEFAULT_EXTENSION, elbow: int = 1
) -> TipPath:
    """Straight tip path from (l1 + l2, 0) to (0, l1) (eq. 20), A_d = sqrt(l1^2 + (l1 + l2)^2).

    Lengths in m, times in s; ``elbow`` as in ``TipPath``.
    """
    return TipPath(kind="linear", l1=l1, l2=l2, t_f=t_f, extension=extension, elbow=elbow)


@_for_arm
def parabolic_path(
    l1: float, l2: float, *, t_f: float = DEFAULT_T_F["parabolic"], extension: float = DEFAULT_EXTENSION, elbow: int = 1
) -> TipPath:
    """Parabolic tip path x = (l1 + l2)(1 - s), y = l1 s^2 (eq. 22), A_d = 1.

    Lengths in m, times in s; ``elbow`` as in ``TipPath``.
    """
    return TipPath(kind="parabolic", l1=l1, l2=l2, t_f=t_f, extension=extension, elbow=elbow)


PATHS = {"linear": linear_path, "parabolic": parabolic_path}  # kind -> (l1, l2, *, t_f, extension, elbow) -> TipPath


def make_path(
    kind: str, arm, *, t_f: float | None = None, extension: float = DEFAULT_EXTENSION, elbow: int = 1, where: str = ""
) -> TipPath:
    """The desired tip path of ``kind`` (``PATHS``: eq. 20 or 22) on a two-link arm (``two_link_lengths``).

    ``t_f`` (s) defaults to the kind's ``DEFAULT_T_F``; ``extension`` (s) is the time past
    t_f with the end point held; ``where`` prefixes the error of an arm without two links.
    """
    if kind not in PATHS:
        raise ConfigError(f"path kind must be one of {KINDS}, got {kind!r}")
    t_f = DEFAULT_T_F[kind] if t_f is None else t_f
    return PATHS[kind](*two_link_lengths(arm, where=where), t_f=t_f, extension=extension, elbow=elbow)


def _as_times(t) -> np.ndarray:
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if t.ndim != 1:
        raise ConfigError(f"t must have shape (K,), got {t.shape}")
    return t


def _tip_and_deficit(path: TipPath, t):
    t = _as_times(t)
    s, ds, dds, _ = peisekah(t, t_f=path.t_f, amplitude=path.amplitude)
    p, dp_ds, d2p_ds2 = path.tip_of_s(s)
    dp = dp_ds * ds[:, None]
    ddp = d2p_ds2 * ds[:, None] ** 2 + dp_ds * dds[:, None]
    return p, dp, ddp, path._reach_deficit(s)


def tip_desired(path: TipPath, t):
    """Desired tip position, velocity and acceleration (eqs. 20-22 with eq. 21).

    Parameters
    ----------
    path : TipPath
    t : array_like, shape (K,)
        Times, s (a scalar is taken as K = 1).  Held at the end point for t > t_f.

    Returns
    -------
    p, dp, ddp : ndarray, shape (K, 2)
        (x, y) of the tip, m; its velocity, m/s; its acceleration, m/s^2.
    """
    return _tip_and_deficit(path, t)[:3]


def _link_ends(l1: float, l2: float, theta: np.ndarray):
    """2R forward kinematics: elbow and tip (x, y), each (K, 2), of theta (K, 2) (eq. 1 angles)."""
    th1, th12 = theta[:, 0], theta[:, 0] + theta[:, 1]
    elbow = l1 * np.stack([np.cos(th1), np.sin(th1)], axis=1)
    return elbow, elbow + l2 * np.stack([np.cos(th12), np.sin(th12)], axis=1)


def joint_desired(path: TipPath, t):
    """Desired motor angles: 2R rigid inverse kinematics of the desired tip.

    theta_1 is the absolute angle of link 1 from +x, theta_2 the angle of link 2
    relative to link 1 (the motor angles of eq. 1).  Derivatives are exact:
    dtheta = J^-1 dp and ddtheta = J^-1 (ddp - dJ dtheta), J the 2R Jacobian,
    det J = l1 l2 sin(theta_2).

    The start is singular (theta_2 = 0, full reach).  Because the Peisekah law
    is flat to fourth order, (l1 + l2)^2 - |p|^2 ~ t^5 and, for both paper paths,
    theta_2 ~ elbow (l1 + l2) sqrt(252 / (l1 l2)) (t / t_f)^2.5, theta_1 ~
    -l2 / (l1 + l2) theta_2: the joint path is C^2 (not C^3) at t = 0, with
    dtheta ~ t^1.5 and ddtheta ~ t^0.5 -> 0.  theta_2 comes from the half-angle
    cosine law on the cancellation-free reach deficit, and where
    |sin theta_2| <= 1e-100 the rates take their limit 0.

    Parameters
    ----------
    path : TipPath
    t : array_like, shape (K,)
        Times, s (a scalar is taken as K = 1).

    Returns
    -------
    theta, dtheta, ddtheta : ndarray, shape (K, 2)
        Motor angles, rad; rates, rad/s; accelerations, rad/s^2.
    """
    p, dp, ddp, deficit = _tip_and_deficit(path, t)
    l1, l2 = path.l1, path.l2
    # tan^2(theta_2 / 2) = (1 - cos) / (1 + cos) = D / (4 l1 l2 - D), D the reach deficit.
    theta2 = path.elbow * 2.0 * np.arctan2(np.sqrt(deficit), np.sqrt(4.0 * l1 * l2 - deficit))
    # Both paths stay in the quadrant x, y >= 0, so atan2 needs no unwrapping.
    theta1 = np.arctan2(p[:, 1], p[:, 0]) - np.arctan2(l2 * np.sin(theta2), l1 + l2 * np.cos(theta2))
    theta = np.stack([theta1, theta2], axis=1)

    elbow, tip = _link_ends(l1, l2, theta)
    link2 = tip - elbow
    sin2 = np.sin(theta2)
    inv_det = np.divide(1.0, l1 * l2 * sin2, out=np.zeros_like(sin2), where=np.abs(sin2) > _SIN_FLOOR)

    def solve(b: np.ndarray) -> np.ndarray:
        # J^-1 = [[l2 c12, l2 s12], [-(l1 c1 + l2 c12), -(l1 s1 + l2 s12)]] / (l1 l2 sin theta_2)
        rows = np.stack([np.sum(link2 * b, axis=1), -np.sum(tip * b, axis=1)], axis=1)
        return rows * inv_det[:, None]

    dtheta = solve(dp)
    w1, w12 = dtheta[:, 0], dtheta[:, 0] + dtheta[:, 1]
    # -dJ dtheta: the centripetal terms of the tip acceleration.
    centripetal = elbow * (w1**2)[:, None] + link2 * (w12**2)[:, None]
    ddtheta = solve(ddp + centripetal)
    return theta, dtheta, ddtheta


def ends_desired(path: TipPath, t) -> np.ndarray:
    """Desired link ends, the x_d of the cost J (eq. 16).

    Parameters
    ----------
    path : TipPath
    t : array_like, shape (K,)
        Times, s (a scalar is taken as K = 1).

    Returns
    -------
    ndarray, shape (K, 2, 2)
        ``[:, link, xy]``, m: link 0 is the elbow (forward kinematics of the
        desired theta), link 1 the desired tip.
    """
    theta = joint_desired(path, t)[0]
    elbow, _ = _link_ends(path.l1, path.l2, theta)
    return np.stack([elbow, tip_desired(path, t)[0]], axis=1)
