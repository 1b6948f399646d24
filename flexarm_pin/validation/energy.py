"""Energy balance of a simulated motion: motor and cogging work against the change of energy plus dissipation."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import cumulative_trapezoid, trapezoid

from flexarm_pin.control.controllers import TorqueTable
from flexarm_pin.control.rigid import rigid_torques
from flexarm_pin.control.trajectories import linear_path
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.dynamics import elastic_energy, gravity_energy, kinetic_energy
from flexarm_pin.model.torques import Disturbances, cogging_torque
from flexarm_pin.simulation.integrate import resolved_stepping, simulate
from flexarm_pin.simulation.results import RunResult
from flexarm_pin.simulation.stepping import Adaptive, Fixed, Stepping
from flexarm_pin.validation.common import frozen, local_orders

ENERGY_STEPS = (2e-3, 1e-3, 5e-4, 2.5e-4)  # s, fixed steps of the energy study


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
    kinetic, elastic, gravitational : ndarray, (K,)
        Kinetic (eqs. 6-8), elastic (eq. 9) and gravitational potential energy, J
        (the last is constant for a horizontal arm).
    motor_work, cogging_work, damping, friction : ndarray, (K,)
        Cumulative integrals from 0, J.
    exchanged : float
        Energy passed through the motors, int sum_i |u_i w_i| dt, J: the scale of the residual.
    """

    t: np.ndarray
    dt: float
    kinetic: np.ndarray
    elastic: np.ndarray
    gravitational: np.ndarray
    motor_work: np.ndarray
    cogging_work: np.ndarray
    damping: np.ndarray
    friction: np.ndarray
    exchanged: float

    def __post_init__(self) -> None:
        frozen(
            self.t, self.kinetic, self.elastic, self.gravitational, self.motor_work, self.cogging_work, self.damping,
            self.friction,
        )  # fmt: skip

    @property
    def residual(self) -> np.ndarray:
        """Work in minus (stored + dissipated), (K,), J: zero for exact dynamics."""
        stored = sum(e - e[0] for e in (self.kinetic, self.elastic, self.gravitational))
        return self.motor_work + self.cogging_work - stored - self.damping - self.friction

    @property
    def relative_residual(self) -> float:
        """max_t |residual| / exchanged."""
        return float(np.max(np.abs(self.residual)) / self.exchanged)


def energy_balance(arm: ArmModel, trajectory: RunResult, *, disturbances: Disturbances) -> EnergyBalance:
    """Energy balance of a run of ``arm`` (simulated with ``disturbances``) from its samples."""
    q, v = trajectory.joint_states("the energy balance")
    t, z, u = trajectory.t, trajectory.z, trajectory.u
    w = v[:, arm.motor_v]
    motor = np.sum(u * w, axis=1)
    cogging = np.zeros_like(motor)
    if disturbances.cogging is not None:
        cogging = np.sum(cogging_torque(disturbances.cogging, q[:, arm.motor_v]) * w, axis=1)
    friction = np.sum(z * w, axis=1) if disturbances.friction is not None and z is not None else np.zeros_like(motor)
    damping = np.sum(arm.damping * v**2, axis=1)
    data = arm.create_data()

    def integral(power):
        return cumulative_trapezoid(power, t, initial=0.0)

    return EnergyBalance(
        t=t,
        dt=float(t[1] - t[0]),
        kinetic=np.array([kinetic_energy(arm, qk, vk, data) for qk, vk in zip(q, v, strict=True)]),
        elastic=np.asarray(elastic_energy(arm, q)),
        gravitational=np.array([gravity_energy(arm, qk, data) for qk in q]),
        motor_work=integral(motor),
        cogging_work=integral(cogging),
        damping=integral(damping),
        friction=integral(friction),
        exchanged=float(trapezoid(np.sum(np.abs(u * w), axis=1), t)),
    )


def paper_linear_torques(arm: ArmModel, *, table_dt: float = 1e-4) -> tuple[TorqueTable, float]:
    """The paper's linear case driven open loop by its rigid torques tau_0 (eq. 17, no pre-shaping).

    Returns the torque table on [0, t_f + extension] (eqs. 20-21, docs/model.md) and that duration, s.
    """
    path = linear_path.for_arm(arm)
    t = np.linspace(0.0, path.duration, int(round(path.duration / table_dt)) + 1)
    return TorqueTable(t, rigid_torques(arm, path, t)), path.duration


@dataclass(frozen=True, eq=False)
class EnergyStudy:
    """Energy balances of one motion: fixed steps, and the integrator's adaptive default.

    Attributes
    ----------
    fixed : tuple of EnergyBalance
        Fixed integration steps (``stepping.Fixed``), sampled at every step, coarsest first.
    adaptive : EnergyBalance
        ``simulate``'s defaults (adaptive step, ``DEFAULT_TOL``), sampled every ``adaptive.dt``.
    tol : float
        Tolerance of the adaptive run, m.
    integrator : dict
        The adaptive run's resolved settings (``integrate.resolved_stepping``).
    """

    fixed: tuple[EnergyBalance, ...]
    adaptive: EnergyBalance
    tol: float
    integrator: dict = field(default_factory=dict)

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
    data = arm.create_data()

    def balance(output_dt: float, stepping: Stepping) -> EnergyBalance:
        run = simulate(
            arm, table, duration=duration, disturbances=disturbances, stepping=stepping, output_dt=output_dt, data=data
        )
        return energy_balance(arm, run, disturbances=disturbances)

    fixed = tuple(balance(h, Fixed(h)) for h in sorted(steps, reverse=True))
    adaptive = Adaptive()
    return EnergyStudy(
        fixed=fixed, adaptive=balance(output_dt, adaptive), tol=adaptive.tol, integrator=resolved_stepping(arm, adaptive)
    )
