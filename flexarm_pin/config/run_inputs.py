"""A scenario's inputs resolved for the integrator: torque table, prescribed motor angles, initial state.

scenario (config) -> (this module) controller, prescribed motion, q0, v0 -> integrate.simulate

Motors listed in ``[input] motor_angles`` are prescribed (``prescribed``); the others are
torque-driven by the ``torque_table`` columns that name them (zero without one).  A motor in
both is an error.  ``[initial]`` gives the motor angles and rates at t = 0, or the static
equilibrium (``statics``) under gravity, the initial torques and the prescribed angles.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from flexarm_pin.config.files import InitialSettings, Scenario
from flexarm_pin.control.controllers import TorqueTable, controller_reference
from flexarm_pin.errors import ConfigError
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.statics import closed_loop_equilibrium, configuration_record, static_equilibrium
from flexarm_pin.simulation.integrate import Controller
from flexarm_pin.simulation.prescribed import AngleTable, PrescribedMotion, torque_columns

PRESCRIBED_MATCH = 1e-9  # rad, rad/s: how far [initial] theta/rates may be from a prescribed motion at t = 0


def _vector(values, n: int, name: str) -> np.ndarray | None:
    if values is None:
        return None
    x = np.asarray(values, dtype=float)
    if x.shape != (n,) or not np.all(np.isfinite(x)):
        raise ConfigError(f"initial.{name} must hold {n} finite values (one per motor), got {list(np.ravel(x))}")
    return x


def _feeds_back(arm: ArmModel, controller: Controller, q: np.ndarray) -> bool:
    """Whether the controller's torque at rest at t = 0 changes with any joint angle (about q)."""
    rest = np.zeros(arm.nv)
    u = np.asarray(controller(0.0, q, rest), dtype=float)
    for k in range(arm.nv):
        e = np.zeros(arm.nv)
        e[k] = 1e-3
        if not np.array_equal(np.asarray(controller(0.0, q + e, rest), dtype=float), u):
            return True
    return False


def initial_state(
    arm: ArmModel,
    *,
    theta=None,
    rates=None,
    equilibrium: bool = False,
    prescribed: PrescribedMotion | None = None,
    controller: Controller | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Joint angles and rates at t = 0, (nv,) each (``initial_record`` without its record)."""
    q0, v0, _ = initial_record(
        arm, theta=theta, rates=rates, equilibrium=equilibrium, prescribed=prescribed, controller=controller
    )
    return q0, v0


def initial_record(
    arm: ArmModel,
    *,
    theta=None,
    rates=None,
    equilibrium: bool = False,
    prescribed: PrescribedMotion | None = None,
    controller: Controller | None = None,
) -> tuple[np.ndarray, np.ndarray, dict | None]:
    """Joint angles and rates at t = 0, (nv,) each, and the equilibrium used (None without one).

    Parameters
    ----------
    arm : ArmModel
    theta, rates : array_like, (N,), optional
        Motor angles (rad) and rates (rad/s); every link straight and turning rigidly.
        Entries of prescribed motors must match the motion at t = 0.
    equilibrium : bool
        Start at rest? No: at the static equilibrium of the links (large deflections)
        under gravity, the torque-driven motors' initial torques (those motors free) and
        the prescribed motors held at their initial angles; ``rates`` still apply.  A
        controller whose torque depends on q is solved with: the equilibrium of the
        closed loop, u(0, q, 0) balancing gravity and springs (``closed_loop_equilibrium``),
        searched from ``theta`` if given, else from the controller's reference angles at
        t = 0 (``control.controller_reference``), else from the straight arm.
    prescribed : PrescribedMotion, optional
    controller : callable, optional
        Its torques at t = 0 act on the torque-driven motors in the equilibrium.

    Returns
    -------
    q0, v0 : ndarray, (nv,)
    record : dict or None
        With ``equilibrium``: ``statics.configuration_record`` of q0 (its ``equilibrium_residual``
        the largest torque imbalance on the joints not held, controller included, N m) and
        ``closed_loop`` (whether the controller's feedback was solved with).
    """
    n = arm.n_motors
    theta, rates = _vector(theta, n, "theta"), _vector(rates, n, "rates")
    q0, v0 = arm.neutral(), np.zeros(arm.nv)
    if theta is not None:
        q0[arm.motor_v] = theta
    if rates is not None:
        v0[arm.motor_v] = rates
    driven = np.zeros(0, dtype=int) if prescribed is None else _start_prescribed(arm, prescribed, theta, rates, q0, v0)
    if not equilibrium:
        return q0, v0, None
    if controller is not None and theta is None:
        reference = controller_reference(controller, 0.0, n)
        if reference is not None:
            free = np.setdiff1d(np.arange(n), driven)
            q0[arm.motor_v[free]] = reference[free]
    if controller is not None and _feeds_back(arm, controller, q0):
        return _closed_loop_start(arm, controller, q0, v0, driven)
    return _open_loop_start(arm, controller, q0, v0, driven)


def _start_prescribed(arm: ArmModel, prescribed: PrescribedMotion, theta, rates, q0: np.ndarray, v0: np.ndarray) -> np.ndarray:
    """Put the prescribed motors of q0, v0 (in place) at the motion's start; their indices (from 0)."""
    prescribed.check_arm(arm.n_motors)
    driven = np.array(prescribed.motors)
    angle, rate, _ = prescribed(0.0)
    for name, given, value in (("theta", theta, angle), ("rates", rates, rate)):
        if given is not None and np.any(np.abs(given[driven] - value) > PRESCRIBED_MATCH):
            raise ConfigError(
                f"initial.{name} differs from the prescribed motion at t = 0 for motor(s) "
                f"{[int(m) + 1 for m in driven]}: {given[driven].tolist()} vs {value.tolist()}"
            )
    q0[arm.motor_v[driven]], v0[arm.motor_v[driven]] = angle, rate
    return driven


def _closed_loop_start(
    arm: ArmModel, controller: Controller, q0: np.ndarray, v0: np.ndarray, driven: np.ndarray
) -> tuple[np.ndarray, np.ndarray, dict]:
    """``initial_record`` at the closed loop's equilibrium, searched from q0."""
    try:
        found = closed_loop_equilibrium(arm, controller, q0=q0, held_motors=driven)
    except ValueError as e:
        raise ConfigError(
            f"initial.equilibrium: {e}; give [initial] theta = [...] (rad, one per motor) near the equilibrium"
        ) from e
    held = [int(m) + 1 for m in driven]
    record = configuration_record(arm, found.q, equilibrium=True, held_motors=held, residual=found.residual)
    return found.q.copy(), v0, {**record, "closed_loop": True}


def _open_loop_start(
    arm: ArmModel, controller: Controller | None, q0: np.ndarray, v0: np.ndarray, driven: np.ndarray
) -> tuple[np.ndarray, np.ndarray, dict]:
    """``initial_record`` at the links' equilibrium under the controller's torques at t = 0 (torque-driven motors free)."""
    n = arm.n_motors
    u0 = np.zeros(n) if controller is None else np.array(controller(0.0, q0, v0), dtype=float)
    u0[driven] = 0.0
    motors = tuple("locked" if m in driven else "free" for m in range(n))
    try:
        eq = static_equilibrium(arm, motors=motors, motor_torque=u0, q0=q0)
    except ValueError as e:
        raise ConfigError(f"initial.equilibrium: {e}") from e
    held = [int(m) + 1 for m in driven]
    record = configuration_record(arm, eq.q, equilibrium=True, held_motors=held, residual=eq.residual)
    return eq.q.copy(), v0, {**record, "closed_loop": False}


def _torque_controller(path: Path, arm: ArmModel, driven: np.ndarray, after_end: str | None) -> TorqueTable:
    """The torque table on all N motors: its named columns, zero for the motors it does not name."""
    t, motors, tau = torque_columns(path)
    for m in motors:
        if m > arm.n_motors:
            raise ConfigError(f"torque table {path}: column tau_{m}, but the arm has {arm.n_motors} motors")
        if m - 1 in driven:
            raise ConfigError(f"motor {m} is both prescribed (input.motor_angles) and torque-driven (input.torque_table)")
    full = np.zeros((len(t), arm.n_motors))
    full[:, np.array(motors) - 1] = tau
    try:
        return TorqueTable(t, full, after_end)
    except ValueError as e:
        raise ConfigError(f"torque table {path}: {e}") from e


def scenario_prescribed(sc: Scenario, arm: ArmModel) -> PrescribedMotion | None:
    """The scenario's ``[input] motor_angles`` as a motion of ``arm``'s motors, checked to cover the run
    (or, with ``[input] after_end = "hold"``, to start by t = 0)."""
    if sc.motor_angles is None:
        return None
    table, motors = AngleTable.from_csv(sc.motor_angles, after_end=sc.after_end)
    table.covers(sc.simulation.duration)
    prescribed = PrescribedMotion(motors, table)
    prescribed.check_arm(arm.n_motors)
    return prescribed


def scenario_torque_table(sc: Scenario, arm: ArmModel, prescribed: PrescribedMotion | None) -> TorqueTable | None:
    """The scenario's ``[input] torque_table``: every motor's column, or (with prescribed motors) the
    columns of some torque-driven motors, the others zero."""
    if sc.torque_table is None:
        return None
    if prescribed is None:
        return TorqueTable.from_csv(sc.torque_table, after_end=sc.after_end)
    return _torque_controller(sc.torque_table, arm, np.array(prescribed.motors), sc.after_end)


def scenario_initial_state(
    sc: Scenario, arm: ArmModel, *, prescribed: PrescribedMotion | None, controller: Controller | None
) -> tuple[np.ndarray, np.ndarray, dict | None]:
    """q0, v0 (nv,) from the scenario's ``[initial]`` table and the equilibrium used (``initial_record``)."""
    init: InitialSettings = sc.initial
    return initial_record(
        arm, theta=init.theta, rates=init.rates, equilibrium=init.equilibrium, prescribed=prescribed, controller=controller
    )
