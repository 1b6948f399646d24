"""Physical parameters of the arm: the first stage of the data flow.

parameters -> URDF -> Pinocchio model -> torques -> integrator -> results

Frozen dataclasses validated on construction.  Every derived quantity of the
lumped model (rod length, spring and damper constants, node masses; paper
eqs. 6-10 and docs/model.md) is computed here and nowhere else.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from flexarm_pin.errors import ConfigError
from flexarm_pin.model.instruments import Instrument, check_instruments

DISCRETIZATIONS = ("paper", "second_order")


def check_real(owner: str, name: str, value, *, positive: bool | None) -> None:
    """Raise a ValueError naming ``owner.name`` unless value is a finite real number
    (Python or numpy scalar), positive (``positive=True``), non-negative (``False``)
    or of any sign (``None``)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ConfigError(f"{owner}.{name} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ConfigError(f"{owner}.{name} must be finite, got {value!r}")
    if positive and value <= 0:
        raise ConfigError(f"{owner}.{name} must be positive, got {value!r}")
    if positive is False and value < 0:
        raise ConfigError(f"{owner}.{name} must be non-negative, got {value!r}")


def check_pair(owner: str, name: str, value) -> tuple[float, float]:
    """A finite (a, b) pair of numbers as a tuple of floats, or a ValueError naming ``owner.name``."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 2:
        raise ConfigError(f"{owner}.{name} must be a pair of numbers [a, b], got {value!r}")
    for x in value:
        check_real(owner, name, x, positive=None)
    return (float(value[0]), float(value[1]))


@dataclass(frozen=True)
class EndBodyParams:
    """A rigid body bolted to a link's last rod: a motor housing (stator, gearbox, clamp), a sensor block.

    Its centre of mass sits at ``offset`` = (along, across) in the frame at the end of the
    link (``link{i}_end``): along its last rod and 90 degrees to the left of it; ``inertia``
    is about that centre of mass.  It turns with the last rod, unlike the next link's
    ``hub_inertia`` (the rotor, eq. 7), which turns with that link's first rod.
    """

    mass: float  # kg
    inertia: float  # kg m^2, about the body's centre of mass, turns with the last rod
    offset: tuple[float, float] = (0.0, 0.0)  # m, (along, across) from the end of the link

    def __post_init__(self) -> None:
        for name in ("mass", "inertia"):
            check_real("end_body", name, getattr(self, name), positive=False)
        object.__setattr__(self, "offset", check_pair("end_body", "offset", self.offset))


@dataclass(frozen=True)
class LinkParams:
    """One flexible link, discretized as a Hencky bar chain (paper section 2).

    ``discretization`` is ``"paper"`` (the first rod rides rigidly on the hub,
    eqs. 1-2 and 9: first-order convergence) or ``"second_order"`` (a clamp
    spring of 2 EI / eta, damper 2 c, between the hub and the first rod: the
    classical Hencky chain, second-order convergence; see docs/model.md).

    ``damping_ratio`` (optional) gives the damping as the fraction zeta of critical
    damping of the link's first clamped-free mode instead of ``damping``: the
    pseudo-joint coefficient is then derived from it at this rod count,
    c = 2 zeta kappa / omega_1 (``clamped_free_omega``), and ``damping`` holds that
    derived value (any value passed for it is replaced).

    ``drive_stiffness`` (optional) makes the drive compliant (a harmonic drive, a belt):
    a torsional spring of that stiffness, with the damper ``drive_damping``, between the
    motor's rotor and the link's hub.  ``hub_inertia`` then turns with the rotor, which
    the motor drives and its encoder reads; the link's hub body (its first rod, or the
    rigid link) sits behind the spring.  None (the default) is the rigid drive of the
    paper: rotor and first rod are one body.  ``drive_damping`` is 0 when not given, and
    is not accepted without ``drive_stiffness``.
    """

    length: float = 0.5  # m
    segments: int = 99  # rigid rods
    mass: float = 0.3925  # kg, whole link
    EI: float = 200e9 * 3.33e-11  # N m^2, Y J_l
    damping: float = 0.15  # N m s, lumped per pseudo-joint (c_b of eq. 10)
    hub_mass: float = 1.0  # kg, at the start node of the link
    hub_inertia: float = 0.1  # kg m^2, turns with the first rod
    width: float = 0.05  # m, cross-section (visual only)
    thickness: float = 0.002  # m, cross-section (visual only)
    discretization: str = "paper"
    rigid: bool = False  # one rigid body (no pseudo-joints): segments is 1, EI and damping unused
    damping_ratio: float | None = None  # first clamped-free mode's fraction of critical damping; None: damping given
    end_body: EndBodyParams | None = None  # a rigid body bolted to the last rod; None: none
    drive_stiffness: float | None = None  # N m/rad, rotor to hub spring of a compliant drive; None: rigid drive
    drive_damping: float | None = None  # N m s/rad, rotor to hub damper beside it; None: 0 (only with drive_stiffness)

    def __post_init__(self) -> None:
        owner = "link"
        if not isinstance(self.rigid, bool):
            raise ConfigError(f"{owner}.rigid must be true or false, got {self.rigid!r}")
        if self.rigid:
            object.__setattr__(self, "segments", 1)
        if isinstance(self.segments, bool) or not isinstance(self.segments, (int, np.integer)):
            raise ConfigError(f"{owner}.segments must be an integer, got {self.segments!r}")
        if self.segments < 1:
            raise ConfigError(f"{owner}.segments must be at least 1, got {self.segments!r}")
        for name in ("length", "mass", "EI", "width", "thickness"):
            check_real(owner, name, getattr(self, name), positive=True)
        for name in ("damping", "hub_mass", "hub_inertia"):
            check_real(owner, name, getattr(self, name), positive=False)
        if self.discretization not in DISCRETIZATIONS:
            raise ConfigError(f"{owner}.discretization must be one of {DISCRETIZATIONS}, got {self.discretization!r}")
        if self.damping_ratio is not None:
            check_real(owner, "damping_ratio", self.damping_ratio, positive=False)
            if self.rigid:
                raise ConfigError(f"{owner}.damping_ratio does not apply to a rigid link (rigid = true)")
            if self.discretization == "paper" and self.segments < 2:
                raise ConfigError(
                    f"{owner}.damping_ratio needs a flexible mode: at least 2 segments with the paper's discretization"
                )
            # the one place the ratio becomes the pseudo-joint coefficient: c = beta kappa, beta = 2 zeta / omega_1
            beta = 2.0 * float(self.damping_ratio) / self.clamped_free_omega
            object.__setattr__(self, "damping", beta * self.spring_stiffness)
        if self.end_body is not None and not isinstance(self.end_body, EndBodyParams):
            raise ConfigError(f"{owner}.end_body must be an EndBodyParams or None, got {type(self.end_body).__name__}")
        self._check_drive(owner)

    def _check_drive(self, owner: str) -> None:
        """The compliant drive's keys: a positive stiffness, a non-negative damping only beside it."""
        if self.drive_stiffness is None:
            if self.drive_damping is not None:
                raise ConfigError(f"{owner}.drive_damping needs drive_stiffness (a damper of a compliant drive)")
            return
        check_real(owner, "drive_stiffness", self.drive_stiffness, positive=True)
        if self.drive_damping is None:
            object.__setattr__(self, "drive_damping", 0.0)
        check_real(owner, "drive_damping", self.drive_damping, positive=False)
        if self.hub_inertia <= 0:
            raise ConfigError(
                f"{owner}.drive_stiffness needs a positive hub_inertia (the rotor behind the drive spring has no other inertia)"
            )
        if self.discretization == "second_order" and not self.rigid:
            raise ConfigError(
                f"{owner}.drive_stiffness is not available with discretization = 'second_order' "
                "(the link's hub would be a body without inertia between the drive and clamp springs)"
            )

    @property
    def compliant_drive(self) -> bool:
        """Whether a drive spring (``drive_stiffness``) sits between the rotor and the link's hub."""
        return self.drive_stiffness is not None

    @property
    def rod_length(self) -> float:
        """eta = l / n, m."""
        return self.length / self.segments

    @property
    def spring_stiffness(self) -> float:
        """kappa = EI / eta of every pseudo-joint spring (eq. 9), N m/rad."""
        return self.EI / self.rod_length

    @property
    def clamp_stiffness(self) -> float:
        """Hub-to-first-rod spring of the second-order chain, 2 EI / eta, N m/rad."""
        return 2.0 * self.spring_stiffness

    @property
    def clamp_damping(self) -> float:
        """Hub-to-first-rod damper of the second-order chain, 2 c, N m s."""
        return 2.0 * self.damping

    @property
    def clamped_free_omega(self) -> float:
        """omega_1, rad/s: the first natural frequency of this link's own chain, clamped at the hub.

        The link alone, straight, without gravity: the hub (its mass and inertia) is held
        and excluded, no payload and no further link is attached; the chain carries its
        node masses (eq. 6) at the rod ends it moves (paper discretization: rods 2..n on
        the n - 1 pseudo-joints; second order: rods 1..n on the clamp spring 2 kappa and
        the n - 1 pseudo-joints).  The lowest root of K phi = omega^2 M phi with K the
        diagonal of spring constants and M the chain's joint-space mass matrix at q = 0,
        M_ij = sum_k m_k (x_k - s_i)(x_k - s_j) over the masses beyond both joints (what
        Pinocchio's CRBA gives for the one-link model with the motor locked).
        """
        import scipy.linalg  # here, not at the top: generate and show of a plain arm start without scipy

        eta, n = self.rod_length, self.segments
        if self.rigid or (self.discretization == "paper" and n < 2):
            raise ConfigError("link.clamped_free_omega: the link has no flexible mode (rigid, or one rod of the paper's chain)")
        if self.discretization == "second_order":
            s = eta * np.arange(n)  # clamp at the hub, then the pseudo-joints
            k = np.full(n, self.spring_stiffness)
            k[0] = self.clamp_stiffness
            first = 1  # node 0 is on the held hub
        else:
            s = eta * np.arange(1, n)  # pseudo-joints at the ends of rods 1..n-1
            k = np.full(n - 1, self.spring_stiffness)
            first = 2  # nodes 0 and 1 ride on the held first rod
        x = eta * np.arange(first, n + 1)
        m = self.node_masses[first:]
        arm = np.clip(x[None, :] - s[:, None], 0.0, None)  # (joints, masses): lever of joint i on mass k
        M = (arm * m) @ arm.T
        omega2 = scipy.linalg.eigh(np.diag(k), M, eigvals_only=True, subset_by_index=(0, 0))[0]
        return float(np.sqrt(omega2))

    @property
    def clamped_free_damping_ratio(self) -> float:
        """The first clamped-free mode's damping ratio that ``damping`` gives: (c / kappa) omega_1 / 2.

        Equal to ``damping_ratio`` when that is given; for a link given by ``damping`` it is
        the ratio to give to keep that damping at another rod count.
        """
        return self.damping / self.spring_stiffness * self.clamped_free_omega / 2.0

    @property
    def node_masses(self) -> np.ndarray:
        """Lumped link masses at the n + 1 nodes (eq. 6), kg: m/(2n) at both ends, m/n inside."""
        m = np.full(self.segments + 1, self.mass / self.segments)
        m[[0, -1]] *= 0.5
        return m


@dataclass(frozen=True)
class PayloadParams:
    """Tip payload (eq. 8); zero mass and inertia means none.

    Its centre of mass sits at ``offset`` = (along, across) in the frame at the end of
    the last link: along its last rod and 90 degrees to the left of it; ``inertia`` is
    about that centre of mass.
    """

    mass: float = 0.1  # kg
    inertia: float = 0.005  # kg m^2, about the payload's centre of mass, turns with the last rod
    offset: tuple[float, float] = (0.0, 0.0)  # m, (along, across) from the end of the last link

    def __post_init__(self) -> None:
        for name in ("mass", "inertia"):
            check_real("payload", name, getattr(self, name), positive=False)
        object.__setattr__(self, "offset", check_pair("payload", "offset", self.offset))


@dataclass(frozen=True)
class ArmParams:
    """A planar arm of N flexible links, base to tip, with a tip payload."""

    links: tuple[LinkParams, ...] = field(default_factory=lambda: (LinkParams(), LinkParams()))
    payload: PayloadParams = field(default_factory=PayloadParams)
    gravity: tuple[float, float] | None = None  # m/s^2, (g_x, g_y) in the plane of motion; None: horizontal plane
    sensors: tuple[Instrument, ...] = ()  # instruments mounted on the arm (``instruments``), in its [sensors] order

    def __post_init__(self) -> None:
        if not isinstance(self.links, tuple):
            object.__setattr__(self, "links", tuple(self.links))
        if len(self.links) < 1:
            raise ConfigError("arm.links must hold at least one link")
        for i, link in enumerate(self.links, start=1):
            if not isinstance(link, LinkParams):
                raise ConfigError(f"arm.links[{i}] must be a LinkParams, got {type(link).__name__}")
        if not isinstance(self.payload, PayloadParams):
            raise ConfigError(f"arm.payload must be a PayloadParams, got {type(self.payload).__name__}")
        if self.gravity is not None:
            object.__setattr__(self, "gravity", check_pair("arm", "gravity", self.gravity))
        object.__setattr__(self, "sensors", tuple(self.sensors))
        check_instruments(self.sensors, self.links)

    @property
    def n_links(self) -> int:
        return len(self.links)

    @property
    def total_mass(self) -> float:
        """Links, hubs, end bodies and payload, kg."""
        ends = sum(l.end_body.mass for l in self.links if l.end_body is not None)
        return sum(l.mass + l.hub_mass for l in self.links) + ends + self.payload.mass

    @property
    def reach(self) -> float:
        """Sum of link lengths, m (the straight arm's tip distance)."""
        return sum(l.length for l in self.links)


def paper_arm(**link_overrides) -> ArmParams:
    """The paper's two-link arm (section 3), optionally with every link's fields overridden."""
    link = LinkParams(**link_overrides)
    return ArmParams(links=(link, link), payload=PayloadParams())
