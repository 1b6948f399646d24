"""The arm as a co-simulation unit: inputs held over a communication step, the integrator continued
across steps (a driver beside ``integrate.simulate``; what the FMU of ``report.fmu`` runs).

A host (an FMI master, Simulink, a Python loop) sets the inputs at a communication point t_k
and asks for a step of H: ``ArmCosimulation.step`` advances the arm from t_k to t_k + H with
``integrate.ImexBdf``, the stepper of ``flexarm simulate``, and keeps its state (history,
order, step size, friction states) for the next step, so that the run continues rather than
restarts at every communication point.  Between two points:

* torque inputs ``tau_<i>`` are held (zero-order hold), the value at t_k acting up to and
  including t_k + H: the steps are those of ``flexarm simulate`` with a torque table that holds
  each value over its step;
* motor-angle inputs ``theta_<i>`` drive every motor exactly (``prescribed.PrescribedMotion``)
  along the cubic through the angles of the last four communication points, extrapolated over
  the step (``ExtrapolatedAngles``): exact for motions cubic in time, within O(H^4) in angle and
  O(H^2) in acceleration of a smooth one; the degree ramps up over the first three steps (the
  first one holds the start angle).

Adaptive steps (``stepping.Adaptive``) end exactly on every communication point: the step that
would cross it is shortened (by the rule of ``integrate.simulate`` near a run's end).  Across a
point where the inputs hold their value the stepper continues (history, order, the step size
chosen before).  Where a torque input changes, the acceleration jumps, and the BDF history from
before the jump no longer describes the solution after it, while Milne's estimate does not see
the error this makes: on the paper's 2 x 20 arm with friction and cogging, torques held over
1 ms steps, continuing put the tip 2.4 mm off the exact hold's solution at the default tol,
restarting there (``restart_at_jumps``, the default: the state kept, the history dropped, the
first step ``integrate.INITIAL_DT``, as a run starts) 0.12 mm, for twice the steps
(benchmarks/fmu_overhead.py, docs/fmu.md).  Fixed steps (``stepping.Fixed``) split each
communication step into equal steps of at most ``dt``, as ``simulate`` splits each output
interval, and always continue: they are the steps of ``flexarm simulate``.

The outputs (``output_names``) are the run file's signals at the communication point, named as the
CSV export's columns without units (but ``omega_<i>`` for its ``dtheta_<i>``, ``end_x_<i>`` for its
``end_<i>_x``), by the functions that compute the run's: motor angles
and rates, ``root_moment`` and ``drive_torque`` (``sensors``, ``results``), the link ends and
the arm's named instruments (``instruments``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TypeAlias

import numpy as np

from flexarm_pin.errors import ConfigError, SimulationDiverged, SimulationStalled
from flexarm_pin.model.arm import ArmModel, root_moment_springs
from flexarm_pin.model.dynamics import forward_dynamics, lock_armature, prescribed_forward_dynamics
from flexarm_pin.model.instruments import AXES, MountedAccelerometer
from flexarm_pin.model.sensors import instrument_signals, root_moment
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.simulation.integrate import MAX_RATE, resolved_stepping
from flexarm_pin.simulation.prescribed import PrescribedMotion
from flexarm_pin.simulation.stepper import ImexBdf, StepControl
from flexarm_pin.simulation.stepping import MIN_STEP, Adaptive, Stepping, check_stepping

Values: TypeAlias = Sequence[float] | np.ndarray  # one input per motor
INPUT_KINDS = ("torques", "motor_angles")
EXTRAPOLATION_POINTS = 4  # communication points of the angle polynomial: a cubic
TIME_MATCH = 1e-9  # of a communication step: a host's time this close to the unit's own is the same instant


def input_names(arm: ArmModel, inputs: str) -> list[str]:
    """``tau_<i>`` (N m) or ``theta_<i>`` (rad) for each motor i = 1 .. N."""
    check_inputs(inputs)
    stem = "tau" if inputs == "torques" else "theta"
    return [f"{stem}_{i}" for i in range(1, arm.n_motors + 1)]


def check_inputs(inputs: str) -> None:
    if inputs not in INPUT_KINDS:
        raise ConfigError(f"inputs must be one of {', '.join(INPUT_KINDS)}, got {inputs!r}")


def sensor_names(arm: ArmModel) -> list[str]:
    """``sensor_<name>`` of every named instrument, ``sensor_<name>_<axis>`` per axis of an accelerometer."""
    out = []
    for m in arm.instruments:
        if isinstance(m, MountedAccelerometer):
            out += [f"sensor_{m.name}_{AXES[a]}" for a in m.axes]
        else:
            out.append(f"sensor_{m.name}")
    return out


def output_names(arm: ArmModel, inputs: str) -> list[str]:
    """Every output the unit offers, in order (module docstring).

    ``theta_<i>``, ``omega_<i>`` (rad, rad/s; ``theta_<i>`` only with torque inputs: with angle
    inputs it is an input), ``root_moment_<i>`` (N m, flexible links only: a rigid link has no
    spring at its root), ``drive_torque_<i>`` (N m: the torque input, or the drive's torque for a
    prescribed motor), ``end_x_<i>``, ``end_y_<i>`` (m, link ends), ``tip_x``, ``tip_y`` (m), then
    ``sensor_names``.
    """
    check_inputs(inputs)
    motors = range(1, arm.n_motors + 1)
    flexible = [bool(s) for s in root_moment_springs(arm)]
    names = [f"theta_{i}" for i in motors] if inputs == "torques" else []
    names += [f"omega_{i}" for i in motors]
    names += [f"root_moment_{i}" for i in motors if flexible[i - 1]]
    names += [f"drive_torque_{i}" for i in motors]
    names += [f"end_{axis}_{i}" for i in motors for axis in "xy"]
    return [*names, "tip_x", "tip_y", *sensor_names(arm)]


class HeldInput:
    """The controller of a communication step: the torques held (N,), N m, with no feedback."""

    def __init__(self, n_motors: int):
        self.u = np.zeros(n_motors)

    def __call__(self, t: float, q=None, v=None) -> np.ndarray:
        return self.u

    def feedback_gains(self) -> None:
        """None: the held input does not depend on the state (``integrate.Controller``)."""
        return None


class ExtrapolatedAngles:
    """Motor angles from the last communication points: t -> (theta, dtheta, ddtheta), (n,) each.

    The polynomial through the angles given at the last ``EXTRAPOLATION_POINTS`` points
    (fewer at the start: a constant through the first), in Lagrange form on their times.
    """

    def __init__(self, n_motors: int):
        self.t: list[float] = []
        self.theta: list[np.ndarray] = []
        self.n = n_motors

    def add(self, t: float, theta: np.ndarray) -> None:
        """The angles (n,) given at time t (s); a second value at the last time replaces the first."""
        if self.t and abs(t - self.t[-1]) <= TIME_MATCH * max(1.0, abs(t)):
            self.theta[-1] = np.array(theta, dtype=float)
            return
        self.t.append(float(t))
        self.theta.append(np.array(theta, dtype=float))
        del self.t[:-EXTRAPOLATION_POINTS], self.theta[:-EXTRAPOLATION_POINTS]

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        out = np.zeros((3, self.n))
        for j, (tj, xj) in enumerate(zip(self.t, self.theta, strict=True)):
            nodes = [tm for m, tm in enumerate(self.t) if m != j]
            c = [1.0, 0.0, 0.0]  # the basis polynomial l_j and its two derivatives at t
            for tm in nodes:
                d = tj - tm
                x = (t - tm) / d
                c = [c[0] * x, (c[1] * x + c[0] / d), (c[2] * x + 2.0 * c[1] / d)]
            out += np.outer(c, xj)
        return out[0], out[1], out[2]


class ArmCosimulation:
    """One arm run as a co-simulation unit (module docstring).

    Parameters
    ----------
    arm : ArmModel
    inputs : "torques" | "motor_angles"
        What the host sets: the motor torques (N,), N m, or the motor angles (N,), rad.
    disturbances : Disturbances, optional
        Friction (eq. 14) and cogging (eq. 15); none if omitted.
    stepping : stepping.Fixed or stepping.Adaptive, optional
        As in ``integrate.simulate``; ``Adaptive()`` if omitted.
    restart_at_jumps : bool
        Adaptive steps with torque inputs: at a communication point where an input changed, the
        stepper restarts from the state reached (its history dropped, order 1, a first step of
        ``integrate.INITIAL_DT``), as ``simulate`` starts; False: it continues across the jump.
        Fixed steps always continue (the steps of ``flexarm simulate``).  Module docstring.
    """

    def __init__(
        self,
        arm: ArmModel,
        *,
        inputs: str = "torques",
        disturbances: Disturbances | None = None,
        stepping: Stepping | None = None,
        restart_at_jumps: bool = True,
    ):
        check_inputs(inputs)
        self.arm = arm
        self.inputs = inputs
        self.disturbances = Disturbances() if disturbances is None else disturbances
        self.stepping = check_stepping(stepping)
        self.integrator = resolved_stepping(arm, self.stepping)  # the settings resolved, for a host's log
        n = arm.n_motors
        self.held = HeldInput(n)
        self.angles = ExtrapolatedAngles(n) if inputs == "motor_angles" else None
        prescribed = None if self.angles is None else PrescribedMotion(tuple(range(n)), self.angles)
        self.data = arm.create_data()
        stepping = self.stepping
        self.max_dt = stepping.max_dt if isinstance(stepping, Adaptive) else stepping.dt  # s
        # the stepper's own step control, aimed at each communication point in turn
        self.control = StepControl(stepping, t_end=0.0, output_dt=self.max_dt)
        self.stepper = ImexBdf(
            arm, self.disturbances, self.integrator["order"], data=self.data, prescribed=prescribed, control=self.control
        )
        self.restart_at_jumps = restart_at_jumps
        self.n_steps = self.restarts = 0
        self.names = output_names(arm, inputs)
        self._flexible = [bool(s) for s in root_moment_springs(arm)]
        self._started = False

    @property
    def time(self) -> float:
        """Time of the state the outputs are of, s."""
        return self.stepper.time

    def _set_inputs(self, t: float, values: Values) -> None:
        x = np.asarray(values, dtype=float).reshape(-1)
        if x.shape != (self.arm.n_motors,):
            raise ConfigError(f"inputs: expected {self.arm.n_motors} values, got {x.size}")
        if not np.all(np.isfinite(x)):
            raise ConfigError(f"inputs: non-finite value at t = {t:g} s")
        if self.angles is None:
            self.held.u[:] = x
        else:
            self.angles.add(t, x)

    def start(self, t0: float, values: Values) -> None:
        """Start at t0 (s), the arm straight along +x and at rest (the motors at the angle inputs ``values``)."""
        arm, stepper = self.arm, self.stepper
        self._set_inputs(t0, values)
        q, v, z = arm.neutral(), np.zeros(arm.nv), np.zeros(arm.n_motors)
        if self.angles is None:
            a0 = forward_dynamics(arm, q, v, self.held.u, z, self.disturbances, self.data)
            drive0 = np.zeros(0)
        else:
            theta, dtheta, ddtheta = self.angles(t0)
            q[arm.motor_v], v[arm.motor_v] = theta, dtheta
            a0, drive0 = prescribed_forward_dynamics(
                arm, q, v, self.held.u, z, self.disturbances, driven=stepper.driven, ddtheta=ddtheta,
                lock=lock_armature(arm, stepper.driven, self.data), model=stepper.model, data=self.data,
            )  # fmt: skip
        stepper.reset(t0, q, v, z, a0, drive0)
        self._started = True

    def step(self, t: float, h: float, values: Values) -> None:
        """Advance from t (s, the unit's time) to t + h with the inputs ``values`` held (module docstring).

        Raises ConfigError for a t other than the unit's time or a non-positive h,
        ``SimulationDiverged`` for a non-finite or runaway state, ``SimulationStalled`` when
        adaptive steps fall below ``stepping.MIN_STEP``.
        """
        if not self._started:
            raise ConfigError("the co-simulation was not started (start(t0, inputs) first)")
        if not (np.isfinite(h) and h > 0):
            raise ConfigError(f"communication step must be positive and finite, got {h!r}")
        if abs(t - self.time) > TIME_MATCH * max(h, abs(t)):
            raise ConfigError(f"step from t = {t:.17g} s, but the arm is at t = {self.time:.17g} s")
        held = self.held.u.copy()
        self._set_inputs(self.time, values)
        adaptive = self.control.adaptive
        if adaptive and self.restart_at_jumps and self.angles is None and not np.array_equal(held, self.held.u):
            self._restart()
        t_end = t + h  # the host's communication point, not a sum of the unit's steps, which drifts by rounding
        self.control.aim(t_end, interval=h)
        while t_end - self.time > TIME_MATCH * (self.max_dt if adaptive else h):
            self.stepper.step(self.held, next_sample=t_end, on_rejected=self._rejected)
            self._check(self.time, self.stepper.Y[0])

    @property
    def rejected(self) -> int:
        """Adaptive steps rejected so far."""
        return self.control.rejected

    def _restart(self) -> None:
        """Drop the stepper's history at the state reached: the next step is its first (order 1, ``INITIAL_DT``)."""
        stepper, nv = self.stepper, self.arm.nv
        y = stepper.Y[0].copy()
        stepper.reset(stepper.time, y[:nv], y[nv : 2 * nv], y[2 * nv :], stepper.A[0].copy(), stepper.D[0].copy())
        self.control.restart()
        self.restarts += 1

    def _rejected(self, t: float, h: float) -> None:
        if h < MIN_STEP:
            raise SimulationStalled(t, f"the step fell below {MIN_STEP:g} s (the largest step is {self.max_dt:g} s)")

    def _check(self, t1: float, y1: np.ndarray) -> None:
        nv = self.arm.nv
        if not np.all(np.isfinite(y1)):
            raise SimulationDiverged(t1, "non-finite state")
        if np.max(np.abs(y1[nv : 2 * nv])) > MAX_RATE:
            raise SimulationDiverged(t1, f"a joint rate exceeds {MAX_RATE:g} rad/s")
        self.n_steps += 1

    def outputs(self) -> dict[str, float]:
        """Every output (``output_names``) at the unit's time, by name."""
        arm, stepper = self.arm, self.stepper
        nv = arm.nv
        y, a = stepper.Y[0], stepper.A[0]
        q, v = y[:nv], y[nv : 2 * nv]
        drive = self.held.u.copy()
        drive[stepper.driven] = stepper.D[0]
        out: dict[str, float] = {}
        motors = range(arm.n_motors)
        root = root_moment(arm, q)[0]
        ends = arm.ends(q, self.data)
        for i in motors:
            out[f"theta_{i + 1}"] = float(q[arm.motor_v[i]])
            out[f"omega_{i + 1}"] = float(v[arm.motor_v[i]])
            if self._flexible[i]:
                out[f"root_moment_{i + 1}"] = float(root[i])
            out[f"drive_torque_{i + 1}"] = float(drive[i])
            out[f"end_x_{i + 1}"], out[f"end_y_{i + 1}"] = (float(c) for c in ends[i])
        out["tip_x"], out["tip_y"] = (float(c) for c in ends[-1])
        if arm.instruments:
            readings = instrument_signals(arm, q, v, a, self.data)
            for m in arm.instruments:
                reading = readings[m.name][0]
                if isinstance(m, MountedAccelerometer):
                    for k, axis in enumerate(m.axes):
                        out[f"sensor_{m.name}_{AXES[axis]}"] = float(reading[k])
                else:
                    out[f"sensor_{m.name}"] = float(reading)
        return {name: out[name] for name in self.names}
