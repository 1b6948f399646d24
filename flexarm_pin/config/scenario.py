"""Running a scenario: a resolved scenario -> arm model, controller -> ``simulate`` -> ``RunResult``.

What ``flexarm simulate`` does, as a library function; the command and the sweep
points call it.  The scenario itself is read by ``config.load_scenario``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, replace

import pinocchio as pin

from flexarm_pin.config.files import SIMULATION_KEYS, Scenario, TrajectorySettings, control_from_dict
from flexarm_pin.config.run_inputs import scenario_initial_state, scenario_prescribed, scenario_torque_table
from flexarm_pin.control.controllers import JointPD, TorqueTable
from flexarm_pin.control.rigid import RigidFeedforward
from flexarm_pin.control.trajectories import TipPath, make_path
from flexarm_pin.errors import ConfigError, SimulationInterrupted
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams
from flexarm_pin.simulation.feedback import ControllerSum
from flexarm_pin.simulation.integrate import (
    Controller,
    RunProgress,
    SimulationDiverged,
    sample_bytes,
    simulate,
)
from flexarm_pin.simulation.prescribed import PrescribedMotion
from flexarm_pin.simulation.results import RunResult
from flexarm_pin.simulation.stepping import GRID_ROUNDING, check_times


def desired_path(traj: TrajectorySettings, arm: ArmModel) -> TipPath:
    """The scenario's TipPath from its [trajectory] table, on the arm's two link lengths (eqs. 20-22)."""
    return make_path(traj.kind, arm, t_f=traj.t_f, extension=traj.extension, elbow=traj.elbow, where="[trajectory]")


def check_control_path(control: Mapping, *, has_path: bool) -> None:
    """A ValueError unless the ``control`` table fits a scenario with (``has_path``) or without a [trajectory]."""
    if has_path and "theta_ref" in control:
        raise ConfigError("control.theta_ref is a fixed PD reference: a [trajectory] gives the PD its path instead, not both")
    if not has_path and (("kp" in control and "theta_ref" not in control) or control.get("feedforward") == "rigid"):
        raise ConfigError("control needs a [trajectory] (PD and rigid feedforward follow its desired path)")


def scenario_arm(scenario: Scenario) -> ArmModel:
    """The scenario's arm, from its parameters or its URDF text."""
    return ArmModel.from_source(scenario.arm)


def scenario_controller(
    arm: ArmModel,
    *,
    torque_table: TorqueTable | None = None,
    path: TipPath | None = None,
    control: Mapping | None = None,
    controller: Controller | None = None,
    duration: float,
    output_dt: float,
) -> Controller | None:
    """Feedforward (torque table, rigid-arm torques) plus joint PD on the desired path (eq. 19)
    plus any further controller; None: zero input.

    Parameters
    ----------
    arm : ArmModel
    torque_table : TorqueTable, optional
        Open-loop motor torques; its columns must match the arm's motors, and it must
        last the run unless its ``after_end`` says what follows.
    path : TipPath, optional
        Desired tip path; needed by ``control``.
    control : mapping, optional
        ``feedforward`` ("none" | "rigid": the rigid arm's inverse dynamics along
        ``path``) and ``kp``, ``kd`` (N,), N m/rad and N m s/rad, for a joint PD
        on the path's motor angles (``config.control_from_dict``); with ``theta_ref`` (N,),
        rad, and no path, the PD holds those fixed motor angles instead.
    controller : callable (t, q, v) -> u, optional
        Added to the rest (e.g. the user's own, ``user_code.user_controller``).
    duration, output_dt : float
        Simulated time and sampling, s: ``output_dt`` is the grid the rigid torques
        and the PD reference are tabulated on (over the path's duration).
    """
    control = {} if control is None else control
    check_control_path(control, has_path=path is not None)
    parts: list[Controller] = []
    if torque_table is not None:
        if torque_table.n_motors != arm.n_motors:
            raise ConfigError(f"torque table has {torque_table.n_motors} motor columns, the arm has {arm.n_motors} motors")
        if torque_table.after_end is None and torque_table.t[-1] < duration - GRID_ROUNDING * output_dt:
            raise ConfigError(
                f"the torque table ends at t = {torque_table.t[-1]:g} s, before the run's end at {duration:g} s: "
                'extend it, or say what follows with [input] after_end = "hold" or "zero"'
            )
        parts.append(torque_table)
    if path is not None and control.get("feedforward") == "rigid":
        parts.append(RigidFeedforward(arm, _covering(path, duration), sample_dt=output_dt))
    if path is not None and "kp" in control:
        parts.append(JointPD.tracking(arm, _covering(path, duration), kp=control["kp"], kd=control["kd"], sample_dt=output_dt))
    if "theta_ref" in control:
        parts.append(JointPD.holding(arm, control["theta_ref"], kp=control["kp"], kd=control["kd"]))
    if controller is not None:
        parts.append(controller)
    if not parts:
        if path is not None:
            raise ConfigError(
                "the scenario has a [trajectory] but nothing drives the arm: add [control] kp, kd "
                '(and feedforward = "rigid"), an [input] torque_table, or --controller'
            )
        return None
    return parts[0] if len(parts) == 1 else ControllerSum(tuple(parts))


def _covering(path: TipPath, duration: float) -> TipPath:
    """``path`` with its end point held until ``duration`` (s): its tables then span the whole run."""
    return path if path.duration >= duration else replace(path, extension=duration - path.t_f)


def run_scenario(
    scenario: Scenario,
    *,
    arm: ArmModel | None = None,
    torque_table: TorqueTable | None = None,
    prescribed: PrescribedMotion | None = None,
    control: Mapping | None = None,
    controller: Controller | None = None,
    meta: Mapping | None = None,
    data: pin.Data | None = None,
    progress: RunProgress | None = None,
    check: bool = False,
) -> RunResult:
    """Simulate a scenario and return its run.

    Parameters
    ----------
    scenario : Scenario
        Arm, [simulation] (tol = 0: fixed steps), [input] torque table and motor angle files,
        [disturbances], [trajectory], [initial] state (``run_inputs``).
    arm : ArmModel, optional
        The scenario's arm, already built (a sweep worker reuses one).
    torque_table : TorqueTable, optional
    prescribed : PrescribedMotion, optional
        Used instead of the scenario's torque table and motor angle files (a sweep point reads them once).
    control : mapping, optional
        Feedforward and PD gains, see ``scenario_controller``; the scenario's
        [control] table by default.
    controller : callable (t, q, v) -> u, optional
        A further controller, added to the scenario's inputs.
    meta : mapping, optional
        Recorded in the run's metadata besides the scenario's settings.
    data : pinocchio.Data, optional
        Scratch space of ``arm`` (``ArmModel.create_data``).
    progress : callable (t, duration), optional
    check : bool
        Repeat the run 100 times tighter for ``meta["accuracy_estimate_m"]`` (``integrate.simulate``).

    Returns
    -------
    RunResult
        With ``ends_desired`` when the scenario has a [trajectory].

    Raises
    ------
    ConfigError
        A torque table that does not fit the arm or ends before the run (unless its
        ``after_end`` says what follows), a trajectory on a non-2R arm or with
        nothing that drives the arm, a bad [control] table.
    SimulationDiverged, SimulationStalled
        Its ``result`` the run until the last finite sample or the stall, with the scenario's metadata.
    SimulationInterrupted
        On Ctrl-C; its ``result`` the samples computed so far, with the scenario's metadata.
    """
    arm = scenario_arm(scenario) if arm is None else arm
    sim = scenario.simulation
    # before any table is built on the sampling: the checks that need the arm
    check_times(sim.duration, sim.output_dt, sim.stepping, keys=SIMULATION_KEYS, reach=arm.reach, sample_bytes=sample_bytes(arm))
    control = control_from_dict(scenario.control, arm.n_motors) if control is None else control
    prescribed = scenario_prescribed(scenario, arm) if prescribed is None else prescribed
    if torque_table is None:
        torque_table = scenario_torque_table(scenario, arm, prescribed)
    path = desired_path(scenario.trajectory, arm) if scenario.trajectory is not None else None
    controller = scenario_controller(
        arm, torque_table=torque_table, path=path, control=control, controller=controller,
        duration=sim.duration, output_dt=sim.output_dt,
    )  # fmt: skip
    q0, v0, start = scenario_initial_state(scenario, arm, prescribed=prescribed, controller=controller)
    info = _run_meta(scenario, control, prescribed, start, meta)
    try:
        run = simulate(
            arm, controller, duration=sim.duration, prescribed=prescribed, q0=q0, v0=v0, disturbances=scenario.disturbances,
            stepping=sim.stepping, output_dt=sim.output_dt, desired=path, data=data, progress=progress, check=check,
        )  # fmt: skip
    except (SimulationDiverged, SimulationInterrupted) as e:  # stalled too
        if e.result is not None:
            e.result = e.result.replace(meta={**e.result.meta, **info})
        raise
    return run.replace(meta={**run.meta, **info})


def _run_meta(scenario: Scenario, control: Mapping, prescribed, start, meta: Mapping | None) -> dict:
    """What a scenario's run records of its settings in its metadata, ``meta`` added."""
    return {
        "simulation": asdict(scenario.simulation),
        "disturbances": asdict(scenario.disturbances),
        "arm": asdict(scenario.arm) if isinstance(scenario.arm, ArmParams) else {"urdf": str(scenario.arm.path)},
        "control": dict(control),
        "initial": asdict(scenario.initial),
        "prescribed_motors": [] if prescribed is None else [m + 1 for m in prescribed.motors],
        **({} if start is None else {"initial_equilibrium": start}),
        **(meta or {}),
    }
