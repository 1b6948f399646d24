"""Closed-form references for the arm tests: numpy only, no Pinocchio, no package code.

The paper's Lagrangian (section 2, eqs. 3-13) written out by hand in the ABSOLUTE rod
angles Phi, for any number of links that may all differ, with the lumped masses of
docs/model.md built here from the raw parameter values (nothing of ``flexarm_pin`` is used
but the parameter dataclasses' fields):

* link i of n_i rods of length eta_i = l_i / n_i; its interior nodes carry m_i / n_i,
  its two end nodes m_i / (2 n_i) each (eq. 6);
* hub i: mass m_hi at the start node of link i, rotor inertia J_hi turning with the
  first rod of link i (eq. 7);
* payload: mass m_p at the tip node, inertia J_p turning with the last rod (eq. 8);
* springs kappa (1 - cos phi), kappa = EI / eta, and dampers c, on the relative angle
  phi of consecutive rods of one link, never at a motor (eqs. 9-10);
* motor i: +tau_i on the first rod of link i, -tau_i on the last rod of link i-1 (eq. 13).

The ``second_order`` discretization (docs/model.md's "classical Hencky chain") is covered too:
link i then starts with a rod of zero length, the hub body, carrying J_hi and joined to
rod 1 by a clamp spring 2 kappa and damper 2 c; the last link, when the payload has an
inertia, ends with another zero-length body (the payload) joined to its last rod by the
same clamp.

Every term (each point mass, each rotor) is a named, replaceable item, so that a test
can perturb exactly one of them and show that the comparison notices.

Also here: the closed-form inverse dynamics of a rigid planar 2R robot, with the
equivalent link masses, centres of mass and inertias computed by hand from the same
lumped masses (the rigid limit of the chain).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

# --------------------------------------------------------------------------------------
# The lumped chain in absolute angles
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PointMass:
    """A point mass at the end node of rod ``node`` (-1: the fixed base point), kg."""

    label: str
    node: int
    mass: float


@dataclass(frozen=True)
class Rotor:
    """A rotary inertia turning with rod ``rod`` (eqs. 7-8), kg m^2."""

    label: str
    rod: int
    inertia: float


@dataclass(frozen=True)
class Spring:
    """Spring and damper on phi = Phi_b - Phi_a (eqs. 9-10)."""

    label: str
    a: int
    b: int
    stiffness: float  # N m/rad
    damping: float  # N m s


@dataclass(frozen=True)
class Motor:
    """Motor i: +tau on rod ``driven``, -tau on rod ``reaction`` (None at the base), eq. 13."""

    driven: int
    reaction: int | None


@dataclass(frozen=True)
class LumpedChain:
    """A planar chain of rods in absolute angles: the hand-derived model of eqs. 3-13."""

    eta: tuple[float, ...]  # rod lengths, m (0 for a second-order hub body)
    point_masses: tuple[PointMass, ...]
    rotors: tuple[Rotor, ...]
    springs: tuple[Spring, ...]
    motors: tuple[Motor, ...]
    link_last_rod: tuple[int, ...]  # index of the last rod of each link

    @property
    def n(self) -> int:
        return len(self.eta)

    def labels(self) -> list[str]:
        return [p.label for p in self.point_masses] + [r.label for r in self.rotors]

    def with_term(self, label: str, value: float) -> LumpedChain:
        """A copy with the mass or inertia of the one term called ``label`` set to ``value``."""
        hits = 0
        pms = []
        for p in self.point_masses:
            if p.label == label:
                p, hits = dataclasses.replace(p, mass=value), hits + 1
            pms.append(p)
        rotors = []
        for r in self.rotors:
            if r.label == label:
                r, hits = dataclasses.replace(r, inertia=value), hits + 1
            rotors.append(r)
        if hits != 1:
            raise KeyError(f"{hits} terms called {label!r}")
        return dataclasses.replace(self, point_masses=tuple(pms), rotors=tuple(rotors))

    def term(self, label: str) -> float:
        for p in self.point_masses:
            if p.label == label:
                return p.mass
        for r in self.rotors:
            if r.label == label:
                return r.inertia
        raise KeyError(label)

    # ---- kinematics (eqs. 3-4) ----------------------------------------------------

    def node_positions(self, Phi) -> np.ndarray:
        """(x_j, y_j) of the end node of every rod, (n, 2), eq. 3."""
        eta = np.asarray(self.eta)
        return np.stack([np.cumsum(eta * np.cos(Phi)), np.cumsum(eta * np.sin(Phi))], axis=1)

    def node_velocities(self, Phi, dPhi) -> np.ndarray:
        """(dx_j, dy_j), (n, 2), eq. 4."""
        eta = np.asarray(self.eta)
        return np.stack([np.cumsum(-eta * dPhi * np.sin(Phi)), np.cumsum(eta * dPhi * np.cos(Phi))], axis=1)

    # ---- energies (eqs. 6-10) -----------------------------------------------------

    def kinetic_energy(self, Phi, dPhi) -> float:
        """Eqs. 6-8 summed term by term from the node velocities (not through M), J."""
        vel = self.node_velocities(Phi, dPhi)
        k = 0.0
        for p in self.point_masses:
            if p.node >= 0:
                k += 0.5 * p.mass * float(vel[p.node] @ vel[p.node])
        for r in self.rotors:
            k += 0.5 * r.inertia * dPhi[r.rod] ** 2
        return k

    def elastic_energy(self, Phi) -> float:
        """Psi of eq. 9, J."""
        return sum(s.stiffness * (1.0 - np.cos(Phi[s.b] - Phi[s.a])) for s in self.springs)

    def rayleigh(self, dPhi) -> float:
        """The dissipation function of eq. 10, W."""
        return sum(0.5 * s.damping * (dPhi[s.b] - dPhi[s.a]) ** 2 for s in self.springs)

    # ---- the terms of eq. 11 --------------------------------------------------------

    def mass_matrix(self, Phi) -> np.ndarray:
        """M_Phi[j, k] = sum over masses of m eta_j eta_k cos(Phi_j - Phi_k) (rods below
        the mass) + rotor inertias on the diagonal, (n, n)."""
        eta = np.asarray(self.eta)
        M = np.zeros((self.n, self.n))
        for p in self.point_masses:
            j = p.node + 1  # rods 0 .. node carry this mass
            if j == 0:
                continue
            e, P = eta[:j], Phi[:j]
            M[:j, :j] += p.mass * np.outer(e, e) * np.cos(P[:, None] - P[None, :])
        for r in self.rotors:
            M[r.rod, r.rod] += r.inertia
        return M

    def velocity_terms(self, Phi, dPhi) -> np.ndarray:
        """d/dt(dK/d dPhi) - dK/dPhi - M ddPhi = sum m eta_j eta_k sin(Phi_j - Phi_k) dPhi_k^2, (n,)."""
        eta = np.asarray(self.eta)
        h = np.zeros(self.n)
        for p in self.point_masses:
            j = p.node + 1
            if j == 0:
                continue
            e, P, w = eta[:j], Phi[:j], dPhi[:j]
            h[:j] += p.mass * (np.outer(e, e) * np.sin(P[:, None] - P[None, :])) @ (w * w)
        return h

    def elastic_force(self, Phi) -> np.ndarray:
        """-dPsi/dPhi, (n,), N m."""
        f = np.zeros(self.n)
        for s in self.springs:
            t = s.stiffness * np.sin(Phi[s.b] - Phi[s.a])
            f[s.b] -= t
            f[s.a] += t
        return f

    def dissipative_force(self, dPhi) -> np.ndarray:
        """-dR/d dPhi, (n,), N m."""
        f = np.zeros(self.n)
        for s in self.springs:
            t = s.damping * (dPhi[s.b] - dPhi[s.a])
            f[s.b] -= t
            f[s.a] += t
        return f

    def generalized_force(self, tau) -> np.ndarray:
        """Q of eq. 13 for motor torques tau (N,), (n,), N m."""
        Q = np.zeros(self.n)
        for m, t in zip(self.motors, tau, strict=True):
            Q[m.driven] += t
            if m.reaction is not None:
                Q[m.reaction] -= t
        return Q

    def accelerations(self, Phi, dPhi, tau) -> np.ndarray:
        """ddPhi from eq. 11 solved for the accelerations, (n,), rad/s^2."""
        rhs = (
            self.generalized_force(tau) + self.elastic_force(Phi) + self.dissipative_force(dPhi) - self.velocity_terms(Phi, dPhi)
        )
        return np.linalg.solve(self.mass_matrix(Phi), rhs)


def lumped_chain(arm) -> LumpedChain:
    """The hand-derived model of ``arm`` (an ``ArmParams``), from its raw field values."""
    eta: list[float] = []
    pms: list[PointMass] = []
    rotors: list[Rotor] = []
    springs: list[Spring] = []
    motors: list[Motor] = []
    last_rods: list[int] = []
    prev_last: int | None = None
    for i, link in enumerate(arm.links, start=1):
        n = link.segments
        h = link.length / n
        kappa = link.EI / h
        c = link.damping
        m_rod = link.mass / n
        start = -1 if prev_last is None else prev_last
        pms.append(PointMass(f"link{i} hub mass", start, link.hub_mass))
        pms.append(PointMass(f"link{i} node 0", start, m_rod / 2))
        if link.discretization == "second_order":
            hub = len(eta)
            eta.append(0.0)
            rotors.append(Rotor(f"link{i} hub inertia", hub, link.hub_inertia))
            springs.append(Spring(f"link{i} clamp", hub, hub + 1, 2.0 * kappa, 2.0 * c))
            driven = hub
        elif link.discretization == "paper":
            driven = len(eta)
            rotors.append(Rotor(f"link{i} hub inertia", driven, link.hub_inertia))
        else:
            raise ValueError(link.discretization)
        motors.append(Motor(driven, prev_last))
        for k in range(1, n + 1):
            j = len(eta)
            eta.append(h)
            if k > 1:
                springs.append(Spring(f"link{i} pseudo-joint {k - 1}", j - 1, j, kappa, c))
            pms.append(PointMass(f"link{i} node {k}", j, m_rod if k < n else m_rod / 2))
        prev_last = len(eta) - 1
        last_rods.append(prev_last)
        is_last = i == len(arm.links)
        if link.discretization == "second_order" and is_last and arm.payload.inertia > 0:
            # end clamp: a zero-length body carrying the payload, on a 2 kappa spring
            eta.append(0.0)
            springs.append(Spring(f"link{i} end clamp", prev_last, prev_last + 1, 2.0 * kappa, 2.0 * c))
            prev_last += 1
    pms.append(PointMass("payload mass", prev_last, arm.payload.mass))
    rotors.append(Rotor("payload inertia", prev_last, arm.payload.inertia))
    return LumpedChain(tuple(eta), tuple(pms), tuple(rotors), tuple(springs), tuple(motors), tuple(last_rods))


# --------------------------------------------------------------------------------------
# Absolute <-> relative coordinates (Phi = cumsum(q) = T q)
# --------------------------------------------------------------------------------------


def absolute_from_relative(q) -> np.ndarray:
    return np.cumsum(q, axis=-1)


def relative_from_absolute(Phi) -> np.ndarray:
    return np.diff(Phi, axis=-1, prepend=0.0)


def cumsum_jacobian(n: int) -> np.ndarray:
    """T with Phi = T q: lower-triangular ones, (n, n)."""
    return np.tril(np.ones((n, n)))


# --------------------------------------------------------------------------------------
# Rigid 2R robot (the chain with every pseudo-joint locked straight)
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Rigid2R:
    """Planar 2R robot: link masses m (kg), centres of mass c from their joint (m),
    inertias I about the centre of mass (kg m^2, rotors included), first link length l1 (m)."""

    m1: float
    c1: float
    I1: float
    l1: float
    m2: float
    c2: float
    I2: float

    def mass_matrix(self, q) -> np.ndarray:
        c = np.cos(q[1])
        a = self.I2 + self.m2 * self.c2**2
        b = self.m2 * self.l1 * self.c2
        m11 = self.I1 + self.m1 * self.c1**2 + a + self.m2 * self.l1**2 + 2.0 * b * c
        m12 = a + b * c
        return np.array([[m11, m12], [m12, a]])

    def inverse_dynamics(self, q, v, a) -> np.ndarray:
        """tau = M(q) a + C(q, v) v (no gravity in the horizontal plane), (2,), N m."""
        h = self.m2 * self.l1 * self.c2 * np.sin(q[1])
        coriolis = np.array([-h * (2.0 * v[0] * v[1] + v[1] ** 2), h * v[0] ** 2])
        return self.mass_matrix(q) @ np.asarray(a) + coriolis


def _body(masses: list[tuple[float, float]], rotor: float) -> tuple[float, float, float]:
    """Point masses (kg, x in m) on a line plus a rotor -> (mass, com, inertia about com)."""
    m = sum(mi for mi, _ in masses)
    c = sum(mi * xi for mi, xi in masses) / m
    inertia = sum(mi * (xi - c) ** 2 for mi, xi in masses) + rotor
    return m, c, inertia


def rigid_2r(arm) -> Rigid2R:
    """The equivalent rigid 2R robot of a two-link ``ArmParams``, from its lumped masses.

    Body 1 (turning with motor 1): hub 1 and link 1's nodes, plus the point masses that sit
    on joint 2 (link 2's start node and hub 2; on the axis of joint 2 they move with body 1).
    Body 2: link 2's nodes beyond its start and the payload; its rotors J_h2 and J_p.
    """
    if len(arm.links) != 2:
        raise ValueError("rigid_2r needs two links")
    l1, l2 = arm.links
    n1, n2 = l1.segments, l2.segments
    e1, e2 = l1.length / n1, l2.length / n2
    b1 = [(l1.hub_mass, 0.0), (l1.mass / (2 * n1), 0.0)]
    b1 += [(l1.mass / n1, k * e1) for k in range(1, n1)]
    b1 += [(l1.mass / (2 * n1), n1 * e1), (l2.mass / (2 * n2), n1 * e1), (l2.hub_mass, n1 * e1)]
    b2 = [(l2.mass / n2, k * e2) for k in range(1, n2)]
    b2 += [(l2.mass / (2 * n2), n2 * e2), (arm.payload.mass, n2 * e2)]
    m1, c1, I1 = _body(b1, l1.hub_inertia)
    m2, c2, I2 = _body(b2, l2.hub_inertia + arm.payload.inertia)
    return Rigid2R(m1=m1, c1=c1, I1=I1, l1=n1 * e1, m2=m2, c2=c2, I2=I2)


# --------------------------------------------------------------------------------------
# A rigid link under gravity: the compound pendulum
# --------------------------------------------------------------------------------------


def compound_pendulum(
    *, length, mass, hub_inertia, payload_mass, payload_inertia, offset, gravity, theta0, omega0=0.0, t
) -> np.ndarray:
    """Angle theta(t), rad, of a uniform rigid link on a fixed pivot carrying an offset point payload.

    The rod (mass m, length L) has I = m L^2 / 3 about the pivot and its centre at L/2;
    the payload's centre sits at (L + along, across) in the link frame.  With
    I_O = J_h + m L^2/3 + J_p + m_p |r_p|^2 and s = m (L/2, 0) + m_p r_p the first moment,
    the equation of motion is I_O theta'' = (R(theta) s) x g (z component).
    Integrated by scipy's DOP853 at rtol = atol = 1e-13.
    """
    from scipy.integrate import solve_ivp

    r_p = np.array([length + offset[0], offset[1]])
    inertia = hub_inertia + mass * length**2 / 3.0 + payload_inertia + payload_mass * r_p @ r_p
    s = mass * np.array([length / 2.0, 0.0]) + payload_mass * r_p
    gx, gy = gravity

    def rhs(_, y):
        c, si = np.cos(y[0]), np.sin(y[0])
        sx, sy = c * s[0] - si * s[1], si * s[0] + c * s[1]
        return [y[1], (sx * gy - sy * gx) / inertia]

    sol = solve_ivp(rhs, (t[0], t[-1]), [theta0, omega0], method="DOP853", t_eval=t, rtol=1e-13, atol=1e-13)
    return sol.y[0]


# --------------------------------------------------------------------------------------
# A cantilever elastica under its own weight and a tip weight
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class HeavyElastica:
    """Large-deflection shape of a clamped-free inextensible beam under vertical dead loads."""

    s: np.ndarray  # (P,), m, arc length
    x: np.ndarray  # (P,), m
    y: np.ndarray  # (P,), m
    root_moment: float  # N m, EI theta'(0): the bending moment at the clamp, counter-clockwise positive


def heavy_elastica(*, length, EI, weight_per_length, tip_weight, points=2001) -> HeavyElastica:
    """Clamped horizontally at s = 0 (along +x), loads pointing along -y.

    With n(s) the force the outboard part exerts on the inboard one, n = (0, -(P + w (L - s)))
    and the moment balance m' + (x' n_y - y' n_x) = 0 with m = EI theta' give

        EI theta'' = cos(theta) (P + w (L - s)),   theta(0) = 0,  theta'(L) = 0.

    Solved by shooting on theta'(0) (scipy ``brentq`` on DOP853 at rtol = 1e-12); x, y by
    integrating (cos theta, sin theta) along with it.
    """
    from scipy.integrate import solve_ivp
    from scipy.optimize import brentq

    L, w, P = length, weight_per_length, tip_weight
    s = np.linspace(0.0, L, points)

    def shoot(curvature0, dense=False):
        def rhs(si, y):
            theta, kappa = y[0], y[1]
            return [kappa, np.cos(theta) * (P + w * (L - si)) / EI, np.cos(theta), np.sin(theta)]

        sol = solve_ivp(
            rhs, (0.0, L), [0.0, curvature0, 0.0, 0.0], method="DOP853", rtol=1e-12, atol=1e-14,
            t_eval=s if dense else None,
        )  # fmt: skip
        return sol

    linear = -(P * L + w * L**2 / 2.0) / EI  # the small-deflection root curvature: an upper bound of |theta'(0)|
    curvature0 = brentq(lambda c: shoot(c).y[1, -1], linear, 0.0, xtol=1e-15, rtol=1e-14)
    sol = shoot(curvature0, dense=True)
    return HeavyElastica(s=s, x=sol.y[2], y=sol.y[3], root_moment=EI * curvature0)


def hanging_beam_frequencies(*, length, EI, mass, tip_mass, tip_inertia, tip_offset, g, elements=400, count=3) -> np.ndarray:
    """Lowest natural frequencies (Hz) of a uniform Euler-Bernoulli beam clamped at the top, hanging under gravity.

    Finite elements of its own (numpy and scipy only): Hermite cubics in the transverse
    deflection w and its slope w', ``elements`` equal elements, consistent mass
    (mu h / 420 [156, 22h, ...]), bending stiffness EI / h^3 [12, 6h, ...] and the geometric
    stiffness int T(s) N'^T N' ds of the axial tension T(s) = g (mu (L - s) + m_tip), the
    weight below each point (3-point Gauss, exact for T linear). The tip block is a point
    mass on w(L) and a rotary inertia J_c + m_tip e^2 on w'(L): its centre of mass sits
    e = ``tip_offset`` across the beam, so the slope moves it along the beam by -e w'
    (first order), and its height by e sin w', whose second derivative vanishes on the
    straight beam (the offset's static sag changes the frequencies at second order in e).

    Parameters
    ----------
    length, EI, mass : float
        m, N m^2, kg (the whole beam).
    tip_mass, tip_inertia, tip_offset : float
        kg, kg m^2 about the block's centre of mass, m (across the beam).
    g : float
        m/s^2, along the beam, towards the free end.
    """
    import scipy.linalg

    mu, h = mass / length, length / elements
    ndof = 2 * (elements + 1)
    K = np.zeros((ndof, ndof))
    M = np.zeros((ndof, ndof))
    k_e = (EI / h**3) * np.array(
        [
            [12, 6 * h, -12, 6 * h],
            [6 * h, 4 * h**2, -6 * h, 2 * h**2],
            [-12, -6 * h, 12, -6 * h],
            [6 * h, 2 * h**2, -6 * h, 4 * h**2],
        ]
    )
    m_e = (mu * h / 420) * np.array(
        [
            [156, 22 * h, 54, -13 * h],
            [22 * h, 4 * h**2, 13 * h, -3 * h**2],
            [54, 13 * h, 156, -22 * h],
            [-13 * h, -3 * h**2, -22 * h, 4 * h**2],
        ]
    )
    xi, wq = np.polynomial.legendre.leggauss(3)
    for e in range(elements):
        s0 = e * h
        kg = np.zeros((4, 4))
        for x, w in zip(xi, wq, strict=True):
            t = 0.5 * (x + 1.0)  # 0..1 along the element
            tension = g * (mu * (length - (s0 + t * h)) + tip_mass)
            dN = np.array([(-6 * t + 6 * t**2) / h, 1 - 4 * t + 3 * t**2, (6 * t - 6 * t**2) / h, -2 * t + 3 * t**2])
            kg += 0.5 * h * w * tension * np.outer(dN, dN)
        sl = slice(2 * e, 2 * e + 4)
        K[sl, sl] += k_e + kg
        M[sl, sl] += m_e
    M[-2, -2] += tip_mass
    M[-1, -1] += tip_inertia + tip_mass * tip_offset**2
    free = slice(2, ndof)  # clamped: w = w' = 0 at the top
    # the largest eigenvalues 1 / omega^2 of M phi = (1 / omega^2) K phi: the smallest omega^2 of
    # K phi = omega^2 M phi carry rounding of eps * omega_max^2 (1e-4 relative at 400 elements)
    n = ndof - 2
    inverse = scipy.linalg.eigh(M[free, free], K[free, free], eigvals_only=True, subset_by_index=(n - count, n - 1))
    return np.sort(1.0 / np.sqrt(inverse)) / (2 * np.pi)
