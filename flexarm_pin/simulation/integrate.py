"""Time integration of the stiff plant (fifth stage of the data flow).

Fast path (``simulate``): a linearly implicit, variable-step BDF of order 1-3
("IMEX-BDF") built around one Pinocchio ABA per step.  With y = (q, v, tau_f) and
BDF written as y1 = ybar + gamma f(y1) (ybar and gamma from the step history),
f is linearized about the extrapolated state yhat in its stiff terms only:

* springs  -kappa sin(q1) ~ -kappa [sin(qhat) + cos(qhat) (q1 - qhat)]   (eq. 9)
* dampers  -c v1                                                         (eq. 10, exact)
* friction tau_f1 from eq. 14 linearized (implicit in tau_f and in the motor rate)
* a controller's declared PD feedback u1 ~ u(yhat) - kp (theta1 - thetahat) - kd (w1 - what)

With q1 = qbar + gamma v1 and v1 = vbar + gamma a1 the step reduces to

    (M(qhat) + D) a1 = rhs - nle(qhat, vhat),
    D = gamma^2 kappa cos(qhat) + gamma c + B (sigma + gamma^2 kp + gamma kd) B^T,

with D diagonal, which Pinocchio's ABA solves in O(n) through ``model.armature``.
A prescribed motor (``prescribed.PrescribedMotion``) is a kinematic constraint: its
joint j is not integrated.  In the step it gets the armature A_j of
``dynamics.lock_armature`` and the torque A_j ddtheta_j(t_{n+1}), so the other joints
move with its prescribed acceleration; the drive torque is A_j (ddtheta_j - a1_j),
exactly the torque the constraint applied; qhat_j, vhat_j and q1_j, v1_j are
theta_j and dtheta_j(t_{n+1}).  (Targeting the angle through the BDF formula instead,
a_j = (theta_j - qbar_j - gamma vbar_j) / gamma^2, hits it as well but differentiates
the angles twice numerically: the accelerations, hence the drive torque, are off by
half of ddtheta on the first step and by percent after the order ramp-up.)

Since y1 - yhat = O(h^k), the linearization error is O(h^{k+1}) per step and
BDF-k keeps its order whatever the Jacobian error (a W-method).  Steps adapt to a
tip tolerance (Milne's device, joints weighted by their lever arm to the tip);
output samples are interpolated.  docs/integrator.md gives the choices and the
measurements behind the defaults.

The slow, simple reference path the tests compare it with is ``reference.simulate_reference``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict

import numpy as np
import pinocchio as pin

from flexarm_pin.errors import ConfigError, SimulationDiverged, SimulationInterrupted, SimulationStalled
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.dynamics import (
    forward_dynamics,
    lock_armature,
    prescribed_forward_dynamics,
)
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.simulation import stepper_kernels as kernels
from flexarm_pin.simulation.prescribed import PrescribedMotion, hold_driven, lock_driven, release_driven
from flexarm_pin.simulation.results import RunResult
from flexarm_pin.simulation.stepping import MAX_SAMPLES, MIN_STEP, Adaptive, Stepping, check_stepping, check_times

Controller = Callable[[float, np.ndarray, np.ndarray], np.ndarray]
"""u = controller(t, q, v): commanded motor torques (N,), N m.

A controller may also declare its linear feedback on the motors with a method
``feedback_gains()`` returning None or (motor_v, kp, kd), (N,) each, meaning
du/dtheta = -diag(kp) and du/ddtheta = -diag(kd) on the joints motor_v (the arm's
motors); the stepper then treats that feedback implicitly (``control.JointPD``).
"""

Progress = Callable[[float, float], None]
"""progress(t, duration), called about twice a second of wall time."""

INITIAL_DT = 1.0e-5  # s, first adaptive step
SAFETY, MAX_GROWTH, MIN_SHRINK = 0.9, 2.0, 0.2  # step-size controller
MAX_RATE = 1.0e5  # rad/s: a joint rate beyond this means the run has diverged
FRICTION_WEIGHT = 0.02  # m per N m: a friction-state error's effect on the later tip in stick-slip (docs/integrator.md)
# a rejected step shrinks as for an O(h^2) error: the friction states' error across a motor-rate
# sign change (the |w| kink of eq. 14) scales so, not as h^(k+1)
REJECTED_EXPONENT = 0.5


STALL_STEPS = 2000  # accepted steps over which the mean step is watched
# a mean step below STALL_FRACTION of the largest step, and below STALL_MEAN_STEP, is a stall:
# absolute, so that a large dt does not make ordinary steps a stall, and relative, so that a
# small dt asked for is not one
STALL_FRACTION = 1e-3
STALL_MEAN_STEP = 1e-6  # s
STALL_WALL_S = 10.0  # s of wall time in which the run must advance by at least STALL_ADVANCE
STALL_ADVANCE = 1e-3  # s, or the largest step if smaller
# What the state at a stall shows (``stall_cause``): a rate or an acceleration beyond these is a runaway
RUNAWAY_RATE = 1.0e3  # rad/s: ten times the motor rates of the paper's fastest task, 100 times its pseudo-joints'
RUNAWAY_ACCELERATION = 1.0e7  # rad/s^2 of a motor (a hub): RUNAWAY_RATE within 0.1 ms
JUMP_WINDOW = 1.0e-6  # s: an input that changes within it by a tenth of its change over DEFAULT_DT jumps
SLOW_CALL_S = 1.0e-2  # s of wall per controller call beyond which a run that stops advancing is the controller's
STALL_FIX = "smooth the input, or lower its gains or its size"  # when the state shows no likelier cause


class _StallWatch:
    """Raises SimulationStalled when the accepted steps shrink far below ``dt`` or the run stops advancing.

    Its messages say what happened; ``simulate`` adds the likeliest cause (``stall_cause``).
    """

    def __init__(self, dt: float):
        self.dt = dt
        self.mean_limit = min(STALL_FRACTION * dt, STALL_MEAN_STEP)  # s
        self.advance = min(STALL_ADVANCE, dt)  # s
        self.steps = np.zeros(STALL_STEPS)  # the last accepted steps, s (a ring)
        self.count = 0
        self.wall, self.t = time.perf_counter(), 0.0  # start of the wall-time window
        self.slow = False  # the last stall was a window of wall time without progress

    def accepted(self, t1: float, h: float, v: np.ndarray) -> None:
        """After an accepted step of ``h`` (s) to ``t1`` (s) with joint rates ``v`` (rad/s)."""
        self.steps[self.count % STALL_STEPS] = h
        self.count += 1
        if self.count >= STALL_STEPS and self.count % 100 == 0:
            mean = float(np.mean(self.steps))
            if mean < self.mean_limit:
                what = f"the last {STALL_STEPS} steps averaged {mean:.2g} s, far below the largest step {self.dt:g} s"
                raise SimulationStalled(t1, what)
        self.check(t1)

    def rejected(self, t: float, h: float) -> None:
        """After a rejected step at ``t`` (s) whose next try is ``h`` (s)."""
        if h < MIN_STEP:
            raise SimulationStalled(t, f"the step fell below {MIN_STEP:g} s (the largest step is {self.dt:g} s)")
        self.check(t)

    def check(self, t: float) -> None:
        now = time.perf_counter()
        if now - self.wall > STALL_WALL_S:
            if t - self.t < self.advance:
                self.slow = True
                raise SimulationStalled(t, f"{t - self.t:.2g} s simulated in the last {now - self.wall:.1f} s of wall time")
            self.wall, self.t = now, t


def _explicit_feedback(arm: ArmModel, u_at, t: float, q: np.ndarray, v: np.ndarray, u: np.ndarray, names) -> str:
    """The strongest feedback of ``u_at(t, q, v)`` (forward differences at the state) that the step treats
    explicitly, with its fix, in words; "" if none.

    Each motor's own negative slopes are implicit (declared, or estimated by
    ``control.FiniteDifferenceGains``); a slope on a pseudo-joint, on another motor, or a
    positive own slope is explicit.  Slopes are ranked by the torque they give over one default
    step (an angle's slope times DEFAULT_DT^2, a rate's times DEFAULT_DT): how hard each kicks it.
    """
    from flexarm_pin.simulation.stepping import DEFAULT_DT

    worst, what = 0.0, ""
    for x, weight, unit in ((q, DEFAULT_DT**2, "N m/rad"), (v, DEFAULT_DT, "N m s/rad")):
        for col in range(arm.nv):
            x0 = x[col]
            step = 1e-6 * (1.0 + abs(x0))
            x[col] = x0 + step
            slope = (u_at(t, q, v) - u) / step  # (N,), du/dx_col
            x[col] = x0
            for row in range(arm.n_motors):
                own = col == arm.motor_v[row]
                explicit = slope[row] if not own else max(slope[row], 0.0)
                score = abs(explicit) * weight
                if score > worst and abs(explicit) > 1e-8 * (1.0 + abs(u[row])) / step:  # above rounding
                    worst = score
                    rate, sym = ("rate", "v") if x is v else ("angle", "q")
                    if own:
                        what = (
                            f"positive feedback on motor {row + 1} (du_{row + 1}/d{sym} = {explicit:+.3g} {unit}), which the "
                            "integrator cannot treat implicitly: lower its gains or flip its sign"
                        )
                    elif col in arm.motor_v:
                        what = (
                            f"motor {row + 1} feeds back the {rate} of {names[col]} "
                            f"(du_{row + 1}/d{sym} = {explicit:+.3g} {unit}): "
                            "feedback coupled between motors is explicit; feed each motor back on its own angle and rate"
                        )
                    else:
                        what = (
                            f"motor {row + 1} feeds back the {rate} of the pseudo-joint {names[col]} (du_{row + 1}/d{sym} = "
                            f"{explicit:+.3g} {unit}), which the integrator treats explicitly: feed back on motor angles and "
                            "rates only (declare them through feedback_gains(), see control.JointPD), or lower its gains"
                        )
    return what


def stall_cause(arm: ArmModel, controller: Controller, t: float, y: np.ndarray, a: np.ndarray, *, slow: bool = False) -> str:
    """The likeliest cause of a stall at time ``t`` (s), state ``y`` (2 nv + N,) and joint accelerations
    ``a`` (nv,), with its fix, in words; from what the state shows, first that holds:

    * ``slow``, and one controller call takes over ``SLOW_CALL_S``: the controller's cost;
    * the input depends on a pseudo-joint, on another motor, or grows with a motor's own angle or
      rate (finite differences at the state): feedback the integrator treats explicitly, whose
      instability makes the state run away;
    * a joint rate over ``RUNAWAY_RATE`` or a motor's acceleration over ``RUNAWAY_ACCELERATION``: a
      runaway (a torque far too large);
    * the input changes within ``JUMP_WINDOW`` by a tenth of its change over ``DEFAULT_DT``, or
      starts away from zero at t = 0: a jump;
    * else ``STALL_FIX``.
    """
    from flexarm_pin.simulation.stepping import DEFAULT_DT

    nv = arm.nv
    q, v = np.array(y[:nv]), np.array(y[nv : 2 * nv])
    names = list(arm.model.names)[1:]  # one revolute joint per velocity coordinate, in order

    def u_at(tk: float, qk: np.ndarray, vk: np.ndarray) -> np.ndarray:
        return np.asarray(controller(tk, qk, vk), dtype=float)

    wall = time.perf_counter()
    u = u_at(t, q, v)
    call = time.perf_counter() - wall
    if slow and call > SLOW_CALL_S:
        return (
            f"the controller takes {call:.3g} s of wall a call: make it faster, or declare its feedback "
            "(feedback_gains()) so that no finite differences multiply its calls"
        )
    what = _explicit_feedback(arm, u_at, t, q, v, u, names)
    if what:
        return what
    j = int(np.argmax(np.abs(v)))
    k = arm.motor_v[int(np.argmax(np.abs(a[arm.motor_v])))]  # a hub's, not a light rod's transient
    if abs(v[j]) > RUNAWAY_RATE or abs(a[k]) > RUNAWAY_ACCELERATION:
        shows = f"{names[j]} at {v[j]:.3g} rad/s" if abs(v[j]) > RUNAWAY_RATE else f"{names[k]} at {a[k]:.3g} rad/s^2"
        return (
            f"the arm runs away ({shows}): a torque far too large or feedback of the wrong sign; "
            "check the input's size and its feedback's sign, or lower its gains"
        )
    jump = np.abs(u_at(t + JUMP_WINDOW, q, v) - u)
    wide = np.abs(u_at(t + DEFAULT_DT, q, v) - u)
    i = int(np.argmax(jump))
    if jump[i] > 1e-9 * (1.0 + abs(u[i])) and jump[i] > 0.1 * wide[i]:
        return (
            f"the input of motor {i + 1} jumps by {jump[i]:.3g} N m within {JUMP_WINDOW:g} s of t = {t:.6g} s: "
            "smooth it (a ramp of a few ms)"
        )
    i = int(np.argmax(np.abs(u)))
    if t < JUMP_WINDOW and abs(u[i]) > 0.0:  # from rest, a torque on at once is a jump too
        return (
            f"the input of motor {i + 1} starts at {u[i]:.3g} N m at t = 0, a jump from rest that sets off "
            "microsecond transients at the light rods: ramp it up over a few ms, or loosen tol"
        )
    return f"the state shows no explicit feedback, jump or runaway: {STALL_FIX}"


def feedback_gains(controller: Controller, arm: ArmModel) -> tuple[np.ndarray, np.ndarray]:
    """(kp, kd) (N,) of the controller's declared motor feedback (``Controller``), zeros if none."""
    declare = getattr(controller, "feedback_gains", None)
    gains = None if declare is None else declare()
    if gains is None:
        return np.zeros(arm.n_motors), np.zeros(arm.n_motors)
    motor_v, kp, kd = (np.asarray(x) for x in gains)
    if not np.array_equal(motor_v, arm.motor_v):
        raise ConfigError(f"feedback on joints {motor_v.tolist()}, but the arm's motors are {arm.motor_v.tolist()}")
    return kp.astype(float), kd.astype(float)


def zero_input(n_motors: int) -> Controller:
    u = np.zeros(n_motors)
    return lambda t, q, v: u


def sample_times(duration: float, dt: float) -> np.ndarray:
    """The sample grid 0, dt, 2 dt, ... up to ``duration`` (included when a multiple of dt), (K,), s.

    The one definition of the grid: the output samples of ``simulate`` and the
    tables (torques, references) built on them.
    """
    if not (np.isfinite(duration) and duration > 0):
        raise ConfigError(f"duration must be positive and finite, got {duration!r}")
    if not (np.isfinite(dt) and dt > 0):
        raise ConfigError(f"output_dt must be positive and finite, got {dt!r}")
    if duration / dt >= MAX_SAMPLES:
        raise ConfigError(
            f"duration = {duration:g} s at output_dt = {dt:g} s gives more than the {MAX_SAMPLES:.0e} samples "
            "a run holds in memory"
        )
    k = int(np.floor(duration / dt + 1e-9))  # a duration within rounding of a multiple of dt ends on it
    return np.arange(k + 1) * dt


def sample_bytes(arm: ArmModel) -> int:
    """Bytes one output sample of ``simulate`` takes in memory: q, v, a (nv,), z, u (N,) and t, float64."""
    return 8 * (3 * arm.nv + 2 * arm.n_motors + 1)


def _with_drive(u: np.ndarray, driven: np.ndarray, drive: np.ndarray) -> np.ndarray:
    """Motor torques u (N,) with the driven motors' entries replaced by their drive torques."""
    if not driven.size:
        return u
    u = u.copy()
    u[driven] = drive
    return u


def _initial_outputs(arm: ArmModel, q, v, u, z, disturbances, prescribed, stepper) -> tuple[np.ndarray, np.ndarray]:
    """Joint accelerations (nv,) and drive torques (n,) of the initial state."""
    if prescribed is None:
        return forward_dynamics(arm, q, v, u, z, disturbances, stepper.data), np.zeros(0)
    return prescribed_forward_dynamics(
        arm, q, v, u, z, disturbances, driven=stepper.driven, ddtheta=prescribed(0.0)[2], lock=stepper._lock,
        model=stepper.model, data=stepper.data,
    )  # fmt: skip


def _initial_state(arm: ArmModel, q0, v0, z0, prescribed: PrescribedMotion | None = None):
    n = arm.n_motors
    q = arm.neutral() if q0 is None else np.array(q0, dtype=float)
    v = np.zeros(arm.nv) if v0 is None else np.array(v0, dtype=float)
    z = np.zeros(n) if z0 is None else np.array(z0, dtype=float)
    for name, x, size in (("q0", q, arm.nv), ("v0", v, arm.nv), ("z0", z, n)):
        if x.shape != (size,):
            raise ConfigError(f"{name} must have shape ({size},), got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ConfigError(f"{name} must be finite")
    if prescribed is not None:
        prescribed.check_arm(n)
        theta, dtheta, _ = prescribed(0.0)
        driven_v = arm.motor_v[list(prescribed.motors)]
        q[driven_v], v[driven_v] = theta, dtheta
    return q, v, z


class _Sampler:
    """Collects output samples; checks for divergence and reports progress."""

    def __init__(self, times, nv, n, progress, duration):
        k = len(times)
        self.t = times
        self.q = np.empty((k, nv))
        self.v = np.empty((k, nv))
        self.z = np.empty((k, n))
        self.u = np.empty((k, n))
        self.a = np.empty((k, nv))
        self.count = 0
        self.progress = progress
        self.duration = duration
        self._last_report = time.perf_counter()

    def record(self, q, v, z, u, a):
        k = self.count
        self.u[k] = u  # kept once the count passes row k: only after the checks
        found = kernels.record_sample(k, q, v, z, a, self.q, self.v, self.z, self.u, self.a, MAX_RATE)  # checks, copies
        if found == kernels.NON_FINITE:  # only finite samples are kept
            raise SimulationDiverged(self.t[k], "non-finite state, input or acceleration")
        if found == kernels.RUNAWAY:
            raise SimulationDiverged(
                self.t[k],
                f"a joint rate exceeds {MAX_RATE:g} rad/s "
                "(the input drives the arm to runaway: check its size, and its feedback's sign and gains)",
            )
        self.count += 1
        if self.progress is not None and time.perf_counter() - self._last_report > 0.5:
            self._last_report = time.perf_counter()
            self.progress(self.t[k], self.duration)

    def result(self, arm: ArmModel, data: pin.Data, **fields) -> RunResult:
        k = self.count
        return RunResult.from_samples(
            arm, self.t[:k], self.q[:k], self.v[:k], self.z[:k], self.u[:k], a=self.a[:k], data=data, **fields
        )


ERROR_CONSTANTS = {1: 1.0 / 2.0, 2: 2.0 / 9.0, 3: 3.0 / 22.0}  # |C_{k+1}| of BDF-k


class ImexBdf:
    """Linearly implicit variable-step BDF stepper of order 1-3 (see the module docstring).

    Keeps the last ``order + 1`` accepted states and their times, newest first;
    ``step(h, controller)`` returns a candidate and sets ``last_error``, its local
    tip error estimate (m); ``accept`` takes it.  The order ramps up over the first steps.
    ``prescribed`` motors follow their motion exactly (module docstring); the accelerations
    and drive torques of the accepted states are kept for the output samples (``sample``).
    A step allocates no scratch of its own: its candidate lives in a buffer that the next step overwrites.
    """

    def __init__(
        self,
        arm: ArmModel,
        disturbances: Disturbances,
        order: int = 2,
        *,
        data: pin.Data | None = None,
        prescribed: PrescribedMotion | None = None,
    ):
        if order not in ERROR_CONSTANTS:
            raise ConfigError(f"order must be 1, 2 or 3, got {order!r}")
        self.arm = arm
        self.order = order
        self.model = pin.Model(arm.model)  # private copy: its armature is the stepper's scratch
        self.data = arm.create_data() if data is None else data
        self.nv = nv = arm.nv
        self.motor = np.asarray(arm.motor_v, dtype=np.int64)
        self.disturbances = disturbances
        self.friction = disturbances.friction
        self._friction = kernels.friction_vector(disturbances.friction)
        cog = disturbances.cogging
        self._cogging_amplitude = 0.0 if cog is None else float(cog.amplitude)
        self._cogging_poles = 0.0 if cog is None else float(cog.poles)
        self._cogging_coefficients = np.zeros(0) if cog is None else np.array(cog.coefficients, dtype=float)
        self.weights = _lever_arms(arm, self.data)

        size = 2 * nv + arm.n_motors
        self.T = np.zeros(order + 1)  # accepted times, newest first (the first ``count`` are valid)
        self.Y = np.empty((order + 1, size))  # accepted states, rows as T
        self.count = 0
        self.last_error = 0.0  # m, local tip error estimate of the last candidate
        # scratch of one step
        self._yh = np.empty(size)
        self._rhs, self._diag = np.empty(nv), np.empty(nv)
        self._z10, self._sigma = np.zeros(arm.n_motors), np.zeros(arm.n_motors)
        self._controller: Controller | None = None  # the controller whose feedback_gains are in _kp, _kd
        self._gains_version = 0  # and its gains_version when they were read
        self._kp, self._kd = np.zeros(arm.n_motors), np.zeros(arm.n_motors)
        # prescribed motors: a constraint on their joints, the controller's torque there replaced by the drive's
        self.prescribed = prescribed
        self.driven = np.zeros(0, dtype=np.int64) if prescribed is None else np.array(prescribed.motors, dtype=np.int64)
        self._driven_v = self.motor[self.driven]
        self._lock = lock_armature(arm, self.driven, self.data) if self.driven.size else np.zeros(0)
        self.weights[self._driven_v] = 0.0
        self.A = np.zeros((order + 1, nv))  # accelerations of the accepted states, rows as T
        self.D = np.zeros((order + 1, self.driven.size))  # drive torques of the accepted states, rows as T
        self._a1, self._drive1 = np.zeros(nv), np.zeros(self.driven.size)  # of the last candidate
        self._u = np.zeros(arm.n_motors)  # commanded torques of a step with driven motors
        self._yb = np.empty(size)  # the last candidate y1, which ``step`` returns
        self._qh, self._vh = self._yh[:nv], self._yh[nv : 2 * nv]  # the extrapolation's angles and rates, views
        self._friction_on = disturbances.friction is not None
        self._w = np.empty(order + 1)  # interpolation weights of ``sample``

    def reset(self, t0: float, q, v, z, a=None, drive=None) -> None:
        """Start at (q, v, z); a (nv,) and drive (n,) are the outputs there (zeros if omitted;
        with prescribed motors a is the first step's error reference and must be given)."""
        self.T[0] = t0
        self.Y[0] = np.concatenate([q, v, z])
        self.A[0] = 0.0 if a is None else a
        self.D[0] = 0.0 if drive is None else drive
        self.count = 1

    @property
    def time(self) -> float:
        """Time of the last accepted state, s."""
        return float(self.T[0])

    def accept(self, t1: float, y1: np.ndarray) -> None:
        kernels.push_history(self.T, self.Y, self.A, self.D, t1, y1, self._a1, self._drive1)
        if self.count <= self.order:
            self.count += 1

    @property
    def current_order(self) -> int:
        """BDF order of the next step: it ramps up so that the last k + 1 states exist for the error estimate."""
        return max(1, min(self.order, self.count - 1))

    def step(self, h: float, controller: Controller) -> tuple[np.ndarray, np.ndarray]:
        """Candidate state at t_n + h and the torque commanded for it, ((2 nv + N,), (N,)); the state is
        the stepper's buffer, which the next step overwrites (``accept`` copies it).

        Sets ``last_error``: Milne's device, BDF-k's error constant times the lever-arm
        weighted deviation of the candidate from the extrapolation of the last k + 1
        states (``kernels.correct``); on the first step, whose history is the initial state
        alone, the deviation from explicit Euler (``_first_step_deviation``).
        """
        nv = self.nv
        t1 = self.T[0] + h
        k = max(1, min(self.order, self.count - 1))  # current_order
        yb, yh, qh, vh = self._yb, self._yh, self._qh, self._vh
        g = kernels.predict(self.T, self.Y, k, t1, yb, yh)
        driven, dv, prescribed = self.driven, self._driven_v, self.prescribed
        version = getattr(controller, "gains_version", 0)  # estimated gains change during a run
        if controller is not self._controller or version != self._gains_version:
            self._controller, self._gains_version = controller, version
            self._kp, self._kd = feedback_gains(controller, self.arm)
            self._kp[driven] = self._kd[driven] = 0.0  # the drive holds the driven motors, not the feedback
        if prescribed is None:
            u = np.asarray(controller(t1, qh, vh), dtype=float)
        else:  # the driven joints are known at t1: linearize there, not at their extrapolation
            exact = prescribed.at(t1)
            u = self._u
            hold_driven(exact, dv, driven, nv, yh, u)  # the controller sees the driven joints where they are
            u[:] = controller(t1, qh, vh)
            hold_driven(exact, dv, driven, nv, yh, u)  # and its torques on them give way to the drive's
        rhs, diag, z10, sigma = self._rhs, self._diag, self._z10, self._sigma
        kernels.stiff_terms(
            yh, yb, g, self.arm.stiffness, self.arm.damping, self.motor, u, self._kp, self._kd,
            self._friction, self._cogging_amplitude, self._cogging_poles, self._cogging_coefficients,
            rhs, diag, z10, sigma,
        )  # fmt: skip
        if prescribed is not None:
            lock_driven(exact, dv, self._lock, diag, rhs)
        self.model.armature = diag
        a = self._a1
        a[:] = pin.aba(self.model, self.data, qh, vh, rhs)
        m = k + 1 if self.count > k else 0
        deviation = kernels.correct(
            yb, a, g, self.motor, z10, sigma, self._friction_on, self.T, self.Y, m, t1, self.weights, h, FRICTION_WEIGHT
        )
        if m == 0:  # the first step: implicit Euler against explicit Euler from the initial state
            deviation = self._first_step_deviation(yb, h, controller)
        if prescribed is not None:  # given, not integrated (their error weight is zero)
            release_driven(exact, dv, nv, self._lock, self._a1, yb, self._drive1)
        self.last_error = ERROR_CONSTANTS[k] * deviation
        return yb, u

    def _first_step_deviation(self, y1: np.ndarray, h: float, controller: Controller) -> float:
        """Lever-arm weighted deviation of y1 from y0 + h f(y0), as ``kernels.correct`` measures it (m).

        Only the first step lacks the two states Milne's device needs for BDF1; the
        derivative at the initial state (one plain forward dynamics) stands in for the
        second.  Without it the first steps went unchecked: a motor torque that starts
        at a non-zero value sets off a transient of microseconds at the light rods next to
        the motors, whose friction keeps what the unchecked steps did to it.  With
        prescribed motors the derivative is the constrained one ``reset`` was given.
        """
        nv = self.nv
        y0 = self.Y[0]
        q0, v0, z0 = y0[:nv], y0[nv : 2 * nv], y0[2 * nv :]
        if self.prescribed is None:
            u0 = np.asarray(controller(self.T[0], q0, v0), dtype=float)
            a0 = forward_dynamics(self.arm, q0, v0, u0, z0, self.disturbances, self.data)
        else:
            a0 = self.A[0]
        dq = y1[:nv] - (q0 + h * v0)
        dv = y1[nv : 2 * nv] - (v0 + h * a0)
        return float(np.sum(self.weights * (np.abs(dq) + h * np.abs(dv))))

    def interpolate(self, t: float) -> np.ndarray:
        """State at t in [t_{n-1}, t_n] from the polynomial through the last k + 1 states."""
        return self.sample(t)[0]

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """State (2 nv + N,), joint accelerations (nv,) and drive torques (n,) at t in [t_{n-1}, t_n],
        from the polynomials through the last k + 1 accepted steps (at t_n: the step's own); new arrays."""
        m = min(self.current_order + 1, self.count)
        w = self._w[:m]
        kernels.lagrange_weights(t, self.T, m, w)
        return w @ self.Y[:m], w @ self.A[:m], w @ self.D[:m] if self.D.shape[1] else np.zeros(0)


def _lever_arms(arm: ArmModel, data: pin.Data) -> np.ndarray:
    """Distance from every joint to the tip (the last joint without a tip frame) of the straight arm, (nv,), m."""
    nodes = arm.nodes(arm.neutral(), data)
    w = np.linalg.norm(nodes[-1] - nodes[: arm.nv], axis=1)
    return np.maximum(w, 1e-3 * max(w.max(), 1e-3))


def default_order(arm: ArmModel, *, adaptive: bool = True) -> int:
    """BDF order of ``simulate``: 3 for adaptive steps on an arm whose every spring has a damper, else 2.

    BDF3 is A(86 deg)-stable only: lightly damped modes limit its step, which the
    step controller finds; fixed steps get the L-stable BDF2.
    """
    springs = arm.stiffness > 0
    return 3 if adaptive and np.all(arm.damping[springs] > 0) else 2


def resolved_stepping(arm: ArmModel, stepping: Stepping | None = None) -> dict:
    """How ``simulate`` steps with ``stepping``, every default filled in (run metadata, provenance).

    Returns ``method`` ("imex-bdf1" to "imex-bdf3"), ``stepping`` ("Fixed" or
    "Adaptive"), the stepping's fields (Fixed: ``dt``; Adaptive: ``tol``, ``max_dt``)
    and ``order``, the BDF order it runs at.
    """
    stepping = check_stepping(stepping)
    order = default_order(arm, adaptive=isinstance(stepping, Adaptive)) if stepping.order is None else stepping.order
    return {"method": f"imex-bdf{order}", "stepping": type(stepping).__name__, **asdict(stepping), "order": order}


def simulate(
    arm: ArmModel,
    controller: Controller | None = None,
    *,
    duration: float,
    disturbances: Disturbances | None = None,
    stepping: Stepping | None = None,
    output_dt: float = 1e-3,
    q0=None,
    v0=None,
    z0=None,
    desired=None,
    data: pin.Data | None = None,
    progress: Progress | None = None,
    prescribed: PrescribedMotion | None = None,
    signals: bool = True,
) -> RunResult:
    """Integrate the plant with the linearly implicit BDF stepper.

    Parameters
    ----------
    arm : ArmModel
    controller : callable (t, q, v) -> u, optional
        Commanded motor torques (N,), N m; zero input if omitted.  Called once
        per step at t_{n+1} with the extrapolated state, and at every output
        sample with the interpolated state.  Feedback it declares through
        ``feedback_gains()`` (``control.JointPD`` does) is linearized into the
        implicit step like a spring and damper; a controller (or a part of a
        ``ControllerSum``) that declares nothing gets its diagonal motor feedback
        estimated by finite differences (``control.FiniteDifferenceGains``); any
        other dependence on (q, v) is explicit.
    duration : float
        Simulated time, s.
    disturbances : Disturbances, optional
        Friction (eq. 14) and cogging (eq. 15) acting on the motors; none if omitted.
    stepping : stepping.Fixed or stepping.Adaptive, optional
        ``Adaptive()`` by default: a local tip error of ``DEFAULT_TOL``, steps of at most
        ``DEFAULT_DT``, BDF order from ``default_order`` (3 when every spring has a
        damper: BDF3 is only A(86 deg)-stable, the step controller keeps the lightly
        damped modes stable; 20x more accurate per step on the paper's arm; else 2,
        L-stable).  ``Fixed(dt)`` steps of dt, shrunk to divide ``output_dt``.  See
        docs/integrator.md.
    output_dt : float
        Sampling of the returned run, s (``sample_times``).
    q0, v0, z0 : array_like, optional
        Initial joint angles, rates (nv,) and friction torques (N,); straight at rest by default.
    desired : trajectories.TipPath, optional
        The desired path, whose link ends the run records (``RunResult.ends_desired``).
    data : pinocchio.Data, optional
        Scratch space (``ArmModel.create_data``); a new one if omitted.
    progress : callable (t, duration), optional
    prescribed : PrescribedMotion, optional
        Motors that follow a motion exactly (module docstring); their joints start on
        it (q0 and v0 entries for them are replaced), the controller's torques for them
        are ignored, and ``u`` records the torque each drive needs.  The driven joints'
        angles, rates and accelerations are recorded from the motion itself.
    signals : bool
        False: the run's ``deflection`` and ``tip_acceleration`` are left None (a few per cent
        of a 2 x 99 run's wall; ``RunResult.with_signals`` adds them later), for runs of
        which only the link ends count (the pre-shaping's searches).

    Returns
    -------
    RunResult
        Samples at 0, output_dt, ...  ``a`` holds the joint accelerations: the
        steps' own at their ends, interpolated between.

    Raises
    ------
    SimulationDiverged
        On a non-finite or runaway state, naming the time.
    SimulationStalled
        Adaptive steps only: when the last ``STALL_STEPS`` accepted steps average
        less than ``STALL_FRACTION`` of the largest step, or ``STALL_WALL_S`` of wall
        time advance the run by less than it; a one-line diagnosis with the fix, and
        the run so far in its ``result``.
    SimulationInterrupted
        Ctrl-C stopped the run; its ``result`` holds the samples computed so far
        (status "interrupted").  Also a ``KeyboardInterrupt``.
    """
    stepping = check_stepping(stepping)
    check_times(duration, output_dt, stepping, reach=arm.reach, sample_bytes=sample_bytes(arm))
    disturbances = Disturbances() if disturbances is None else disturbances
    if isinstance(stepping, Adaptive):
        tol, dt = stepping.tol, stepping.max_dt
    else:
        tol, dt = None, stepping.dt
    times = sample_times(duration, output_dt)
    q, v, z = _initial_state(arm, q0, v0, z0, prescribed)
    meta = resolved_stepping(arm, stepping)  # the stepping as given, with the order it runs at
    order = meta["order"]
    data = arm.create_data() if data is None else data
    stepper = ImexBdf(arm, disturbances, order, data=data, prescribed=prescribed)
    if controller is None:
        controller = zero_input(arm.n_motors)
    else:
        from flexarm_pin.control.controllers import with_feedback_gains  # control builds on this module's Controller

        controller = with_feedback_gains(controller, arm.motor_v)
    u0 = np.asarray(controller(0.0, q, v), dtype=float)
    a0, drive0 = _initial_outputs(arm, q, v, u0, z, disturbances, prescribed, stepper)
    stepper.reset(0.0, q, v, z, a0, drive0)
    nv = arm.nv
    driven = stepper.driven
    sampler = _Sampler(times, nv, arm.n_motors, progress, duration)
    sampler.record(q, v, z, _with_drive(u0, driven, drive0), a0)
    if tol is None:
        sub = max(1, int(np.ceil(output_dt / dt - 1e-9)))
        h = output_dt / sub
    else:
        h = min(dt, INITIAL_DT)
    steps = rejected = 0
    accepted: list[float] = []  # times of the accepted steps, s
    k = 1
    t_end = times[-1]
    sample_t, n_samples = times.tolist(), len(times)  # floats: a numpy scalar costs a lookup per use
    wall0 = time.perf_counter()
    watch = _StallWatch(dt)  # adaptive steps only: fixed ones cannot shrink

    def result(status: str, **extra) -> RunResult:
        fields = {"status": status, "n_steps": steps, "wall_time_s": time.perf_counter() - wall0}
        meta_run = {**meta, "rejected": rejected, **extra}
        return sampler.result(arm, data, desired=desired, step_times=np.array(accepted), meta=meta_run, signals=signals, **fields)

    try:
        while k < n_samples:
            if tol is None:
                h_try = h
            else:
                remaining = t_end - stepper.time
                # never leave a sliver of a step before the end
                h_try = remaining if remaining <= h else (remaining / 2 if remaining < 1.5 * h else h)
            y1, _ = stepper.step(h_try, controller)
            if tol is not None:
                err = stepper.last_error / tol
                expo = 1.0 / (stepper.current_order + 1)
                factor = min(MAX_GROWTH, max(MIN_SHRINK, SAFETY * (1.0 / max(err, 1e-10)) ** expo))
                if err > 1.0:
                    rejected += 1
                    h = h_try * max(MIN_SHRINK, SAFETY * err**-REJECTED_EXPONENT)
                    watch.rejected(stepper.time, h)
                    continue
                h = min(dt, h_try * factor)
            t1 = stepper.time + h_try
            if tol is None and abs(t1 - sample_t[k]) < 1e-9 * output_dt:
                t1 = sample_t[k]
            stepper.accept(t1, y1)
            accepted.append(t1)
            steps += 1
            if tol is not None:
                watch.accepted(t1, h_try, y1[nv : 2 * nv])
            while k < n_samples and sample_t[k] <= t1 + 1e-12 * output_dt:
                tk = sample_t[k]
                if tk >= t1:
                    y, ak, drive = y1, stepper.A[0], stepper.D[0]
                else:
                    y, ak, drive = stepper.sample(tk)
                    if prescribed is not None:  # between steps the driven joints are known exactly
                        dv = arm.motor_v[driven]
                        y[dv], y[nv + dv], ak[dv] = prescribed.at(tk)
                qk, vk = y[:nv], y[nv : 2 * nv]
                uk = _with_drive(np.asarray(controller(tk, qk, vk), dtype=float), driven, drive)
                sampler.record(qk, vk, y[2 * nv :], uk, ak)
                k += 1
    except KeyboardInterrupt:
        raise SimulationInterrupted(stepper.time, result("interrupted")) from None
    except SimulationStalled as e:
        cause = stall_cause(arm, controller, stepper.time, stepper.Y[0], stepper.A[0], slow=watch.slow)
        stall = SimulationStalled(e.t, f"{e.reason}; {cause}")
        stall.result = result("stalled", diagnosis=str(stall))
        raise stall from None
    except SimulationDiverged as e:
        e.result = result("diverged", diagnosis=str(e))  # the samples recorded are finite (_Sampler.record)
        raise
    return result("ok")
