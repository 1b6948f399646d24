"""Dead tip loads on the arm, their potential, and the torque imbalance of an operating point.

parameters -> URDF -> Pinocchio model -> (this module) loads -> ``statics`` equilibria

A dead tip load w = (F, M) (a force F of fixed direction in the plane and a couple M, both in
the world frame) acts at the tip frame ``link{N}_end``; its generalized force is J(q)^T w
(``tip_load_torque``, with its exact derivative).  Dead loads are conservative: with the
springs (eq. 9), constant motor torques u and gravity they have the potential Pi(q) of
``statics`` (``potential_energy``).  ``torque_imbalance`` and ``configuration_record`` describe
an operating point as the modes and linear-model outputs carry it.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from flexarm_pin.errors import ModelError
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.dynamics import gravity_energy


def tip_load_torque(arm: ArmModel, q: np.ndarray, *, force, moment: float = 0.0, data: pin.Data | None = None):
    """Generalized force of a dead tip load and its derivative (planar serial chain).

    With p_j the origin of joint j (all turning about z) and p the tip,

        tau_j = ((p - p_j) x F)_z + M,       i.e. J^T (F, M),
        dtau_j / dq_k = -(p - p_max(j, k)) . F,

    since d(p - p_j)/dq_k = e_z x (p - p_max(j, k)) and (e_z x d) x F = -(d . F) e_z.
    The derivative is symmetric, as it must be for a conservative load.

    Parameters
    ----------
    arm : ArmModel
    q : ndarray, (nv,)
        Relative joint angles, rad.
    force : array_like, (2,)
        Tip force (F_x, F_y) in the world frame, N.
    moment : float
        Tip couple about z, N m.
    data : pinocchio.Data, optional
        Scratch space (``ArmModel.create_data``), a new one if omitted.

    Returns
    -------
    tau : ndarray, (nv,)
        J(q)^T w, N m.
    G : ndarray, (nv, nv)
        d tau / d q, N m/rad.
    """
    if not arm.end_frames:
        raise ModelError("the arm has no link{i}_end frames: no tip to load")
    points = arm.nodes(q, data)[:, :2]
    force = np.asarray(force, dtype=float)
    lever = points[-1] - points[:-1]
    tau = lever[:, 0] * force[1] - lever[:, 1] * force[0] + moment
    along = lever @ force
    index = np.arange(arm.nv)
    G = -along[np.maximum.outer(index, index)]
    return tau, G


def potential_energy(
    arm: ArmModel,
    q: np.ndarray,
    *,
    force,
    moment: float = 0.0,
    motor_torque=None,
    gravity: float = 1.0,
    data: pin.Data | None = None,
) -> float:
    """Pi(q) of the ``statics`` module docstring, J: springs (eq. 9) minus the work of the loads from q = 0.

    Parameters
    ----------
    arm : ArmModel
    q : ndarray, (nv,)
        Relative joint angles, rad.
    force : array_like, (2,)
        Dead tip force, N.
    moment : float
        Tip couple, N m.
    motor_torque : array_like, (N,), optional
        Constant motor torques, N m (none by default).
    gravity : float
        Factor on the model's gravity (1: as it is).
    data : pinocchio.Data, optional
        Scratch space (``ArmModel.create_data``), a new one if omitted.
    """
    data = arm.create_data() if data is None else data
    tip = arm.ends(q, data)[-1] - arm.ends(arm.neutral(), data)[-1]
    work = np.asarray(force, dtype=float) @ tip + moment * float(np.sum(q))
    if motor_torque is not None:
        work += float(np.asarray(motor_torque, dtype=float) @ q[arm.motor_v])
    if arm.has_gravity:
        work -= gravity * (gravity_energy(arm, q, data) - gravity_energy(arm, arm.neutral(), data))
    return float(np.sum(arm.stiffness * (1.0 - np.cos(q)))) - work


def torque_imbalance(arm: ArmModel, q: np.ndarray, *, held_motors=(), data: pin.Data | None = None) -> float:
    """Largest torque imbalance kappa sin q + g(q) at rest on the joints not held, N m (no tip load, no motor torque).

    Parameters
    ----------
    arm : ArmModel
    q : ndarray, (nv,)
        Relative joint angles, rad.
    held_motors : sequence of int
        Motors (numbered from 1) whose torque holds them: their joints are left out.
    data : pinocchio.Data, optional
        Scratch space (``ArmModel.create_data``), a new one if omitted.
    """
    data = arm.create_data() if data is None else data
    q = np.asarray(q, dtype=float)
    r = arm.stiffness * np.sin(q)
    if arm.has_gravity:
        r = r + pin.computeGeneralizedGravity(arm.model, data, q)
    free = np.setdiff1d(np.arange(arm.nv), [arm.motor_v[i - 1] for i in held_motors])
    return float(np.max(np.abs(r[free]), initial=0.0))


def configuration_record(
    arm: ArmModel, q: np.ndarray, *, equilibrium: bool, held_motors=(), residual: float | None = None
) -> dict:
    """The operating point an output is about, as JSON-ready values.

    Parameters
    ----------
    arm : ArmModel
    q : ndarray, (nv,)
        The configuration, rad.
    equilibrium : bool
        Whether q came from the equilibrium search (``static_equilibrium``).
    held_motors : sequence of int
        Motors (numbered from 1) held at their angles (locked, or by constant torques).
    residual : float, optional
        Largest torque imbalance on the joints not held, N m; ``torque_imbalance`` by default.

    Returns
    -------
    dict
        ``motor_angles`` (rad, (N,)), ``q`` (rad, (nv,)), ``equilibrium``,
        ``equilibrium_residual`` (N m) and ``held_motors`` (motor numbers from 1).
    """
    q = np.asarray(q, dtype=float)
    held = sorted(int(i) for i in held_motors)
    if residual is None:
        residual = torque_imbalance(arm, q, held_motors=held)
    return {
        "motor_angles": q[arm.motor_v].tolist(),
        "q": q.tolist(),
        "equilibrium": bool(equilibrium),
        "equilibrium_residual": float(residual),
        "held_motors": held,
    }
