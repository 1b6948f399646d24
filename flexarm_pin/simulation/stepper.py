"""The IMEX-BDF stepper and its step control (the integrator's core, under the driver ``integrate.simulate``).

A linearly implicit, variable-step BDF of order 1-3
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
tip tolerance (Milne's device, joints weighted by their lever arm to the tip).

``ImexBdf.step`` advances by one accepted step, its rejections inside, as scipy's
``OdeSolver.step``; its ``StepControl`` sizes the steps (fixed ones dividing the output
sampling, or ones adapted to the tolerance).  ``ImexBdf.attempt`` is one step of a given
length, unchecked; ``ImexBdf.sample`` interpolates between accepted steps.
docs/integrator.md gives the choices and the measurements behind the defaults.

The slow, simple reference path the tests compare it with is ``reference.simulate_reference``."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from flexarm_pin.errors import ConfigError
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.dynamics import forward_dynamics, lock_armature
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.simulation import stepper_kernels as kernels
from flexarm_pin.simulation.feedback import Controller
from flexarm_pin.simulation.prescribed import PrescribedMotion, hold_driven, lock_driven, release_driven
from flexarm_pin.simulation.stepping import GRID_ROUNDING, Adaptive, Stepping, check_order

INITIAL_DT = 1.0e-5  # s, first adaptive step
SAFETY, MAX_GROWTH, MIN_SHRINK = 0.9, 2.0, 0.2  # step-size controller
MIN_ERROR_RATIO = 1e-10  # error / tol below which a step grows as if it were this: at most MAX_GROWTH anyway
FRICTION_WEIGHT = 0.02  # m per N m: a friction-state error's effect on the later tip in stick-slip (docs/integrator.md)
# a rejected step shrinks as for an O(h^2) error: the friction states' error across a motor-rate
# sign change (the |w| kink of eq. 14) scales so, not as h^(k+1)
REJECTED_EXPONENT = 0.5

ERROR_CONSTANTS = {1: 1.0 / 2.0, 2: 2.0 / 9.0, 3: 3.0 / 22.0}  # |C_{k+1}| of BDF-k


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


class StepControl:
    """How ``ImexBdf.step`` sizes its steps, from a ``stepping.Fixed`` or ``stepping.Adaptive``.

    Fixed: steps of ``output_dt / ceil(output_dt / dt)``, a whole number of them per output
    interval; a step that ends within ``GRID_ROUNDING`` output intervals of the next sample ends
    on it.  Adaptive: the elementary controller on the local tip error, first step
    ``INITIAL_DT``, at most ``max_dt``, a rejected step shrunk as for an O(h^2) error
    (``REJECTED_EXPONENT``); never a sliver of a step left before ``t_end`` (s).
    ``h`` is the next step to try, ``rejected`` the steps rejected so far.
    """

    def __init__(self, stepping: Stepping, *, t_end: float, output_dt: float):
        self.t_end, self.output_dt = t_end, output_dt
        self.adaptive = isinstance(stepping, Adaptive)
        self.tol = stepping.tol if isinstance(stepping, Adaptive) else None  # m
        self.max_dt = stepping.max_dt if isinstance(stepping, Adaptive) else stepping.dt  # s
        if self.adaptive:
            self.h = min(self.max_dt, INITIAL_DT)
        else:
            self.h = output_dt / max(1, int(np.ceil(output_dt / self.max_dt - GRID_ROUNDING)))
        self.planned = self.h  # the step trial() was asked for, before it shortened one to land on t_end
        self.rejected = 0

    def trial(self, t: float) -> float:
        """The step to try from ``t`` (s), s."""
        self.planned = self.h
        if not self.adaptive:
            return self.h
        remaining, h = self.t_end - t, self.h
        # never leave a sliver of a step before the end
        return remaining if remaining <= h else (remaining / 2 if remaining < 1.5 * h else h)

    def aim(self, t_end: float, interval: float | None = None) -> None:
        """Steps from now on end at ``t_end`` (s) instead, e.g. a co-simulation's next communication point;
        fixed steps split ``interval`` (s, default the output interval) into equal steps of at most dt."""
        self.t_end = t_end
        if not self.adaptive and interval is not None:
            self.output_dt = interval
            self.h = interval / max(1, int(np.ceil(interval / self.max_dt - GRID_ROUNDING)))

    def restart(self) -> None:
        """The next adaptive step is a first one again (``INITIAL_DT``), as after a run's start."""
        if self.adaptive:
            self.h = min(self.max_dt, INITIAL_DT)

    def judge(self, h: float, error: float, order: int) -> bool:
        """Whether a step of ``h`` (s) whose local error estimate is ``error`` (m), at BDF order ``order``,
        is accepted; sets the next step ``h``."""
        if self.tol is None:
            return True
        err = error / self.tol
        if err > 1.0:
            self.rejected += 1
            self.h = h * max(MIN_SHRINK, SAFETY * err**-REJECTED_EXPONENT)
            return False
        factor = min(MAX_GROWTH, max(MIN_SHRINK, SAFETY * (1.0 / max(err, MIN_ERROR_RATIO)) ** (1.0 / (order + 1))))
        proposed = min(self.max_dt, h * factor)
        # a step shortened to land on t_end says nothing about the step the arm needs after it
        self.h = proposed if h >= self.planned else max(proposed, self.planned)
        return True

    def landing(self, t1: float, next_sample: float | None) -> float:
        """Where an accepted step that ends at ``t1`` ends: on ``next_sample`` (s) if fixed steps end within
        rounding of it, on ``t_end`` if an adaptive one does, else at ``t1``."""
        if not self.adaptive and next_sample is not None and abs(t1 - next_sample) < GRID_ROUNDING * self.output_dt:
            return next_sample
        if self.adaptive and abs(t1 - self.t_end) < GRID_ROUNDING * self.max_dt:
            return self.t_end  # the step trial() sized to land there: on it, not a rounding away
        return t1


class ImexBdf:
    """Linearly implicit variable-step BDF stepper of order 1-3 (see the module docstring).

    Keeps the last ``order + 1`` accepted states and their times, newest first.
    ``step(controller)`` advances by one accepted step, sized by ``control`` (a ``StepControl``),
    its rejections inside.  Underneath, ``attempt(h, controller)`` returns a candidate after h and
    sets ``last_error``, its local tip error estimate (m); ``accept`` takes it.  The order ramps up
    over the first steps.  ``prescribed`` motors follow their motion exactly (module docstring);
    the accelerations and drive torques of the accepted states are kept for the output samples
    (``sample``).  A step allocates no scratch of its own: its candidate lives in a buffer that
    the next step overwrites.
    """

    def __init__(
        self,
        arm: ArmModel,
        disturbances: Disturbances,
        order: int = 2,
        *,
        data: pin.Data | None = None,
        prescribed: PrescribedMotion | None = None,
        control: StepControl | None = None,
    ):
        check_order("ImexBdf", order, optional=False)
        self.arm = arm
        self.control = control  # how ``step`` sizes its steps (None: ``attempt`` only)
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
    def lock(self) -> np.ndarray:
        """Armature (n,) that locks the driven joints (``dynamics.lock_armature``); empty without prescribed motors."""
        return self._lock

    @property
    def position_gains(self) -> np.ndarray:
        """kp (N,) of the controller's motor feedback at the last step (declared or estimated), N m/rad."""
        return self._kp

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

    def step(
        self,
        controller: Controller,
        *,
        next_sample: float | None = None,
        on_rejected: Callable[[float, float], None] | None = None,
    ) -> float:
        """Advance by one accepted step, as scipy's ``OdeSolver.step``; returns its length h (s).

        Tries the step ``control`` proposes (``attempt``) until ``control`` accepts one, calling
        ``on_rejected(t, h)`` (s, s) after each rejection with the next step to try (the driver's
        watch); the accepted step ends at ``control.landing(t + h, next_sample)``.
        """
        control = self.control
        if control is None:
            raise RuntimeError("ImexBdf.step needs a StepControl (ImexBdf(..., control=...)); attempt(h) takes a step of h")
        while True:
            h = control.trial(self.time)
            y1, _ = self.attempt(h, controller)
            if control.judge(h, self.last_error, self.current_order):
                break
            if on_rejected is not None:
                on_rejected(self.time, control.h)
        self.accept(control.landing(self.time + h, next_sample), y1)
        return h

    def attempt(self, h: float, controller: Controller) -> tuple[np.ndarray, np.ndarray]:
        """Candidate state at t_n + h and the torque commanded for it, ((2 nv + N,), (N,)); the state is
        the stepper's buffer, which the next step overwrites (``accept`` copies it).

        Unchecked (``step`` checks it).  Sets ``last_error``: Milne's device, BDF-k's error
        constant times the lever-arm weighted deviation of the candidate from the extrapolation
        of the last k + 1 states (``kernels.correct``); on the first step, whose history is the
        initial state alone, the deviation from explicit Euler (``_first_step_deviation``).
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
