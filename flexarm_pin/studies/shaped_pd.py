"""A classically shaped rigid reference under PD: the "ZVD + PD" run of a paper case.

desired path -> rigid joint path and torques tau_0 (rigid) -> ZVD shaper (shapers) -> PD of eq. 19 -> integrator

The ZVD shaper is designed on the lowest mode of the arm closed by the PD (the linear
model at rest at the motor angles of mid-path, t_f / 2, links straight:
``linearize.with_motor_pd``), and convolved with the rigid joint angles, rates and
torques tau_0; the PD tracks the shaped joint path with the shaped tau_0 as
feedforward.  The shaper delays the move by one damped period of that mode, so the run
lasts t_f + delay + extension; the desired path it is compared with is the unshaped
one (held at its end point).
"""

from __future__ import annotations

from dataclasses import asdict

import numpy as np
import pinocchio as pin

from flexarm_pin.control.controllers import JointPD, JointReference, TorqueTable
from flexarm_pin.control.rigid import rigid_torques
from flexarm_pin.control.trajectories import TipPath, joint_desired
from flexarm_pin.design.linear import linearize, motor_configuration, with_motor_pd
from flexarm_pin.design.shapers import Shaper, zvd
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.simulation.integrate import sample_times, simulate
from flexarm_pin.simulation.results import RunResult
from flexarm_pin.simulation.stepping import Stepping


def zvd_design(arm: ArmModel, path: TipPath, *, kp, kd, data: pin.Data | None = None) -> tuple[Shaper, float, float]:
    """The ZVD shaper of the module docstring, with its design mode (f Hz, zeta); ``data``: scratch Data of ``arm``."""
    theta_mid = joint_desired(path, np.array([path.t_f / 2]))[0][0]
    closed = with_motor_pd(linearize(arm, q=motor_configuration(arm, theta_mid), data=data), arm, kp=kp, kd=kd)
    f, zeta = closed.oscillatory_modes()
    return zvd(f[0], zeta[0]), float(f[0]), float(zeta[0])


def shaped_pd_run(
    arm: ArmModel,
    path: TipPath,
    *,
    kp,
    kd,
    disturbances: Disturbances,
    output_dt: float,
    stepping: Stepping | None = None,
    data: pin.Data | None = None,
    check: bool = False,
) -> RunResult:
    """Simulate the shaped rigid reference under PD (gains kp, kd, (N,)) and return the run
    (``check``: with its accuracy estimate, ``simulate(check=True)``)."""
    shaper, f, zeta = zvd_design(arm, path, kp=kp, kd=kd, data=data)
    duration = path.t_f + shaper.duration + path.extension
    t = sample_times(duration, output_dt)
    theta, dtheta, _ = joint_desired(path, t)
    tau0 = rigid_torques(arm, path, t)
    reference = JointReference(t, shaper.apply(t, theta), shaper.apply(t, dtheta))
    controller = TorqueTable(t, shaper.apply(t, tau0)) + JointPD(reference, arm.motor_v, kp=kp, kd=kd)
    run = simulate(
        arm, controller, duration=t[-1], disturbances=disturbances, stepping=stepping, output_dt=output_dt,
        desired=path, data=data, check=check,
    )  # fmt: skip
    meta = {
        "case": path.kind,
        "t_f": path.t_f,
        "extension": path.extension,
        "run": "zvd_pd",
        "kp": np.asarray(kp).tolist(),
        "kd": np.asarray(kd).tolist(),
        "disturbances": asdict(disturbances),
        "shaper": {"name": shaper.name, "amplitudes": shaper.amplitudes, "times_s": shaper.times},
        "design_mode": {"frequency_hz": f, "damping_ratio": zeta},
    }
    return run.replace(meta={**run.meta, **meta})
