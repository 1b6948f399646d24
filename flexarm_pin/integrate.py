"""Time integration of the stiff plant (fifth stage of the data flow).

Fast path: a linearly implicit, variable-step BDF2 ("IMEX-BDF2") built around one
Pinocchio ABA per step.  With y = (q, v, tau_f), BDF2 with step ratio
w = h_n / h_{n-1} reads y1 = ybar + gamma f(y1), ybar = ((1+w)^2 y_n - w^2 y_{n-1})/(1+2w),
gamma = h_n (1+w)/(1+2w) (BDF1 on the first step: ybar = y_n, gamma = h).
f is linearized about the extrapolated state yhat = (1+w) y_n - w y_{n-1} in its
stiff terms only:

* springs  -kappa sin(q1) ~ -kappa [sin(qhat) + cos(qhat) (q1 - qhat)]   (eq. 9)
* dampers  -c v1                                                         (eq. 10, exact)
* friction tau_f1 from eq. 14 linearized (implicit in tau_f and in the motor rate)

With q1 = qbar + gamma v1 and v1 = vbar + gamma a1 the step reduces to

    (M(qhat) + D) a1 = rhs - nle(qhat, vhat),
    D = gamma^2 kappa cos(qhat) + gamma c + B sigma B^T,

with D diagonal, which Pinocchio's ABA solves in O(n) through ``model.armature``.
Since y1 - yhat = O(h^2), the linearization error is O(h^3) per step and the
method keeps order 2 whatever the Jacobian error (a W-method); BDF2 is L-stable,
so the step is set by the motion's accuracy, not by the 1e6 1/s modes of a
99-rod link.

The step is adapted to a tolerance on the tip (``tol``, m): the local error is
estimated from y1 minus the quadratic extrapolation of the last three states
(Milne's device), measured on the joints weighted by their lever arm to the tip.
This matters at a start like the paper's, where the rigid torque grows as
sqrt(t) (the unfolded start is a singular configuration), and at friction
stick-slip transitions.  Output samples are interpolated (quadratic, as accurate
as the method).  With ``tol=None`` the step is fixed (convergence studies).
docs/integrator.md gives the measurements behind the defaults.

Reference path: ``simulate_reference`` integrates the same plant with scipy's
Radau at tight tolerance, Jacobian from Pinocchio's ABA derivatives; tests
compare the two.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

from .dynamics import forward_dynamics, friction_state_rate, joint_torque
from .model import ArmModel
from .torques import Disturbances, cogging_slope, friction_rate_jacobian

Controller = Callable[[float, np.ndarray, np.ndarray], np.ndarray]
"""u = controller(t, q, v): commanded motor torques (N,), N m."""

Progress = Callable[[float, float], None]
"""progress(t, duration), called about twice a second of wall time."""

DEFAULT_TOL = 1.0e-6  # m, local tip error per step; see docs/integrator.md
DEFAULT_DT = 2.0e-3  # s, largest adaptive step
INITIAL_DT = 1.0e-5  # s, first adaptive step
SAFETY, MAX_GROWTH, MIN_SHRINK = 0.9, 2.0, 0.2  # step-size controller
MIN_DT_FRACTION = 1e-6  # of dt: below this a step is accepted whatever its error
MAX_RATE = 1.0e5  # rad/s: a joint rate beyond this means the run has diverged


class SimulationDiverged(RuntimeError):
    """The integration produced a non-finite or runaway state."""

    def __init__(self, t: float, reason: str):
        super().__init__(f"simulation diverged at t = {t:.6g} s: {reason}")
        self.t = t


def zero_input(n_motors: int) -> Controller:
    u = np.zeros(n_motors)
    return lambda t, q, v: u


@dataclass
class Trajectory:
    """Raw samples of one integration; ``status`` is "ok" or "interrupted"."""

    t: np.ndarray  # (K,), s
    q: np.ndarray  # (K, nv), rad
    v: np.ndarray  # (K, nv), rad/s
    z: np.ndarray  # (K, N), N m, friction states tau_f
    u: np.ndarray  # (K, N), N m, commanded motor torques
    status: str = "ok"
    wall_time_s: float = 0.0
    steps: int = 0
    info: dict = field(default_factory=dict)


def _sample_times(duration: float, output_dt: float) -> np.ndarray:
    if not (np.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be positive and finite, got {duration!r}")
    if not (np.isfinite(output_dt) and output_dt > 0):
        raise ValueError(f"output_dt must be positive and finite, got {output_dt!r}")
    k = int(np.floor(duration / output_dt + 1e-9))
    return np.arange(k + 1) * output_dt


def _initial_state(arm: ArmModel, q0, v0, z0):
    n = arm.n_motors
    q = arm.neutral() if q0 is None else np.array(q0, dtype=float)
    v = np.zeros(arm.nv) if v0 is None else np.array(v0, dtype=float)
    z = np.zeros(n) if z0 is None else np.array(z0, dtype=float)
    for name, x, size in (("q0", q, arm.nv), ("v0", v, arm.nv), ("z0", z, n)):
        if x.shape != (size,):
            raise ValueError(f"{name} must have shape ({size},), got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ValueError(f"{name} must be finite")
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
        self.count = 0
        self.progress = progress
        self.duration = duration
        self._last_report = time.perf_counter()

    def record(self, q, v, z, u):
        k = self.count
        t = self.t[k]
        if not (np.all(np.isfinite(v)) and np.all(np.isfinite(q)) and np.all(np.isfinite(z))):
            raise SimulationDiverged(t, "non-finite state")
        if np.max(np.abs(v)) > MAX_RATE:
            raise SimulationDiverged(t, f"a joint rate exceeds {MAX_RATE:g} rad/s")
        self.q[k], self.v[k], self.z[k], self.u[k] = q, v, z, u
        self.count += 1
        if self.progress is not None and time.perf_counter() - self._last_report > 0.5:
            self._last_report = time.perf_counter()
            self.progress(t, self.duration)

    def result(self, status, wall, steps, info) -> Trajectory:
        k = self.count
        return Trajectory(self.t[:k], self.q[:k], self.v[:k], self.z[:k], self.u[:k], status, wall, steps, info)


class ImexBdf2:
    """Linearly implicit variable-step BDF2 stepper for the plant (see the module docstring).

    Keeps the last three accepted states and their times; ``step(h, controller)``
    returns the candidate y1 and its error estimate without accepting it.
    """

    def __init__(self, arm: ArmModel, disturbances: Disturbances, order: int = 2):
        if order not in (1, 2):
            raise ValueError(f"order must be 1 or 2, got {order!r}")
        self.arm = arm
        self.order = order
        self.model = pin.Model(arm.model)  # private copy: its armature is the stepper's scratch
        self.data = arm.data
        self.nv = arm.nv
        self.motor = [int(i) for i in arm.motor_v]
        self.friction = disturbances.friction
        self.cogging = disturbances.cogging
        self.weights = _lever_arms(arm)
        self.t: list[float] = []
        self.y: list[np.ndarray] = []

    def reset(self, t0: float, q, v, z) -> None:
        self.t = [t0]
        self.y = [np.concatenate([q, v, z])]

    def accept(self, t1: float, y1: np.ndarray) -> None:
        self.t = [t1] + self.t[:2]
        self.y = [y1] + self.y[:2]

    def error(self, y1: np.ndarray, h: float) -> float:
        """Local tip error estimate, m: lever-arm weighted |y1 - quadratic extrapolation| * 2/9."""
        if len(self.t) < 3:
            return 0.0
        t1 = self.t[0] + h
        t0, tm1, tm2 = self.t
        l0 = (t1 - tm1) * (t1 - tm2) / ((t0 - tm1) * (t0 - tm2))
        l1 = (t1 - t0) * (t1 - tm2) / ((tm1 - t0) * (tm1 - tm2))
        l2 = (t1 - t0) * (t1 - tm1) / ((tm2 - t0) * (tm2 - tm1))
        d = y1 - (l0 * self.y[0] + l1 * self.y[1] + l2 * self.y[2])
        nv = self.nv
        return (2.0 / 9.0) * float(self.weights @ (np.abs(d[:nv]) + h * np.abs(d[nv : 2 * nv])))

    def step(self, h: float, controller: Controller) -> tuple[np.ndarray, np.ndarray]:
        """Candidate state at t_n + h and the torque commanded for it, ((2 nv + N,), (N,))."""
        nv = self.nv
        t1 = self.t[0] + h
        y0 = self.y[0]
        if self.order == 1 or len(self.t) < 2:
            g, yb, yh = h, y0.copy(), y0
        else:
            w = h / (self.t[0] - self.t[1])
            g = h * (1.0 + w) / (1.0 + 2.0 * w)
            yb = ((1.0 + w) ** 2 * y0 - w * w * self.y[1]) / (1.0 + 2.0 * w)
            yh = (1.0 + w) * y0 - w * self.y[1]
        qh, vh = yh[:nv], yh[nv : 2 * nv]
        qb, vb = yb[:nv], yb[nv : 2 * nv]
        u = np.asarray(controller(t1, qh, vh), dtype=float)
        kappa = self.arm.stiffness
        cos_h = np.cos(qh)
        # spring linearized about qhat, evaluated at q1 = qbar + g vbar + g^2 a1; damper at v1 = vbar + g a1
        rhs = -kappa * (np.sin(qh) + cos_h * (qb + g * vb - qh)) - self.arm.damping * vb
        diag = (g * g) * kappa * np.maximum(cos_h, 0.0) + g * self.arm.damping
        z1_0, sigma = self._motor_terms(u, yh, yb, g, rhs, diag)
        self.model.armature = diag
        a = pin.aba(self.model, self.data, qh, vh, rhs)
        y1 = yb
        y1[nv : 2 * nv] += g * a
        y1[:nv] += g * y1[nv : 2 * nv]
        if self.friction is not None:
            y1[2 * nv :] = z1_0 + sigma * a[self.motor]
        return y1, u

    def _motor_terms(self, u, yh, yb, g, rhs, diag):
        """Add motor torques, cogging (explicit) and linearized friction (eq. 14) to rhs and diag in place.

        Scalar math per motor: N is small, and numpy's per-call overhead would dominate.
        Returns tau_f1 = z1_0 + sigma a1[motor], the friction torques at the new state.
        """
        nv = self.nv
        fr, cg = self.friction, self.cogging
        n = len(self.motor)
        z1_0 = np.zeros(n)
        sigma = np.zeros(n)
        for i, j in enumerate(self.motor):
            tau = float(u[i])
            if cg is not None:
                th = yh[j]
                tau += cg.amplitude * sum(b * math.sin(cg.poles * (m + 1) * th) for m, b in enumerate(cg.coefficients))
            if fr is not None:
                w, wb = yh[nv + j], yb[nv + j]
                zh, zb = yh[2 * nv + i], yb[2 * nv + i]
                e = math.exp(-((w / fr.stribeck_velocity) ** 2))
                lim = fr.coulomb_torque + (fr.static_torque - fr.coulomb_torque) * e
                dlim = -2.0 * (fr.static_torque - fr.coulomb_torque) * w / fr.stribeck_velocity**2 * e
                kf = fr.stiffness
                sgn = math.copysign(1.0, w) if w != 0.0 else 0.0
                rate = kf * (w - abs(w) * zh / lim)
                g_z = -kf * abs(w) / lim
                # the negative (Stribeck) part of d rate/d w stays explicit: implicit, it would make D indefinite
                g_w = max(kf * (1.0 - sgn * zh / lim + abs(w) * zh * dlim / lim**2), 0.0)
                den = 1.0 - g * g_z
                z1_0[i] = (zb + g * (rate - g_z * zh + g_w * (wb - w))) / den
                sigma[i] = g * g * g_w / den
                tau -= z1_0[i]
                diag[j] += sigma[i]
            rhs[j] += tau
        return z1_0, sigma

    def interpolate(self, t: float) -> np.ndarray:
        """State at t in [t_{n-1}, t_n] from the quadratic through the last three states."""
        if len(self.t) < 3:
            t0, tm1 = self.t[0], self.t[1]
            return self.y[1] + (t - tm1) / (t0 - tm1) * (self.y[0] - self.y[1])
        t0, tm1, tm2 = self.t
        l0 = (t - tm1) * (t - tm2) / ((t0 - tm1) * (t0 - tm2))
        l1 = (t - t0) * (t - tm2) / ((tm1 - t0) * (tm1 - tm2))
        l2 = (t - t0) * (t - tm1) / ((tm2 - t0) * (tm2 - tm1))
        return l0 * self.y[0] + l1 * self.y[1] + l2 * self.y[2]


def _lever_arms(arm: ArmModel) -> np.ndarray:
    """Distance from every joint to the tip in the straight configuration, (nv,), m."""
    data = arm.model.createData() if arm.nv < 60 else arm.data
    q = arm.neutral()
    pin.forwardKinematics(arm.model, data, q)
    if arm.end_frames:
        tip = pin.updateFramePlacement(arm.model, data, arm.end_frames[-1]).translation
    else:
        tip = data.oMi[arm.model.njoints - 1].translation
    w = np.empty(arm.nv)
    for j in range(1, arm.model.njoints):
        w[arm.model.joints[j].idx_v] = np.linalg.norm(tip - data.oMi[j].translation)
    return np.maximum(w, 1e-3 * max(w.max(), 1e-3))


def simulate(
    arm: ArmModel,
    *,
    duration: float,
    controller: Controller | None = None,
    disturbances: Disturbances = Disturbances(),
    output_dt: float = 1e-3,
    tol: float | None = DEFAULT_TOL,
    dt: float = DEFAULT_DT,
    order: int = 2,
    q0=None,
    v0=None,
    z0=None,
    progress: Progress | None = None,
) -> Trajectory:
    """Integrate the plant with the linearly implicit BDF2 stepper.

    Parameters
    ----------
    arm : ArmModel
    duration : float
        Simulated time, s.
    controller : callable (t, q, v) -> u, optional
        Commanded motor torques (N,), N m; zero input if omitted.  Called once
        per step at t_{n+1} with the extrapolated state (explicit feedback), and
        at every output sample with the interpolated state.
    disturbances : Disturbances
        Friction (eq. 14) and cogging (eq. 15) acting on the motors.
    output_dt : float
        Sampling of the returned trajectory, s.
    tol : float or None
        Local error tolerance on the tip, m; None for fixed steps of ``dt``
        (the step is then shrunk so that it divides ``output_dt``).
    dt : float
        Largest step (adaptive) or the step (fixed), s.
    order : {1, 2}
        BDF order of fixed-step runs (adaptive runs are order 2).
    q0, v0, z0 : array_like, optional
        Initial joint angles, rates (nv,) and friction torques (N,); straight at rest by default.
    progress : callable (t, duration), optional

    Returns
    -------
    Trajectory
        Samples at 0, output_dt, ...; ``status`` "interrupted" if Ctrl-C stopped
        the run (the samples computed so far are kept).

    Raises
    ------
    SimulationDiverged
        On a non-finite or runaway state, naming the time.
    """
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be positive and finite, got {dt!r}")
    if tol is not None and not (np.isfinite(tol) and tol > 0):
        raise ValueError(f"tol must be positive and finite, got {tol!r}")
    if tol is not None and order != 2:
        raise ValueError("adaptive steps (tol) need order 2")
    times = _sample_times(duration, output_dt)
    q, v, z = _initial_state(arm, q0, v0, z0)
    stepper = ImexBdf2(arm, disturbances, order)
    stepper.reset(0.0, q, v, z)
    controller = zero_input(arm.n_motors) if controller is None else controller
    nv = arm.nv
    sampler = _Sampler(times, nv, arm.n_motors, progress, duration)
    sampler.record(q, v, z, np.asarray(controller(0.0, q, v), dtype=float))
    if tol is None:
        sub = max(1, int(np.ceil(output_dt / dt - 1e-9)))
        h = output_dt / sub
    else:
        h = min(dt, INITIAL_DT)
    steps = rejected = 0
    status = "ok"
    k = 1
    t_end = times[-1]
    wall0 = time.perf_counter()
    try:
        while k < len(times):
            if tol is None:
                h_try = h
            else:
                h_try = min(h, t_end - stepper.t[0])
                if h_try <= MIN_DT_FRACTION * dt:
                    h_try = max(h_try, 1e-15)
            y1, _ = stepper.step(h_try, controller)
            if tol is not None:
                err = stepper.error(y1, h_try) / tol
                factor = min(MAX_GROWTH, max(MIN_SHRINK, SAFETY * (1.0 / max(err, 1e-10)) ** (1.0 / 3.0)))
                if err > 1.0 and h_try > MIN_DT_FRACTION * dt:
                    rejected += 1
                    h = h_try * factor
                    continue
                h = min(dt, h_try * factor)
            stepper.accept(stepper.t[0] + h_try, y1)
            steps += 1
            if tol is None and abs(stepper.t[0] - times[k]) < 1e-9 * output_dt:
                stepper.t[0] = times[k]
            while k < len(times) and times[k] <= stepper.t[0] + 1e-12 * output_dt:
                y = y1 if times[k] >= stepper.t[0] else stepper.interpolate(times[k])
                qk, vk = y[:nv], y[nv : 2 * nv]
                sampler.record(qk, vk, y[2 * nv :], np.asarray(controller(times[k], qk, vk), dtype=float))
                k += 1
    except KeyboardInterrupt:
        status = "interrupted"
    wall = time.perf_counter() - wall0
    info = {"method": "imex-bdf2" if order == 2 else "imex-bdf1", "tol": tol, "max_dt": dt, "rejected": rejected}
    return sampler.result(status, wall, steps, info)


def simulate_reference(
    arm: ArmModel,
    *,
    duration: float,
    controller: Controller | None = None,
    disturbances: Disturbances = Disturbances(),
    output_dt: float = 1e-3,
    rtol: float = 1e-10,
    atol: float = 1e-10,
    q0=None,
    v0=None,
    z0=None,
) -> Trajectory:
    """Slow, simple reference: scipy ``solve_ivp`` Radau on the plain forward dynamics.

    The controller is called with the exact state.  Use it to test ``simulate``.
    """
    times = _sample_times(duration, output_dt)
    q, v, z = _initial_state(arm, q0, v0, z0)
    nv, n = arm.nv, arm.n_motors
    controller = zero_input(n) if controller is None else controller
    data = arm.model.createData() if arm.nv < 60 else arm.data

    def split(t, y):
        q, v, z = y[:nv], y[nv : 2 * nv], y[2 * nv :]
        return q, v, z, np.asarray(controller(t, q, v), dtype=float)

    def rhs(t, y):
        q, v, z, u = split(t, y)
        a = forward_dynamics(arm, q, v, u, z, disturbances, data)
        return np.concatenate([v, a, friction_state_rate(arm, v, z, disturbances)])

    def jac(t, y):
        """Exact Jacobian from Pinocchio's ABA derivatives (feedback terms of u neglected)."""
        q, v, z, u = split(t, y)
        tau = joint_torque(arm, q, v, u, z, disturbances)
        da_dq, da_dv, minv = pin.computeABADerivatives(arm.model, data, q, v, tau)
        dtau_dq = -arm.stiffness * np.cos(q)
        if disturbances.cogging is not None:
            dtau_dq[arm.motor_v] += cogging_slope(disturbances.cogging, q[arm.motor_v])
        jq = da_dq + minv * dtau_dq
        jv = da_dv - minv * arm.damping
        j = np.zeros((2 * nv + n, 2 * nv + n))
        j[:nv, nv : 2 * nv] = np.eye(nv)
        j[nv : 2 * nv, :nv] = jq
        j[nv : 2 * nv, nv : 2 * nv] = jv
        if disturbances.friction is not None:
            j[nv : 2 * nv, 2 * nv :] = -minv @ arm.B
            gw, gz = friction_rate_jacobian(disturbances.friction, v[arm.motor_v], z)
            j[2 * nv + np.arange(n), nv + arm.motor_v] = gw
            j[2 * nv + np.arange(n), 2 * nv + np.arange(n)] = gz
        return j

    wall0 = time.perf_counter()
    sol = solve_ivp(
        rhs, (0.0, times[-1]), np.concatenate([q, v, z]), method="Radau", t_eval=times, rtol=rtol, atol=atol, jac=jac
    )
    if sol.status != 0:
        raise SimulationDiverged(float(sol.t[-1]), f"reference integrator failed: {sol.message}")
    y = sol.y.T
    qs, vs, zs = y[:, :nv], y[:, nv : 2 * nv], y[:, 2 * nv :]
    us = np.array([controller(t, qk, vk) for t, qk, vk in zip(times, qs, vs)], dtype=float).reshape(len(times), n)
    return Trajectory(
        times, qs, vs, zs, us, "ok", time.perf_counter() - wall0, int(sol.nfev), {"method": "radau", "rtol": rtol}
    )
