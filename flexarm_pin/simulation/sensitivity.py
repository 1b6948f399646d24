"""Sensitivities of a run's link ends to its motor torques (linearized dynamics along the run).

parameters -> URDF -> model -> torques -> integrator -> results
                                  |                        |
                                  +--- this module --------+  d(link ends)/d(torque parameters)

Along a sampled run (q_k, v_k, u_k) without disturbances the plant of
``dynamics`` (M a + nle = B u - kappa sin q - c v, eqs. 9-13) is linearized with
Pinocchio's ABA derivatives:

    d(dq)/dt = dv,   d(dv)/dt = A_q dq + A_v dv + M^{-1} B du,
    A_q = da/dq|_tau - M^{-1} diag(kappa cos q),   A_v = da/dv|_tau - M^{-1} diag(c).

For torques u = u_0 + C(t) x with a parameter vector x (P,), the sensitivities
S = d(q, v)/dx (2 nv x P) obey that linear system with du = C(t) and S(0) = 0;
it is integrated on the run's uniform samples with BDF2 (BDF1 on the first
step), like the integrator, which damps the stiff spring modes instead of letting
them ring.  The link ends' sensitivities follow from the frame Jacobians.  The
samples' linear interpolation stands in for the run, so the result carries an
O(h^2) discretization error; tests/test_sensitivity.py checks it against finite
differences of full simulations.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from flexarm_pin.errors import ConfigError
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.torques import damper_torque, spring_torque


def end_sensitivities(arm: ArmModel, t, q, v, u, du_dx) -> np.ndarray:
    """d(link ends)/dx along a run of the plant (no disturbances), by its linearization.

    Parameters
    ----------
    arm : ArmModel
    t : array_like, shape (K,)
        Uniform sample times of the run, s, starting at rest (S(t_0) = 0).
    q, v : array_like, shape (K, nv)
        The run's joint angles (rad) and rates (rad/s) at t.
    u : array_like, shape (K, N)
        Commanded motor torques at t, N m.
    du_dx : array_like, shape (K, N, P)
        Their derivatives with respect to the P parameters, N m per unit of x.

    Returns
    -------
    ndarray, shape (K, N_ends, 2, P)
        d(x, y of every link end)/dx, m per unit of x.
    """
    t = np.asarray(t, dtype=float)
    q, v, u, du_dx = (np.asarray(x, dtype=float) for x in (q, v, u, du_dx))
    k_total, nv = q.shape
    if (
        v.shape != q.shape
        or u.shape != (k_total, arm.n_motors)
        or du_dx.shape[:2] != (k_total, arm.n_motors)
        or t.shape != (k_total,)
    ):
        raise ConfigError(f"t, q, v, u, du_dx must have K = {k_total} samples of shape (,), (nv,), (nv,), (N,), (N, P)")
    if k_total < 2 or not np.allclose(np.diff(t), t[1] - t[0], rtol=1e-9, atol=0.0):
        raise ConfigError("t must hold at least two uniform samples")
    h = t[1] - t[0]
    model, data = arm.model, arm.model.createData()
    n_cols = du_dx.shape[2]
    out = np.zeros((k_total, len(arm.end_frames), 2, n_cols))
    s_q, s_v = np.zeros((nv, n_cols)), np.zeros((nv, n_cols))
    prev_q, prev_v = s_q, s_v
    eye = np.eye(nv)
    for k in range(1, k_total):
        tau = arm.B @ u[k] + spring_torque(arm.stiffness, q[k]) + damper_torque(arm.damping, v[k])
        dq, dv, minv = pin.computeABADerivatives(model, data, q[k], v[k], tau)
        a_q = dq - minv * (arm.stiffness * np.cos(q[k]))[None, :]
        a_v = dv - minv * arm.damping[None, :]
        force = minv[:, arm.motor_v] @ du_dx[k]
        if k == 1:  # BDF1 from rest
            gamma, bar_q, bar_v = h, s_q, s_v
        else:  # BDF2: y1 = (4 y0 - y_-1) / 3 + (2 h / 3) f(y1)
            gamma = 2.0 * h / 3.0
            bar_q, bar_v = (4.0 * s_q - prev_q) / 3.0, (4.0 * s_v - prev_v) / 3.0
        new_v = np.linalg.solve(eye - gamma * a_v - gamma**2 * a_q, bar_v + gamma * (a_q @ bar_q + force))
        prev_q, prev_v = s_q, s_v
        s_q, s_v = bar_q + gamma * new_v, new_v
        pin.computeJointJacobians(model, data, q[k])
        for i, frame in enumerate(arm.end_frames):
            out[k, i] = pin.getFrameJacobian(model, data, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:2] @ s_q
    return out
