"""Time integration of the stiff plant (fifth stage of the data flow).

Fast path: a linearly implicit BDF method ("IMEX-BDF") built around one
Pinocchio ABA per step.  With y = (q, v, tau_f) and BDF written as
y1 = ybar + gamma f(y1) (BDF1: ybar = y_n, gamma = h; BDF2: ybar = (4 y_n - y_{n-1})/3,
gamma = 2h/3), f is linearized about the extrapolated state
yhat (y_n for BDF1, 2 y_n - y_{n-1} for BDF2) in its stiff terms only:

* springs  -kappa sin(q1) ~ -kappa [sin(qhat) + cos(qhat) (q1 - qhat)]   (eq. 9)
* dampers  -c v1                                                         (eq. 10, exact)
* friction tau_f1 from the linearized eq. 14 (implicit in tau_f and in the motor rate)

With q1 = qbar + gamma v1 and v1 = vbar + gamma a1, the step reduces to

    (M(qhat) + D) a1 = rhs - nle(qhat, vhat),
    D = gamma^2 kappa cos(qhat) + gamma c + B sigma B^T,

a diagonal D, which Pinocchio's ABA solves in O(n) through ``model.armature``.
Since y1 - yhat = O(h^k), the linearization error is O(h^{k+1}) per step and the
method keeps the BDF order k for any bounded Jacobian error (it is a W-method);
BDF2 is L-stable (A-stable, damping infinitely stiff modes), so the step is set
by the motion's accuracy, not by the 1e6 1/s modes of a 99-rod link.

Reference path: ``simulate_reference`` integrates the same plant with scipy's
Radau at tight tolerance (Jacobian by finite differences of the plain
``dynamics.forward_dynamics``); tests compare the two.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

from .dynamics import friction_state_rate, forward_dynamics
from .model import ArmModel
from .torques import Disturbances, cogging_torque, friction_limit

Controller = Callable[[float, np.ndarray, np.ndarray], np.ndarray]
"""u = controller(t, q, v): commanded motor torques (N,), N m."""

Progress = Callable[[float, float], None]
"""progress(t, duration), called every few output samples."""

DEFAULT_DT = 1.0e-3  # s, see benchmarks/simulate_paper_arm.py and docs/integrator.md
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


def simulate(
    arm: ArmModel,
    *,
    duration: float,
    controller: Controller | None = None,
    disturbances: Disturbances = Disturbances(),
    output_dt: float = 1e-3,
    dt: float = DEFAULT_DT,
    order: int = 2,
    q0=None,
    v0=None,
    z0=None,
    progress: Progress | None = None,
) -> Trajectory:
    """Integrate the plant with the linearly implicit BDF stepper.

    Parameters
    ----------
    arm : ArmModel
    duration : float
        Simulated time, s.
    controller : callable (t, q, v) -> u, optional
        Commanded motor torques (N,), N m; zero input if omitted.  Called once
        per step at t_{n+1} with the extrapolated state (explicit feedback).
    disturbances : Disturbances
        Friction (eq. 14) and cogging (eq. 15) acting on the motors.
    output_dt : float
        Sampling of the returned trajectory, s.  The step is shrunk so that it divides it.
    dt : float
        Largest integration step, s.
    order : {1, 2}
        BDF order (2 by default; 1 is for convergence studies).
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
    if order not in (1, 2):
        raise ValueError(f"order must be 1 or 2, got {order!r}")
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be positive and finite, got {dt!r}")
    times = _sample_times(duration, output_dt)
    sub = max(1, int(np.ceil(output_dt / dt - 1e-9)))
    h = output_dt / sub
    q, v, z = _initial_state(arm, q0, v0, z0)
    n = arm.n_motors
    controller = zero_input(n) if controller is None else controller
    model = pin.Model(arm.model)  # private copy: its armature is the stepper's scratch
    data = arm.data
    motor = arm.motor_v
    kappa = arm.stiffness
    c = arm.damping
    B = arm.B
    fric = disturbances.friction
    cog = disturbances.cogging
    sampler = _Sampler(times, arm.nv, n, progress, duration)
    u = np.asarray(controller(0.0, q, v), dtype=float)
    sampler.record(q, v, z, u)
    q_prev = v_prev = z_prev = None
    steps = 0
    wall0 = time.perf_counter()
    status = "ok"
    try:
        for k in range(1, len(times)):
            for j in range(sub):
                t1 = times[k - 1] + (j + 1) * h
                if order == 1 or q_prev is None:
                    g = h
                    qh, vh, zh = q, v, z
                    qb, vb, zb = q, v, z
                else:
                    g = 2.0 * h / 3.0
                    qh, vh, zh = 2.0 * q - q_prev, 2.0 * v - v_prev, 2.0 * z - z_prev
                    qb = (4.0 * q - q_prev) / 3.0
                    vb = (4.0 * v - v_prev) / 3.0
                    zb = (4.0 * z - z_prev) / 3.0
                u = np.asarray(controller(t1, qh, vh), dtype=float)
                kc = kappa * np.cos(qh)
                # rhs: linearized spring about qhat at q1 = qbar + g vbar + g^2 a1, damper at v1
                rhs = -kappa * np.sin(qh) - kc * (qb + g * vb - qh) - c * vb
                diag = g * g * np.maximum(kc, 0.0) + g * c
                um = u.copy()
                if cog is not None:
                    um += cogging_torque(cog, qh[motor])
                if fric is not None:
                    wh, wb = vh[motor], vb[motor]
                    lim = friction_limit(fric, wh)
                    kf = fric.stiffness
                    rate = kf * (wh - np.abs(wh) * zh / lim)
                    gz = -kf * np.abs(wh) / lim
                    dlim = -2.0 * (fric.static_torque - fric.coulomb_torque) * wh / fric.stribeck_velocity**2 * np.exp(-((wh / fric.stribeck_velocity) ** 2))
                    gw = np.maximum(kf * (1.0 - zh * np.sign(wh) / lim + np.abs(wh) * zh * dlim / lim**2), 0.0)
                    den = 1.0 - g * gz
                    z0_ = (zb + g * (rate - gz * zh + gw * (wb - wh))) / den
                    sigma = g * g * gw / den
                    um -= z0_
                    diag[motor] += sigma
                rhs += B @ um
                model.armature = diag
                a = pin.aba(model, data, qh, vh, rhs)
                v_new = vb + g * a
                q_new = qb + g * v_new
                if fric is not None:
                    z_new = z0_ + sigma * a[motor]
                else:
                    z_new = z
                q_prev, v_prev, z_prev = q, v, z
                q, v, z = q_new, v_new, z_new
                steps += 1
            sampler.record(q, v, z, u)
    except KeyboardInterrupt:
        status = "interrupted"
    wall = time.perf_counter() - wall0
    return sampler.result(status, wall, steps, {"method": f"imex-bdf{order}", "dt": h})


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

    def rhs(t, y):
        q, v, z = y[:nv], y[nv : 2 * nv], y[2 * nv :]
        u = np.asarray(controller(t, q, v), dtype=float)
        a = forward_dynamics(arm, q, v, u, z, disturbances, data)
        return np.concatenate([v, a, friction_state_rate(arm, v, z, disturbances)])

    wall0 = time.perf_counter()
    sol = solve_ivp(
        rhs, (0.0, times[-1]), np.concatenate([q, v, z]), method="Radau", t_eval=times, rtol=rtol, atol=atol
    )
    if sol.status != 0:
        raise SimulationDiverged(float(sol.t[-1]), f"reference integrator failed: {sol.message}")
    y = sol.y.T
    qs, vs, zs = y[:, :nv], y[:, nv : 2 * nv], y[:, 2 * nv :]
    us = np.array([controller(t, qk, vk) for t, qk, vk in zip(times, qs, vs)], dtype=float).reshape(len(times), n)
    return Trajectory(
        times, qs, vs, zs, us, "ok", time.perf_counter() - wall0, int(sol.nfev), {"method": "radau", "rtol": rtol}
    )
