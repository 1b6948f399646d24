"""Forward dynamics of the plant: joint torques -> accelerations through Pinocchio's ABA.

The plant is  M(q) a + nle(q, v) = B (u + tau_cg(theta) - tau_f) + tau_spring(q) + tau_damper(v)
(eqs. 11-15 in the relative coordinates of the URDF), with the friction states
tau_f following eq. 14; nle includes the gravity of the plane of motion (``model.gravity``).
This module is the plain, obvious evaluation used by the
reference integrator and the tests; the fast stepper in ``integrate`` solves the
same equations with the stiff terms implicit.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.torques import (
    Disturbances,
    cogging_slope,
    cogging_torque,
    damper_torque,
    friction_rate,
    friction_rate_jacobian,
    spring_energy,
    spring_torque,
)


def motor_disturbance(dist: Disturbances, theta: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Torque added to each motor by cogging (eq. 15) minus friction (eq. 14), (N,), N m."""
    out = np.zeros_like(theta)
    if dist.cogging is not None:
        out += cogging_torque(dist.cogging, theta)
    if dist.friction is not None:
        out -= z
    return out


def joint_torque(arm: ArmModel, q, v, u, z, dist: Disturbances) -> np.ndarray:
    """All generalized forces except inertia: B (u + disturbance) + spring + damper, (nv,), N m."""
    theta = q[arm.motor_v]
    return arm.B @ (u + motor_disturbance(dist, theta, z)) + spring_torque(arm.stiffness, q) + damper_torque(arm.damping, v)


def friction_state_rate(arm: ArmModel, v, z, dist: Disturbances) -> np.ndarray:
    """dtau_f/dt of eq. 14 for every motor, (N,), N m/s; zero when friction is off."""
    if dist.friction is None:
        return np.zeros_like(z)
    return friction_rate(dist.friction, v[arm.motor_v], z)


def forward_dynamics(arm: ArmModel, q, v, u, z, dist: Disturbances, data: pin.Data | None = None) -> np.ndarray:
    """Joint accelerations a (nv,), rad/s^2, from ABA with every torque injected."""
    data = arm.create_data() if data is None else data
    return pin.aba(arm.model, data, q, v, joint_torque(arm, q, v, u, z, dist)).copy()


LOCK_FACTOR = 1.0e7  # armature of a driven joint, times the rigid inertia about it (see ``lock_armature``)


def lock_armature(arm: ArmModel, driven: np.ndarray, data: pin.Data | None = None) -> np.ndarray:
    """Armature A (kg m^2) that holds the joint of each driven motor on its prescribed acceleration, (n,).

    With A added to M_jj and A a_j* to the torque on joint j, the solution has
    a_j = a_j* - tau_d / A, and tau_d = A (a_j* - a_j) is exactly the torque the drive
    applies (every other row of M a = tau is untouched).  A is LOCK_FACTOR times M_jj at
    the straight configuration (the inertia of everything outboard of j about it, an
    upper bound of the articulated inertia the drive sees): the acceleration's deviation
    is then 1e-7 of its size, and the rounding of A (a_j* - a_j) about 1e-9 of tau_d.
    """
    M = pin.crba(arm.model, arm.create_data() if data is None else data, arm.neutral())
    return LOCK_FACTOR * np.maximum(np.diag(M)[arm.motor_v[driven]], np.finfo(float).tiny)


def prescribed_forward_dynamics(
    arm: ArmModel, q, v, u, z, dist: Disturbances, *, driven, ddtheta, lock, model: pin.Model, data: pin.Data
) -> tuple[np.ndarray, np.ndarray]:
    """Accelerations a (nv,) with the driven motors (0-based indices ``driven``) on their
    accelerations ``ddtheta``, and the drive torques (n,), N m, that keep them there
    (``lock_armature``); ``u`` (N,) acts on the other motors.

    ``model`` is a private copy of ``arm.model`` whose armature this overwrites.
    """
    driven_v = arm.motor_v[driven]
    u = np.array(u, dtype=float)
    u[driven] = 0.0
    tau = joint_torque(arm, q, v, u, z, dist)
    tau[driven_v] += lock * ddtheta
    armature = np.zeros(arm.nv)
    armature[driven_v] = lock
    model.armature = armature
    a = pin.aba(model, data, q, v, tau).copy()
    return a, lock * (ddtheta - a[driven_v])


def kinetic_energy(arm: ArmModel, q, v, data: pin.Data | None = None) -> float:
    """Kinetic energy (eqs. 6-8), J."""
    data = arm.create_data() if data is None else data
    return float(pin.computeKineticEnergy(arm.model, data, q, v))


def gravity_energy(arm: ArmModel, q, data: pin.Data | None = None) -> float:
    """Potential energy of gravity, -sum m g . c (Pinocchio's model gravity), J; constant in a horizontal plane."""
    data = arm.create_data() if data is None else data
    return float(pin.computePotentialEnergy(arm.model, data, q))


def elastic_energy(arm: ArmModel, q) -> np.ndarray:
    """Elastic energy of the springs (eq. 9), J; q (..., nv)."""
    return spring_energy(arm.stiffness, q)


def state_jacobian(arm: ArmModel, q, v, u, z, dist: Disturbances, data: pin.Data | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Exact derivatives of the plant's right-hand side f(y, u), y = (q, v, tau_f).

    Pinocchio's ABA derivatives give da/dq and da/dv at the injected torque; the
    spring, damper and cogging terms enter through M^-1 times their own exact
    derivatives (eqs. 9, 10, 15), the friction states through eq. 14's partials.

    Returns
    -------
    J : ndarray, (2 nv + N_f, 2 nv + N_f)
        df/dy; N_f = N with friction, 0 without (no friction states).
    G : ndarray, (2 nv + N_f, N)
        df/du.
    """
    data = arm.create_data() if data is None else data
    nv, n = arm.nv, arm.n_motors
    nz = n if dist.friction is not None else 0
    da_dq, da_dv, minv = pin.computeABADerivatives(arm.model, data, q, v, joint_torque(arm, q, v, u, z, dist))
    dtau_dq = -arm.stiffness * np.cos(q)
    if dist.cogging is not None:
        dtau_dq[arm.motor_v] += cogging_slope(dist.cogging, q[arm.motor_v])
    J = np.zeros((2 * nv + nz, 2 * nv + nz))
    J[:nv, nv : 2 * nv] = np.eye(nv)
    J[nv : 2 * nv, :nv] = da_dq + minv * dtau_dq
    J[nv : 2 * nv, nv : 2 * nv] = da_dv - minv * arm.damping
    G = np.zeros((2 * nv + nz, n))
    G[nv : 2 * nv] = minv @ arm.B
    if dist.friction is not None:
        J[nv : 2 * nv, 2 * nv :] = -G[nv : 2 * nv]
        gw, gz = friction_rate_jacobian(dist.friction, v[arm.motor_v], z)
        J[2 * nv + np.arange(n), nv + arm.motor_v] = gw
        J[2 * nv + np.arange(n), 2 * nv + np.arange(n)] = gz
    return J, G


def holding_torques(
    arm: ArmModel, q: np.ndarray, *, disturbances: Disturbances = Disturbances(), data: pin.Data | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Motor torques u0 that hold the arm at rest at q, and the torque imbalance left elsewhere.

    Returns
    -------
    u0 : ndarray, (N,), N m
        B^T (g(q) - spring(q)) - cogging(theta): what the motors must supply (g from
        Pinocchio's RNEA at rest: gravity, if the model has it).
    residual : ndarray, (nv,), N m
        g(q) - spring(q) - B (u0 + cogging) on every joint: zero on the motors, and zero
        elsewhere exactly when q is a static equilibrium.
    """
    zero = np.zeros(arm.nv)
    g = pin.rnea(arm.model, arm.create_data() if data is None else data, q, zero, zero).copy()
    need = g - spring_torque(arm.stiffness, q)
    cog = np.zeros(arm.n_motors) if disturbances.cogging is None else cogging_torque(disturbances.cogging, q[arm.motor_v])
    u0 = arm.B.T @ need - cog
    return u0, need - arm.B @ (u0 + cog)
