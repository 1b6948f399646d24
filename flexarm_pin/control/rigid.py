"""Rigid reference torques tau_0 of eq. 17 (a side input of the control stage).

parameters -> URDF -> Pinocchio model -> torques and controllers -> integrator -> results
                            |                   ^
                            +-- rigid model ----+  (this module: tau_0 for the pre-shaping)

The rigid reference is the same arm with every pseudo-joint locked straight
(``pinocchio.buildReducedModel`` at q = 0): for the paper's arm, a 2R robot with
the same mass distribution (nodes, hubs, payload).  Its inverse dynamics (RNEA)
along the desired joint path gives tau_0 directly on the motor joints
(docs/model.md, "Choices the paper leaves open").  Gravity in the plane of motion (an
arm with ``gravity``) is in the reduced model, so RNEA includes it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from flexarm_pin.control.controllers import TorqueTable
from flexarm_pin.control.trajectories import TipPath, joint_desired
from flexarm_pin.errors import ConfigError
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.simulation.integrate import sample_times


@dataclass(frozen=True, eq=False)
class RigidArm:
    """The arm with its pseudo-joints locked straight: one revolute joint per motor.

    Attributes
    ----------
    model : pinocchio.Model
        Reduced model, nq = nv = N (the motors, base to tip); joint k is motor k.
    """

    model: pin.Model

    @classmethod
    def from_arm(cls, arm: ArmModel) -> RigidArm:
        """Lock every non-motor joint of ``arm`` at its straight rest angle 0."""
        motor_joints = {j for j in range(1, arm.model.njoints) if arm.model.joints[j].idx_v in set(arm.motor_v)}
        locked = [j for j in range(1, arm.model.njoints) if j not in motor_joints]
        return cls(pin.buildReducedModel(arm.model, locked, arm.neutral()))

    @property
    def n_motors(self) -> int:
        return self.model.nv

    def inverse_dynamics(self, theta, dtheta, ddtheta) -> np.ndarray:
        """Motor torques that move the rigid arm along a joint path (RNEA).

        Parameters
        ----------
        theta, dtheta, ddtheta : array_like, shape (K, N)
            Motor angles (relative, eq. 1), rad; rates, rad/s; accelerations, rad/s^2.

        Returns
        -------
        ndarray, shape (K, N)
            tau_0, N m.
        """
        arrays = [np.atleast_2d(np.asarray(x, dtype=float)) for x in (theta, dtheta, ddtheta)]
        n = self.n_motors
        for name, x in zip(("theta", "dtheta", "ddtheta"), arrays, strict=True):
            if x.ndim != 2 or x.shape[1] != n or x.shape != arrays[0].shape:
                raise ConfigError(f"{name} must have shape (K, {n}) like theta, got {x.shape}")
        data = self.model.createData()
        return np.array([pin.rnea(self.model, data, q, v, a) for q, v, a in zip(*arrays, strict=True)]).reshape(-1, n)


def rigid_torques(arm: ArmModel, path: TipPath, t) -> np.ndarray:
    """tau_0(t) of eq. 17: rigid inverse dynamics along the desired 2R joint path.

    Parameters
    ----------
    arm : ArmModel
        A two-motor arm (the desired path is a 2R one).
    path : TipPath
        Desired tip path (eqs. 20-22); the joint path is its rigid inverse kinematics.
    t : array_like, shape (K,)
        Times, s.

    Returns
    -------
    ndarray, shape (K, 2)
        Rigid reference motor torques, N m.
    """
    if arm.n_motors != 2:
        raise ConfigError(f"the paper's desired paths need a two-link arm, got {arm.n_motors} motors")
    return RigidArm.from_arm(arm).inverse_dynamics(*joint_desired(path, t))


class RigidFeedforward(TorqueTable):
    """The feedforward tau_0 of eq. 17 as a controller: ``rigid_torques`` tabulated on a sample grid.

    ``RigidFeedforward(arm, path)`` is ``TorqueTable(t, rigid_torques(arm, path, t))`` with
    t = ``integrate.sample_times(path.duration, sample_dt)`` (s); zero torque after the path.
    """

    def __init__(self, arm: ArmModel, path: TipPath, *, sample_dt: float = 1e-3):
        t = sample_times(path.duration, sample_dt)
        super().__init__(t, rigid_torques(arm, path, t))
