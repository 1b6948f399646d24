"""Time integration of the stiff plant (fifth stage of the data flow): the driver.

``simulate`` is a short loop over the IMEX-BDF stepper (``stepper.ImexBdf``, the method and its
step control): step, sample, watch, assemble.  Each pass advances by one accepted step
(``ImexBdf.step``), records the output samples it passed (interpolated, the driven joints of a
prescribed motion taken from the motion itself), and lets the stall watch (``watch.StallWatch``)
see it; the run's samples become a ``RunResult``, or the ``result`` of the error that stopped it
(``SimulationDiverged``, ``SimulationStalled``, ``SimulationInterrupted``).

The slow, simple reference path the tests compare it with is ``reference.simulate_reference``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict

import numpy as np
import pinocchio as pin

# SimulationDiverged, SimulationStalled and SimulationInterrupted, Controller, feedback_gains and stall_cause are
# imported from here too (their former home)
from flexarm_pin.errors import ConfigError, SimulationDiverged, SimulationInterrupted, SimulationStalled
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.dynamics import forward_dynamics, prescribed_forward_dynamics
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.simulation import stepper_kernels as kernels
from flexarm_pin.simulation.accuracy import check_stepping_of, with_estimate
from flexarm_pin.simulation.feedback import Controller, with_feedback_gains
from flexarm_pin.simulation.prescribed import PrescribedMotion
from flexarm_pin.simulation.results import RunResult
from flexarm_pin.simulation.stepper import ImexBdf, StepControl
from flexarm_pin.simulation.stepper import feedback_gains as feedback_gains
from flexarm_pin.simulation.stepping import GRID_ROUNDING, MAX_SAMPLES, Adaptive, Stepping, check_stepping, check_times
from flexarm_pin.simulation.watch import StallWatch, StickSlipCount, stall_cause

RunProgress = Callable[[float, float], None]
"""progress(t, duration), s and s: how far a run is, called about twice a second of wall time."""

MAX_RATE = 1.0e5  # rad/s: a joint rate beyond this means the run has diverged
SAMPLE_REACHED = 1e-12  # a sample at most this many output intervals after a step's end is recorded from that step


def zero_input(n_motors: int) -> Controller:
    """The controller of no input: u = 0 (N,)."""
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
    k = int(np.floor(duration / dt + GRID_ROUNDING))  # a duration within rounding of a multiple of dt ends on it
    return np.arange(k + 1) * dt


def sample_bytes(arm: ArmModel) -> int:
    """Bytes one output sample of ``simulate`` takes in memory: q, v, a (nv,), z, u (N,) and t, float64."""
    return 8 * (3 * arm.nv + 2 * arm.n_motors + 1)


def with_drive(u: np.ndarray, driven: np.ndarray, drive: np.ndarray) -> np.ndarray:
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
        arm, q, v, u, z, disturbances, driven=stepper.driven, ddtheta=prescribed(0.0)[2], lock=stepper.lock,
        model=stepper.model, data=stepper.data,
    )  # fmt: skip


def check_initial_state(arm: ArmModel, q0, v0, z0, prescribed: PrescribedMotion | None = None):
    """The initial (q, v, z) of a run as new float arrays (defaults: straight, at rest), each checked for its
    shape and finiteness (a ConfigError naming it); the driven joints of ``prescribed`` set on its motion."""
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
    """The output samples: at each sample time a step passes, the state interpolated between the accepted
    steps (the driven joints' taken from their motion); checked for divergence; reports progress."""

    def __init__(self, arm: ArmModel, times: np.ndarray, output_dt: float, progress, duration, prescribed, driven):
        k, nv, n = len(times), arm.nv, arm.n_motors
        self.t = times
        self.times = times.tolist()  # floats: a numpy scalar costs a lookup per use
        self.reached = SAMPLE_REACHED * output_dt  # s
        self.q = np.empty((k, nv))
        self.v = np.empty((k, nv))
        self.z = np.empty((k, n))
        self.u = np.empty((k, n))
        self.a = np.empty((k, nv))
        self.count = 0
        self.nv, self.prescribed, self.driven = nv, prescribed, driven
        self.driven_v = arm.motor_v[driven]
        self.progress = progress
        self.duration = duration
        self._last_report = time.perf_counter()

    @property
    def done(self) -> bool:
        """Every sample recorded."""
        return self.count == len(self.times)

    @property
    def next_time(self) -> float:
        """Time of the next sample to record, s."""
        return self.times[self.count]

    def passed(self, stepper: ImexBdf, controller: Controller) -> None:
        """Record every sample up to the end of the stepper's last accepted step."""
        nv, t1 = self.nv, stepper.time
        while self.count < len(self.times) and self.times[self.count] <= t1 + self.reached:
            tk = self.times[self.count]
            if tk >= t1:
                y, ak, drive = stepper.Y[0], stepper.A[0], stepper.D[0]
            else:
                y, ak, drive = stepper.sample(tk)
                if self.prescribed is not None:  # between steps the driven joints are known exactly
                    dv = self.driven_v
                    y[dv], y[nv + dv], ak[dv] = self.prescribed.at(tk)
            qk, vk = y[:nv], y[nv : 2 * nv]
            uk = with_drive(np.asarray(controller(tk, qk, vk), dtype=float), self.driven, drive)
            self.record(qk, vk, y[2 * nv :], uk, ak)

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


class _Run:
    """A run of ``simulate`` under way: its stepper, step control, samples, stall watch and accepted steps."""

    def __init__(
        self,
        arm: ArmModel,
        controller: Controller | None,
        stepping: Stepping,
        *,
        duration: float,
        output_dt: float,
        disturbances: Disturbances | None,
        initial: tuple,
        desired,
        data: pin.Data | None,
        progress: RunProgress | None,
        prescribed: PrescribedMotion | None,
        signals: bool,
    ):
        """As ``simulate``'s arguments, ``initial`` its (q0, v0, z0)."""
        disturbances = Disturbances() if disturbances is None else disturbances
        times = sample_times(duration, output_dt)
        q0, v0, z0 = initial
        q, v, z = check_initial_state(arm, q0, v0, z0, prescribed)
        self.meta = resolved_stepping(arm, stepping)  # the stepping as given, with the order it runs at
        self.data = arm.create_data() if data is None else data
        self.control = StepControl(stepping, t_end=times[-1], output_dt=output_dt)
        self.stepper = stepper = ImexBdf(
            arm, disturbances, self.meta["order"], data=self.data, prescribed=prescribed, control=self.control
        )
        if controller is None:
            controller = zero_input(arm.n_motors)
        else:
            controller = with_feedback_gains(controller, arm.motor_v)
        self.controller = controller
        u0 = np.asarray(controller(0.0, q, v), dtype=float)
        a0, drive0 = _initial_outputs(arm, q, v, u0, z, disturbances, prescribed, stepper)
        stepper.reset(0.0, q, v, z, a0, drive0)
        self.sampler = _Sampler(arm, times, output_dt, progress, duration, prescribed, stepper.driven)
        self.sampler.record(q, v, z, with_drive(u0, stepper.driven, drive0), a0)
        self.arm, self.desired, self.signals = arm, desired, signals
        self.accepted: list[float] = []  # ends of the accepted steps, s
        self.wall0 = time.perf_counter()
        self.watch = StallWatch(self.control.max_dt)  # adaptive steps only: fixed ones cannot shrink
        self.on_rejected = self.watch.rejected if self.control.adaptive else None
        self.free = [j for j in range(arm.n_motors) if j not in set(stepper.driven.tolist())]  # motors not prescribed
        self.stick = StickSlipCount(arm.nv + arm.motor_v[self.free], self.free, friction=disturbances.friction is not None)

    def integrate(self) -> RunResult:
        """Step until every sample is recorded: the run, or the error that stopped it with the run so far."""
        stepper, sampler = self.stepper, self.sampler
        try:
            while not sampler.done:
                h = stepper.step(self.controller, next_sample=sampler.next_time, on_rejected=self.on_rejected)
                self.step_accepted(h)
                sampler.passed(stepper, self.controller)
        except KeyboardInterrupt:
            raise SimulationInterrupted(stepper.time, self.result("interrupted")) from None
        except SimulationStalled as e:
            raise self.stalled(e) from None
        except SimulationDiverged as e:
            e.result = self.result("diverged", diagnosis=str(e))  # the samples recorded are finite (_Sampler.record)
            raise
        return self.result("ok")

    def step_accepted(self, h: float) -> None:
        """After the stepper's accepted step of ``h`` (s): its end kept, the stick-slip count and the stall watch told."""
        t1 = self.stepper.time
        self.accepted.append(t1)
        self.stick.accepted(t1, self.stepper.Y[0], self.stepper.position_gains)
        if self.control.adaptive:
            self.watch.accepted(t1, h)

    def result(self, status: str, **extra) -> RunResult:
        """The samples so far as a run of ``status``, ``extra`` in its metadata."""
        fields = {"status": status, "n_steps": len(self.accepted), "wall_time_s": time.perf_counter() - self.wall0}
        stick = self.stick.meta()
        meta = {**self.meta, "rejected": self.control.rejected, **stick, **extra}
        step_times = np.array(self.accepted)
        return self.sampler.result(
            self.arm, self.data, desired=self.desired, step_times=step_times, meta=meta, signals=self.signals, **fields
        )

    def stalled(self, e: SimulationStalled) -> SimulationStalled:
        """The stall ``e`` with the likeliest cause the state shows (``watch.stall_cause``) and the run so far."""
        s = self.stepper
        cause = stall_cause(self.arm, self.controller, s.time, s.Y[0], s.A[0], slow=self.watch.slow)
        stall = SimulationStalled(e.t, f"{e.reason}; {cause}")
        stall.result = self.result("stalled", diagnosis=str(stall))
        return stall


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
    progress: RunProgress | None = None,
    prescribed: PrescribedMotion | None = None,
    signals: bool = True,
    check: bool = False,
) -> RunResult:
    """Integrate the plant with the IMEX-BDF stepper (``stepper.ImexBdf``): step, sample, watch, assemble.

    Parameters
    ----------
    arm : ArmModel
    controller : callable (t, q, v) -> u, optional
        Motor torques (N,), N m (``feedback.Controller``), zero if omitted.  Its declared feedback is
        implicit in the step, else estimated (``feedback.FiniteDifferenceGains``).
    duration : float
        Simulated time, s.
    disturbances : Disturbances, optional
        Friction (eq. 14) and cogging (eq. 15) acting on the motors; none if omitted.
    stepping : stepping.Fixed or stepping.Adaptive, optional
        ``Adaptive()`` by default, BDF order from ``default_order``; see docs/integrator.md.
    output_dt : float
        Sampling of the returned run, s (``sample_times``).
    q0, v0, z0 : array_like, optional
        Initial joint angles, rates (nv,) and friction torques (N,); straight at rest by default.
    desired : trajectories.TipPath, optional
        The desired path, whose link ends the run records (``RunResult.ends_desired``).
    data : pinocchio.Data, optional
        Scratch space (``ArmModel.create_data``); a new one if omitted.
    progress : callable (t, duration), optional
        ``RunProgress``.
    prescribed : PrescribedMotion, optional
        Motors that follow a motion exactly (``stepper``); their q0, v0 entries give way to it, their
        torques are the drive's (``u``), their angles, rates and accelerations the motion's.
    signals : bool
        False: no ``deflection``, ``tip_acceleration`` (``RunResult.with_signals`` adds them).
    check : bool
        Repeat the run at settings 100 times tighter (``accuracy.check_stepping_of``) and record the
        largest link-end distance between the two, m, as ``meta["accuracy_estimate_m"]``.

    Returns
    -------
    RunResult
        Samples at 0, output_dt, ...; ``a`` the steps' own accelerations, interpolated between.

    Raises
    ------
    SimulationDiverged, SimulationStalled, SimulationInterrupted
        A non-finite or runaway state; steps that crawl (``watch.StallWatch``), with a diagnosis of the
        cause; Ctrl-C (also a ``KeyboardInterrupt``).  Each holds the run so far in its ``result``.
    """
    stepping = check_stepping(stepping)
    check_times(duration, output_dt, stepping, reach=arm.reach, sample_bytes=sample_bytes(arm))
    run = _Run(
        arm, controller, stepping, duration=duration, output_dt=output_dt, disturbances=disturbances,
        initial=(q0, v0, z0), desired=desired, data=data, progress=progress, prescribed=prescribed, signals=signals,
    )  # fmt: skip
    result = run.integrate()
    if not check:
        return result
    tight = check_stepping_of(stepping, changed_sign=run.stick.changed)
    again = simulate(
        arm, controller, duration=duration, disturbances=disturbances, stepping=tight, output_dt=output_dt,
        q0=q0, v0=v0, z0=z0, desired=desired, data=data, progress=progress, prescribed=prescribed, signals=False,
    )  # fmt: skip
    return with_estimate(result, again, tight)
