"""Checks that the lumped model is right (issue 6), as functions returning data.

parameters -> URDF -> Pinocchio model -> torques -> integrator -> results
                           |                                         |
                           +--> modes, statics ---> (this module) <--+
                                                        ^
                                       beam_theory (the continuum references)

Every check compares the bar chain with an independent reference and returns a
frozen result; ``commands/validate.py`` turns them into a report, the tests
assert on them.

* Clamped-free frequencies of one link (motor locked) against the
  Euler-Bernoulli characteristic equation, relative error and fitted order in n
  for both discretizations; the "13 rods per wavelength" rule.
* Large static deflection under a dead tip force and an end couple against the
  exact elastica.
* Energy balance of a simulated motion: motor work and cogging work = change of
  kinetic and elastic energy + damper and friction dissipation, every power
  integrated from the samples with the trapezoidal rule.
* The lowest frequencies of the paper's 2 x 99 arm, motors locked and free.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.integrate import cumulative_trapezoid, trapezoid

from .beam_theory import cantilever_modes, elastica_end_moment, elastica_tip_force
from .control import TorqueTable
from .dynamics import elastic_energy, kinetic_energy
from .integrate import DEFAULT_TOL, Trajectory, simulate
from .model import ArmModel
from .modes import NaturalModes, mode_deflections, natural_modes
from .params import DISCRETIZATIONS, ArmParams, LinkParams, PayloadParams
from .rigid import rigid_torques
from .statics import chain_points, static_equilibrium
from .torques import Disturbances, cogging_torque
from .trajectories import linear_path

ISSUE_SEGMENTS = (5, 10, 20, 40, 99, 200)  # rods, the convergence study of issue 6
NO_PAYLOAD = PayloadParams(mass=0.0, inertia=0.0)
PAPER_PAYLOAD = PayloadParams()  # 0.1 kg, 0.005 kg m^2
TIP_FORCE_LOADS = (1.0, 3.0, 10.0)  # P L^2 / EI
HALF_CIRCLE = math.pi  # M L / EI of an end couple that bends a link into a half circle
RULE_RODS_PER_WAVELENGTH = 13.0  # the paper's thumb rule (its ref. [26])
ENERGY_STEPS = (2e-3, 1e-3, 5e-4, 2.5e-4)  # s, fixed steps of the energy study


def single_link(
    *, segments: int, discretization: str, payload: PayloadParams = NO_PAYLOAD, link: LinkParams = LinkParams()
) -> ArmModel:
    """One link (the paper's by default) with ``segments`` rods, as an arm of one link."""
    return ArmModel.from_params(
        ArmParams(links=(replace(link, segments=segments, discretization=discretization),), payload=payload)
    )


def fitted_order(segments, errors) -> float:
    """Convergence order p of |error| ~ C n^-p: least squares of log|error| on log n.

    Parameters
    ----------
    segments : array_like, (S,)
        Rod counts n.
    errors : array_like, (S,)
        Errors, any sign, none zero.
    """
    n = np.log(np.asarray(segments, dtype=float))
    return float(-np.polyfit(n, np.log(np.abs(np.asarray(errors, dtype=float))), 1)[0])


def local_orders(segments, errors) -> np.ndarray:
    """Order between consecutive rod counts, log(e_i / e_(i+1)) / log(n_(i+1) / n_i), (S - 1, ...)."""
    n = np.log(np.asarray(segments, dtype=float))
    e = np.log(np.abs(np.asarray(errors, dtype=float)))
    return -np.diff(e, axis=0) / np.diff(n).reshape((-1,) + (1,) * (e.ndim - 1))


def _frozen(*arrays: np.ndarray) -> None:
    for array in arrays:
        array.setflags(write=False)


# --------------------------------------------------------------------------------------
# Clamped-free frequencies
# --------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class FrequencyConvergence:
    """Clamped-free frequencies of one link against Euler-Bernoulli, for several rod counts.

    Attributes
    ----------
    discretization : str
    payload : PayloadParams
        Tip mass and inertia (the beam's tip body).
    segments : ndarray of int, (S,)
        Rod counts n.
    frequencies_hz : ndarray, (S, K)
        Chain frequencies, motor locked (``natural_modes``), Hz.
    reference_hz : ndarray, (K,)
        Euler-Bernoulli frequencies with the same tip body, Hz.
    beta_L : ndarray, (K,)
        Roots of the beam's frequency equation, dimensionless.
    """

    discretization: str
    payload: PayloadParams
    segments: np.ndarray
    frequencies_hz: np.ndarray
    reference_hz: np.ndarray
    beta_L: np.ndarray

    def __post_init__(self) -> None:
        _frozen(self.segments, self.frequencies_hz, self.reference_hz, self.beta_L)

    @property
    def relative_error(self) -> np.ndarray:
        """f_chain / f_beam - 1, (S, K)."""
        return self.frequencies_hz / self.reference_hz - 1.0

    @property
    def order(self) -> np.ndarray:
        """Fitted convergence order of each mode over all ``segments``, (K,)."""
        return np.array([fitted_order(self.segments, e) for e in self.relative_error.T])

    @property
    def local_order(self) -> np.ndarray:
        """Order between consecutive rod counts, (S - 1, K)."""
        return local_orders(self.segments, self.relative_error)

    @property
    def rods_per_wavelength(self) -> np.ndarray:
        """n lambda_k / L = 2 pi n / (beta_k L), (S, K): rods per bending wavelength."""
        return 2.0 * np.pi * self.segments[:, None] / self.beta_L[None, :]


def cantilever_convergence(
    *,
    discretization: str,
    segments=ISSUE_SEGMENTS,
    payload: PayloadParams = NO_PAYLOAD,
    count: int = 3,
    link: LinkParams = LinkParams(),
) -> FrequencyConvergence:
    """Lowest ``count`` clamped-free frequencies of ``link`` for each rod count.

    The hub is clamped (motor locked, its mass and inertia then do nothing);
    the payload is the beam's tip body.
    """
    beam = cantilever_modes(
        length=link.length, mass=link.mass, EI=link.EI, tip_mass=payload.mass, tip_inertia=payload.inertia, count=count
    )
    segments = np.array(segments, dtype=int)
    freqs = np.array(
        [
            natural_modes(
                single_link(segments=n, discretization=discretization, payload=payload, link=link), count=count
            ).frequencies_hz
            for n in segments
        ]
    )
    return FrequencyConvergence(discretization, payload, segments, freqs, beam.frequencies_hz, beam.beta_L)


@dataclass(frozen=True, eq=False)
class WavelengthRule:
    """Frequency error of each mode at (at least) a given number of rods per wavelength.

    Mode k of the beam has wavelength lambda_k = 2 pi L / (beta_k L); mode k is
    computed with the fewest rods n_k that give at least ``rods_per_wavelength``.

    Attributes
    ----------
    discretization : str
    rods_per_wavelength : float
        The rule's count (13).
    segments : ndarray of int, (K,)
        n_k, rods of the link for mode k.
    actual_rods_per_wavelength : ndarray, (K,)
        2 pi n_k / (beta_k L).
    relative_error : ndarray, (K,)
        f_chain / f_beam - 1 of mode k at n_k rods.
    dispersion_error : float
        The same error predicted for a wave inside a uniform chain,
        (sin(x/2) / (x/2))^2 - 1, x = 2 pi / rods_per_wavelength: the chain's
        fourth difference has symbol (4 sin^2(x/2))^2 where the beam has x^4.
    """

    discretization: str
    rods_per_wavelength: float
    segments: np.ndarray
    actual_rods_per_wavelength: np.ndarray
    relative_error: np.ndarray
    dispersion_error: float

    def __post_init__(self) -> None:
        _frozen(self.segments, self.actual_rods_per_wavelength, self.relative_error)


def wavelength_rule(
    *,
    discretization: str,
    rods_per_wavelength: float = RULE_RODS_PER_WAVELENGTH,
    count: int = 3,
    link: LinkParams = LinkParams(),
) -> WavelengthRule:
    """Check the thumb rule "13 rods per wavelength" on the clamped-free link (no tip body)."""
    beam = cantilever_modes(length=link.length, mass=link.mass, EI=link.EI, count=count)
    segments = np.ceil(rods_per_wavelength * beam.beta_L / (2.0 * np.pi) - 1e-9).astype(int)
    chain = [
        natural_modes(single_link(segments=n, discretization=discretization, link=link), count=k + 1).frequencies_hz[k]
        for k, n in enumerate(segments)
    ]
    errors = np.array(chain) / beam.frequencies_hz - 1.0
    half = np.pi / rods_per_wavelength
    return WavelengthRule(
        discretization=discretization,
        rods_per_wavelength=float(rods_per_wavelength),
        segments=segments,
        actual_rods_per_wavelength=2.0 * np.pi * segments / beam.beta_L,
        relative_error=errors,
        dispersion_error=float((np.sin(half) / half) ** 2 - 1.0),
    )


# --------------------------------------------------------------------------------------
# Large static deflection
# --------------------------------------------------------------------------------------

ELASTICA_KINDS = ("tip_force", "end_moment")


@dataclass(frozen=True, eq=False)
class ElasticaComparison:
    """Static tips of one link (motor locked) against the exact elastica.

    One row per case: a rod count at a fixed load (a convergence study) or a
    load at a fixed rod count (a sweep).

    Attributes
    ----------
    discretization : str
    kind : str
        ``"tip_force"`` (dead force P along -y) or ``"end_moment"`` (couple M, +z).
    loads : ndarray, (S,)
        P L^2 / EI or M L / EI per case.
    segments : ndarray of int, (S,)
        Rod counts per case.
    tips : ndarray, (S, 2)
        Chain tip (x, y), m.
    exact_tips : ndarray, (S, 2)
        Elastica tip, m.
    length : float
        Link length L, m.
    shapes : tuple of ndarray
        Chain nodes (``statics.chain_points``), (P_s, 2) each, m.
    exact_shapes : tuple of ndarray
        Elastica centre lines, (101, 2) each, m.
    """

    discretization: str
    kind: str
    loads: np.ndarray
    segments: np.ndarray
    tips: np.ndarray
    exact_tips: np.ndarray
    length: float
    shapes: tuple[np.ndarray, ...] = field(repr=False)
    exact_shapes: tuple[np.ndarray, ...] = field(repr=False)

    def __post_init__(self) -> None:
        _frozen(self.loads, self.segments, self.tips, self.exact_tips, *self.shapes, *self.exact_shapes)

    @property
    def tip_error(self) -> np.ndarray:
        """|tip - exact tip| / L, (S,)."""
        return np.linalg.norm(self.tips - self.exact_tips, axis=1) / self.length

    @property
    def order(self) -> float:
        """Fitted order of ``tip_error`` in n (meaningful for a convergence study)."""
        return fitted_order(self.segments, self.tip_error)

    @property
    def local_order(self) -> np.ndarray:
        """Order between consecutive cases, (S - 1,) (meaningful for a convergence study)."""
        return local_orders(self.segments, self.tip_error)


def elastica_comparison(
    *,
    discretization: str,
    kind: str,
    loads,
    segments,
    link: LinkParams = LinkParams(),
) -> ElasticaComparison:
    """Equilibria (``statics.static_equilibrium``, motor locked) against the elastica.

    Parameters
    ----------
    discretization : str
    kind : {"tip_force", "end_moment"}
    loads : float or array_like, (S,)
        P L^2 / EI (force along -y) or M L / EI (couple); a scalar is repeated.
    segments : int or array_like, (S,)
        Rod counts; a scalar is repeated.
    link : LinkParams
        Length and EI of the link (the paper's by default).
    """
    if kind not in ELASTICA_KINDS:
        raise ValueError(f"kind must be one of {ELASTICA_KINDS}, got {kind!r}")
    loads, segments = np.broadcast_arrays(np.asarray(loads, dtype=float), np.asarray(segments, dtype=int))
    loads, segments = np.atleast_1d(loads).copy(), np.atleast_1d(segments).copy()
    L, EI = link.length, link.EI
    tips, exact, shapes, exact_shapes = [], [], [], []
    arms: dict[int, ArmModel] = {}
    for load, n in zip(loads, segments):
        arm = arms.setdefault(int(n), single_link(segments=int(n), discretization=discretization, link=link))
        if kind == "tip_force":
            eq = static_equilibrium(arm, force=(0.0, -load * EI / L**2))
            ref = elastica_tip_force(length=L, EI=EI, force=load * EI / L**2)
        else:
            eq = static_equilibrium(arm, moment=load * EI / L)
            ref = elastica_end_moment(length=L, EI=EI, moment=load * EI / L)
        tips.append(eq.tip)
        exact.append(ref.tip)
        shapes.append(chain_points(arm, eq.q))
        exact_shapes.append(np.array(ref.xy))
    return ElasticaComparison(
        discretization, kind, loads, segments, np.array(tips), np.array(exact), L, tuple(shapes), tuple(exact_shapes)
    )


# --------------------------------------------------------------------------------------
# Energy balance of a simulated motion
# --------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class EnergyBalance:
    """Energy bookkeeping of one simulated run, integrated from its samples.

    Work and dissipation are cumulative trapezoidal integrals of the powers at
    the samples (motor rates w = v[motor_v], damper rates v):

        motor_work(t)    = int u . w,                 cogging_work(t) = int tau_cg(theta) . w   (eq. 15)
        damping(t)       = int sum c v^2   (eq. 10),  friction(t)     = int tau_f . w           (eq. 14)

    Attributes
    ----------
    t : ndarray, (K,)
        Sample times, s.
    dt : float
        Sample spacing, s (``energy_study``: also the fixed integration step).
    kinetic, elastic : ndarray, (K,)
        Kinetic (eqs. 6-8) and elastic (eq. 9) energy, J.
    motor_work, cogging_work, damping, friction : ndarray, (K,)
        Cumulative integrals from 0, J.
    exchanged : float
        Energy passed through the motors, int sum_i |u_i w_i| dt, J: the scale of the residual.
    """

    t: np.ndarray
    dt: float
    kinetic: np.ndarray
    elastic: np.ndarray
    motor_work: np.ndarray
    cogging_work: np.ndarray
    damping: np.ndarray
    friction: np.ndarray
    exchanged: float

    def __post_init__(self) -> None:
        _frozen(self.t, self.kinetic, self.elastic, self.motor_work, self.cogging_work, self.damping, self.friction)

    @property
    def residual(self) -> np.ndarray:
        """Work in minus (stored + dissipated), (K,), J: zero for exact dynamics."""
        stored = (self.kinetic - self.kinetic[0]) + (self.elastic - self.elastic[0])
        return self.motor_work + self.cogging_work - stored - self.damping - self.friction

    @property
    def relative_residual(self) -> float:
        """max_t |residual| / exchanged."""
        return float(np.max(np.abs(self.residual)) / self.exchanged)


def energy_balance(arm: ArmModel, trajectory: Trajectory, *, disturbances: Disturbances) -> EnergyBalance:
    """Energy balance of a run of ``arm`` (simulated with ``disturbances``) from its samples."""
    t, q, v, z, u = trajectory.t, trajectory.q, trajectory.v, trajectory.z, trajectory.u
    w = v[:, arm.motor_v]
    motor = np.sum(u * w, axis=1)
    cogging = np.zeros_like(motor)
    if disturbances.cogging is not None:
        cogging = np.sum(cogging_torque(disturbances.cogging, q[:, arm.motor_v]) * w, axis=1)
    friction = np.sum(z * w, axis=1) if disturbances.friction is not None else np.zeros_like(motor)
    damping = np.sum(arm.damping * v**2, axis=1)

    def integral(power):
        return cumulative_trapezoid(power, t, initial=0.0)

    return EnergyBalance(
        t=t,
        dt=float(t[1] - t[0]),
        kinetic=np.array([kinetic_energy(arm, qk, vk) for qk, vk in zip(q, v)]),
        elastic=np.asarray(elastic_energy(arm, q)),
        motor_work=integral(motor),
        cogging_work=integral(cogging),
        damping=integral(damping),
        friction=integral(friction),
        exchanged=float(trapezoid(np.sum(np.abs(u * w), axis=1), t)),
    )


def paper_linear_torques(arm: ArmModel, *, table_dt: float = 1e-4) -> tuple[TorqueTable, float]:
    """The paper's linear case driven open loop by its rigid torques tau_0 (eq. 17, no pre-shaping).

    Returns the torque table on [0, t_f + extension] (eqs. 20-21, MODEL.md) and that duration, s.
    """
    lengths = np.linalg.norm(np.diff(np.vstack([[0.0, 0.0], arm.ends(arm.neutral())]), axis=0), axis=1)
    path = linear_path(*lengths)
    t = np.linspace(0.0, path.duration, int(round(path.duration / table_dt)) + 1)
    return TorqueTable(t, rigid_torques(arm, path, t)), path.duration


@dataclass(frozen=True, eq=False)
class EnergyStudy:
    """Energy balances of one motion: fixed steps, and the integrator's adaptive default.

    Attributes
    ----------
    fixed : tuple of EnergyBalance
        Fixed integration steps (``tol=None``), sampled at every step, coarsest first.
    adaptive : EnergyBalance
        ``simulate``'s defaults (adaptive step, ``DEFAULT_TOL``), sampled every ``adaptive.dt``.
    tol : float
        Tolerance of the adaptive run, m.
    """

    fixed: tuple[EnergyBalance, ...]
    adaptive: EnergyBalance
    tol: float

    @property
    def steps(self) -> np.ndarray:
        """Fixed steps, s, (S,)."""
        return np.array([e.dt for e in self.fixed])

    @property
    def orders(self) -> np.ndarray:
        """Order of the relative residual in the step between consecutive fixed steps, (S - 1,)."""
        return -local_orders(self.steps, [e.relative_residual for e in self.fixed])


def energy_study(
    arm: ArmModel,
    *,
    steps=ENERGY_STEPS,
    output_dt: float = 1e-3,
    disturbances: Disturbances = Disturbances.paper(),
) -> EnergyStudy:
    """Energy balance of the paper's linear case (``paper_linear_torques``).

    With fixed steps h (sampled at every step) the residual shrinks as the
    integrator and the quadrature converge; the adaptive run at ``simulate``'s
    defaults (sampled every ``output_dt``, s) is what a user gets.
    """
    table, duration = paper_linear_torques(arm)

    def balance(**kw):
        run = simulate(arm, duration=duration, controller=table, disturbances=disturbances, **kw)
        return energy_balance(arm, run, disturbances=disturbances)

    fixed = tuple(balance(output_dt=h, tol=None, dt=h) for h in sorted(steps, reverse=True))
    return EnergyStudy(fixed=fixed, adaptive=balance(output_dt=output_dt), tol=DEFAULT_TOL)


# --------------------------------------------------------------------------------------
# The paper's arm
# --------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ArmModes:
    """Lowest modes of an arm, motors locked and free, with their deflection shapes.

    Attributes
    ----------
    locked, free : NaturalModes
    x : ndarray, (P,)
        Abscissae of the nodes along the straight arm, m.
    locked_deflections, free_deflections : ndarray, (P, K)
        Transverse deflection of the mass-normalized mode shapes, m.
    """

    locked: NaturalModes
    free: NaturalModes
    x: np.ndarray
    locked_deflections: np.ndarray
    free_deflections: np.ndarray

    def __post_init__(self) -> None:
        _frozen(self.x, self.locked_deflections, self.free_deflections)


def arm_modes(arm: ArmModel, *, count: int = 6) -> ArmModes:
    """``count`` lowest modes of ``arm``, motors locked and free."""
    locked = natural_modes(arm, count=count, motors="locked")
    free = natural_modes(arm, count=count, motors="free")
    x, w_locked = mode_deflections(arm, locked.shapes)
    _, w_free = mode_deflections(arm, free.shapes)
    return ArmModes(locked, free, x, w_locked, w_free)


# --------------------------------------------------------------------------------------
# All of issue 6
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Check:
    """One "must show" of issue 6: a measured number against its band."""

    name: str
    measured: float
    lower: float
    upper: float
    unit: str = ""
    note: str = ""  # context printed beside it, e.g. the other discretization's value

    @property
    def passed(self) -> bool:
        return self.lower <= self.measured <= self.upper


@dataclass(frozen=True)
class ValidationSettings:
    """Sizes of the validation (issue 6's by default; smaller for a smoke run).

    ``reference_segments`` is added to ``segments`` in the convergence studies.
    """

    segments: tuple[int, ...] = ISSUE_SEGMENTS  # rods, convergence studies
    reference_segments: int = 99  # rods per link: must-show cases, sweeps, the paper's arm
    count: int = 3  # modes in the convergence studies
    arm_modes: int = 6  # modes of the paper's arm
    energy_steps: tuple[float, ...] = ENERGY_STEPS  # s

    def __post_init__(self) -> None:
        if len(self.segments) < 2 or any(n < 1 for n in self.segments):
            raise ValueError(f"segments needs at least two positive rod counts, got {self.segments!r}")
        if self.reference_segments < 4:
            raise ValueError(
                f"reference_segments must be at least 4 (a half circle needs n > pi), got {self.reference_segments!r}"
            )
        if not self.energy_steps or any(not (h > 0) for h in self.energy_steps):
            raise ValueError(f"energy_steps must be positive, got {self.energy_steps!r}")


@dataclass(frozen=True, eq=False)
class ValidationReport:
    """Everything ``run_validation`` measured; ``checks`` are issue 6's "must show"."""

    settings: ValidationSettings
    frequencies: tuple[FrequencyConvergence, ...]  # (discretization x payload)
    wavelength: tuple[WavelengthRule, ...]  # per discretization
    tip_force: tuple[ElasticaComparison, ...]  # convergence, per (discretization x load)
    end_moment: tuple[ElasticaComparison, ...]  # convergence at the half circle, per discretization
    moment_sweep: tuple[ElasticaComparison, ...]  # M L / EI up to pi at reference_segments, per discretization
    energy: EnergyStudy  # the paper's linear case, disturbances on
    paper_arm: tuple[ArmModes, ...]  # the paper's arm, per discretization (DISCRETIZATIONS order)
    checks: tuple[Check, ...]


def _find(items, **attributes):
    return next(i for i in items if all(getattr(i, k) == v for k, v in attributes.items()))


def run_validation(settings: ValidationSettings = ValidationSettings(), *, progress=None) -> ValidationReport:
    """Run every check of issue 6.

    Parameters
    ----------
    settings : ValidationSettings
    progress : callable (str) -> None, optional
        Told the name of each stage as it starts.
    """
    say = progress or (lambda _msg: None)
    n_ref = settings.reference_segments
    segments = tuple(sorted(set(settings.segments) | {n_ref}))
    say("clamped-free frequencies")
    frequencies = tuple(
        cantilever_convergence(discretization=d, segments=segments, payload=p, count=settings.count)
        for d in DISCRETIZATIONS
        for p in (NO_PAYLOAD, PAPER_PAYLOAD)
    )
    wavelength = tuple(wavelength_rule(discretization=d, count=settings.count) for d in DISCRETIZATIONS)
    say("elastica")
    tip_force = tuple(
        elastica_comparison(discretization=d, kind="tip_force", loads=load, segments=segments)
        for d in DISCRETIZATIONS
        for load in TIP_FORCE_LOADS
    )
    end_moment = tuple(
        elastica_comparison(discretization=d, kind="end_moment", loads=HALF_CIRCLE, segments=segments)
        for d in DISCRETIZATIONS
    )
    moment_sweep = tuple(
        elastica_comparison(
            discretization=d, kind="end_moment", loads=HALF_CIRCLE * np.array([0.25, 0.5, 0.75, 1.0]), segments=n_ref
        )
        for d in DISCRETIZATIONS
    )
    paper_arm, energy = [], None
    for d in DISCRETIZATIONS:
        say(f"the paper's arm, {d} discretization")
        links = tuple(replace(link, segments=n_ref, discretization=d) for link in ArmParams().links)
        arm = ArmModel.from_params(ArmParams(links=links))
        paper_arm.append(arm_modes(arm, count=settings.arm_modes))
        if d == "paper":
            say("energy balance of the paper's linear case")
            energy = energy_study(arm, steps=settings.energy_steps)
        del arm  # its pin.Data is large (64 nv^3 bytes): one at a time

    def at(study, values, n):
        return values[list(study.segments).index(n)]

    paper_free = _find(frequencies, discretization="paper", payload=NO_PAYLOAD)
    second_free = _find(frequencies, discretization="second_order", payload=NO_PAYLOAD)
    second_payload = _find(frequencies, discretization="second_order", payload=PAPER_PAYLOAD)
    force3 = {c.discretization: c for c in tip_force if c.loads[0] == 3.0}
    paper_force3 = 100 * at(force3["paper"], force3["paper"].tip_error, n_ref)
    checks = [
        Check(
            f"paper: mode 1 error at {n_ref} rods, no tip body",
            100 * at(paper_free, paper_free.relative_error, n_ref)[0],
            0.95,
            1.08,
            "%",
        ),
        Check("paper: fitted order of mode 1", paper_free.order[0], 0.9, 1.1),
        Check(
            f"second_order: magnitude of mode 1 error at {n_ref} rods, no tip body",
            100 * abs(at(second_free, second_free.relative_error, n_ref)[0]),
            0.0,
            0.01,
            "%",
        ),
        *(
            Check(f"second_order: fitted order of mode {k + 1}, {name}", study.order[k], 1.8, 2.2)
            for name, study in (("no tip body", second_free), ("paper payload", second_payload))
            for k in range(settings.count)
        ),
        Check(
            f"second_order: tip error at P L^2/EI = 3, {n_ref} rods",
            100 * at(force3["second_order"], force3["second_order"].tip_error, n_ref),
            0.0,
            0.1,
            "% of L",
            note=f"paper: {paper_force3:.4g} % of L",
        ),
        Check(
            "energy residual, paper's linear case, default integrator",
            100 * energy.adaptive.relative_residual,
            0.0,
            0.1,
            "% of exchanged",
            note=f"{energy.adaptive.exchanged:.4g} J exchanged",
        ),
    ]
    return ValidationReport(
        settings, frequencies, wavelength, tip_force, end_moment, moment_sweep, energy, tuple(paper_arm), tuple(checks)
    )
