"""Reference path of the time integration (fifth stage of the data flow): slow, simple, exact.

scipy's Radau at tight tolerance on the plain ``dynamics.forward_dynamics``, Jacobian
from Pinocchio's ABA derivatives (``dynamics.state_jacobian``); the tests compare the
fast ``integrate.simulate`` with it.
"""

from __future__ import annotations

import time

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.dynamics import (
    forward_dynamics,
    friction_state_rate,
    lock_armature,
    prescribed_forward_dynamics,
    state_jacobian,
)
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.simulation.integrate import (
    Controller,
    SimulationDiverged,
    check_initial_state,
    sample_times,
    with_drive,
    zero_input,
)
from flexarm_pin.simulation.prescribed import PrescribedMotion
from flexarm_pin.simulation.results import RunResult


def simulate_reference(
    arm: ArmModel,
    controller: Controller | None = None,
    *,
    duration: float,
    disturbances: Disturbances | None = None,
    output_dt: float = 1e-3,
    rtol: float = 1e-10,
    atol: float = 1e-10,
    q0=None,
    v0=None,
    z0=None,
    desired=None,
    data: pin.Data | None = None,
    prescribed: PrescribedMotion | None = None,
) -> RunResult:
    """Slow, simple reference: scipy ``solve_ivp`` Radau on the plain forward dynamics.

    Arguments as in ``simulate``, with Radau's tolerances ``rtol`` and ``atol`` for
    the stepping.  The controller is called with the exact state.  Prescribed motors
    get their accelerations ddtheta(t) (``dynamics.prescribed_forward_dynamics``), their
    angles follow by integration.  Use it to test ``simulate``.  ``n_steps`` counts
    Radau's accepted steps, ``meta["nfev"]`` its right-hand side evaluations.
    """
    times = sample_times(duration, output_dt)
    q, v, z = check_initial_state(arm, q0, v0, z0, prescribed)
    nv, n = arm.nv, arm.n_motors
    controller = zero_input(n) if controller is None else controller
    disturbances = Disturbances() if disturbances is None else disturbances
    data = arm.create_data() if data is None else data
    model = pin.Model(arm.model)  # its armature holds the prescribed joints
    driven = np.zeros(0, dtype=int) if prescribed is None else np.array(prescribed.motors)
    lock = lock_armature(arm, driven, data) if driven.size else np.zeros(0)

    def split(t, y):
        q, v, z = y[:nv], y[nv : 2 * nv], y[2 * nv :]
        return q, v, z, np.asarray(controller(t, q, v), dtype=float)

    def accelerations(t, q, v, z, u):
        """a (nv,) and the drive torques (n,)."""
        if prescribed is None:
            return forward_dynamics(arm, q, v, u, z, disturbances, data), np.zeros(0)
        return prescribed_forward_dynamics(
            arm, q, v, u, z, disturbances, driven=driven, ddtheta=prescribed(t)[2], lock=lock, model=model, data=data
        )

    def rhs(t, y):
        q, v, z, u = split(t, y)
        a, _ = accelerations(t, q, v, z, u)
        return np.concatenate([v, a, friction_state_rate(arm, v, z, disturbances)])

    def jac(t, y):
        """Exact Jacobian from Pinocchio's ABA derivatives (feedback terms of u neglected)."""
        q, v, z, u = split(t, y)
        j, _ = state_jacobian(arm, q, v, u, z, disturbances, data)
        if disturbances.friction is None:  # the friction states stay at z0: zero rows
            j = np.pad(j, ((0, n), (0, n)))
        return j

    wall0 = time.perf_counter()
    sol = solve_ivp(
        rhs, (0.0, times[-1]), np.concatenate([q, v, z]), method="Radau", dense_output=True, rtol=rtol, atol=atol,
        jac=jac if prescribed is None else None,  # the plant's Jacobian is not the constrained one: Radau's differences
    )  # fmt: skip
    if sol.status != 0:
        raise SimulationDiverged(float(sol.t[-1]), f"reference integrator failed: {sol.message}")
    wall = time.perf_counter() - wall0
    y = sol.sol(times).T
    qs, vs, zs = y[:, :nv], y[:, nv : 2 * nv], y[:, 2 * nv :]
    us, accs = np.empty((len(times), n)), np.empty((len(times), nv))
    for k, (t, qk, vk, zk) in enumerate(zip(times, qs, vs, zs, strict=True)):
        u = np.asarray(controller(t, qk, vk), dtype=float)
        accs[k], drive = accelerations(t, qk, vk, zk, u)
        us[k] = with_drive(u, driven, drive)
    meta = {"method": "radau", "rtol": rtol, "atol": atol, "nfev": int(sol.nfev)}
    return RunResult.from_samples(
        arm, times, qs, vs, zs, us, a=accs, desired=desired, data=data, n_steps=len(sol.t) - 1, wall_time_s=wall,
        meta=meta,
    )  # fmt: skip
