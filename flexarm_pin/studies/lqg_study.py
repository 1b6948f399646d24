"""The paper's straight-line case under LQG, plain PD and pre-shaped + PD, friction and cogging on.

linearize -> reduce -> lqg -> integrator -> (this module) comparison table

The LQG: the arm linearized at rest at the motor angles of mid-path (t_f / 2, links
straight), reduced to its rigid modes and the ``flexible_modes`` lowest flexible ones
(``reduce.modal_truncation``), measuring the motor angles and the root moments, with
the performance on the tip position and the motor angles; its feedforward is the
rigid torques tau_0 (``rigid``) and its reference the rigid motion.  Plain PD is the
paper's baseline (``paper.KP``, ``paper.KD_PD`` on the rigid joint path).  Pre-shaped
+ PD is read from a ``flexarm paper linear`` output directory (its
``preshaped_pd.npz``), as its optimization takes minutes.  ZVD + PD is ``shaped_pd``
(the rigid reference shaped on the lowest mode of the PD loop of eq. 19), whose run is
longer by the shaper's delay.  All runs have the paper's friction and cogging and cover
[0, t_f + extension] (0.5 s, the paper's, by default; pre-shaped + PD always 0.5 s).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flexarm_pin.control.controllers import JointPD, JointReference, TorqueTable
from flexarm_pin.control.rigid import rigid_torques
from flexarm_pin.control.trajectories import joint_desired
from flexarm_pin.design.linear import linearize, motor_configuration
from flexarm_pin.design.lqg import MEASURED, LQGController, LQGDesign, design_lqg, reference_states
from flexarm_pin.design.reduce import modal_truncation
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.simulation.integrate import Controller, simulate
from flexarm_pin.simulation.results import RunResult
from flexarm_pin.studies.paper import KD, KD_PD, KP, case_path
from flexarm_pin.studies.shaped_pd import shaped_pd_run

SAMPLE_TIME = 1e-3  # s, the LQG's sampling
FLEXIBLE_MODES = (
    16  # flexible modes kept in the design model (with the 2 rigid ones); with 4 or 8 the 2 x 99 loop is unstable (spillover)
)
TIP_WEIGHT = 1e5  # 1/m^2 on each tip coordinate
ANGLE_WEIGHT = 1e2  # 1/rad^2 on each motor angle
INPUT_WEIGHT = 1e-2  # 1/(N m)^2 on each motor torque
TORQUE_NOISE = 0.2  # N m, the size of friction and cogging
MEASUREMENT_NOISE = (1e-4, 1e-3)  # rad (encoders), N m (strain gauges)
SETTLED = 0.01  # relative tip error under which a run counts as settled


@dataclass(frozen=True)
class Row:
    """Figures of merit of one run."""

    controller: str
    max_rel_tip_error: float
    peak_torque: tuple[float, ...]  # N m, max |tau_i| commanded
    settling_time_s: float | None  # last time the relative tip error exceeds SETTLED; None if it ends above
    final_rel_tip_error: float


def figures(name: str, run: RunResult) -> Row:
    err = run.relative_tip_error()
    above = np.flatnonzero(err > SETTLED)
    settle = 0.0 if above.size == 0 else (None if above[-1] == len(err) - 1 else float(run.t[above[-1] + 1]))
    return Row(name, float(err.max()), tuple(np.abs(run.u).max(axis=0).tolist()), settle, float(err[-1]))


def paper_lqg(arm: ArmModel, *, theta_mid, flexible_modes: int = FLEXIBLE_MODES) -> LQGDesign:
    """The LQG of the module docstring, designed at the motor angles ``theta_mid``."""
    full = linearize(arm, q=motor_configuration(arm, theta_mid), outputs=(*MEASURED, "tip_position"))
    reduced = modal_truncation(full, flexible_modes=flexible_modes)
    n = arm.n_motors
    performance = {"tip_x": TIP_WEIGHT, "tip_y": TIP_WEIGHT, **{f"theta_{i}": ANGLE_WEIGHT for i in range(1, n + 1)}}
    return design_lqg(
        reduced,
        n_measured=2 * n,
        sample_time=SAMPLE_TIME,
        performance=performance,
        input_weight=INPUT_WEIGHT,
        torque_noise=TORQUE_NOISE,
        measurement_noise=[MEASUREMENT_NOISE[0]] * n + [MEASUREMENT_NOISE[1]] * n,
    )


def compare_on_line(
    params: ArmParams | None = None,
    *,
    paper_dir: str | Path | None = None,
    flexible_modes: int = FLEXIBLE_MODES,
    extension: float = 0.5,
) -> tuple[list[Row], dict[str, RunResult], LQGDesign]:
    """Rows and runs (plain PD, tau_0 + PD, tau_0 + LQG, ZVD + PD, and pre-shaped + PD from
    ``paper_dir``), and the LQG design; ``extension`` (s) past t_f for all but pre-shaped + PD."""
    params = ArmParams() if params is None else params
    arm = ArmModel.from_params(params)
    path = case_path("linear", params, extension=extension)
    t = np.arange(round((path.t_f + path.extension) / SAMPLE_TIME) + 1) * SAMPLE_TIME
    theta, dtheta, _ = joint_desired(path, t)
    reference = JointReference(t, theta, dtheta)
    tau0 = TorqueTable(t, rigid_torques(arm, path, t))
    theta_mid = joint_desired(path, np.array([path.t_f / 2]))[0][0]
    design = paper_lqg(arm, theta_mid=theta_mid, flexible_modes=flexible_modes)
    pd = JointPD(reference, arm.motor_v, kp=np.array(KP), kd=np.array(KD_PD))
    lqg = LQGController(design, arm, reference_state=reference_states(design.model, arm, t, theta, dtheta), feedforward=tau0)
    controllers: dict[str, Controller] = {"plain PD": pd, "tau_0 + PD": tau0 + pd, "tau_0 + LQG": lqg}
    data = arm.create_data()
    runs = {}
    for name, controller in controllers.items():
        run = simulate(
            arm, controller, duration=t[-1], disturbances=Disturbances.paper(), output_dt=SAMPLE_TIME, desired=path, data=data
        )
        runs[name] = run.replace(meta={**run.meta, "run": name})
    runs["ZVD + PD"] = shaped_pd_run(
        arm, path, kp=np.array(KP), kd=np.array(KD), disturbances=Disturbances.paper(), output_dt=SAMPLE_TIME, data=data
    )
    if paper_dir is not None:
        runs["pre-shaped + PD"] = RunResult.load(Path(paper_dir) / "preshaped_pd.npz")
    return [figures(name, run) for name, run in runs.items()], runs, design
