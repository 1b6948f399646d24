"""Static equilibrium of the arm under motor torques and tip loads, large deflections.

parameters -> URDF -> Pinocchio model -> (this module) equilibria

At rest the equations of motion (eq. 11) reduce to the torque balance

    r(q) = -kappa sin(q) + J(q)^T w + B u - g(q) = 0,               (eqs. 9, 13)

g(q) the generalized gravity of the plane of motion (Pinocchio's
``computeGeneralizedGravity``; zero for a horizontal arm),
w = (F, M) a dead tip load (a force F of fixed direction in the plane and a
couple M, both in the world frame) acting at the tip frame ``link{N}_end``, u the
motor torques.  Dead loads are conservative, so r = -grad Pi of the potential

    Pi(q) = sum kappa (1 - cos q) - F . p_tip(q) - M theta_tip(q) - u . theta(q) + V(q),

theta_tip = sum q (the rotation of the last rod) and theta the motor angles.  The
equilibrium is found by Newton's method on r with the exact tangent
H = -dr/dq = diag(kappa cos q) - G(q) + dg/dq (``tip_load_torque``, Pinocchio's
``computeGeneralizedGravityDerivatives``), V the potential of gravity, safeguarded for
minimization (H shifted until its Cholesky factor exists, steps of at most
0.5 rad, backtracking on Pi), and continuation in the load factor lambda in
(0, 1] (the load lambda (F, M, u, gravity)), which keeps the solution on the branch
that starts straight.

Motors are either ``"locked"`` (held at their initial angles; the torques that
hold them are returned) or ``"free"`` (given torques u; equilibrium then needs
the loads to balance them), all alike or one choice per motor.  The initial
configuration ``q0`` chooses the branch: with the motors at -pi/2 under
g = (0, -g) a link is found hanging down, from 0 the sagged cantilever.

``closed_loop_equilibrium`` finds the rest state under a feedback controller
u(t, q, 0) instead of constant torques (Newton on q with the controller inside).

The tip load's torque and derivative, Pi, the torque imbalance and
``configuration_record`` (the description of an operating point that the modes and
linear-model outputs carry: motor angles, q, whether it came from the equilibrium
search, its torque imbalance, the held motors) are defined in ``static_loads`` and
importable from here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import scipy.linalg

from flexarm_pin.errors import ConfigError, ModelError
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.modes import moving_dofs
from flexarm_pin.model.static_loads import configuration_record, potential_energy, tip_load_torque, torque_imbalance

__all__ = [  # the loads are defined in static_loads and read from here as before
    "Equilibrium",
    "closed_loop_equilibrium",
    "configuration_record",
    "potential_energy",
    "static_equilibrium",
    "tip_load_torque",
    "torque_imbalance",
]

_ARMIJO = 1e-4  # sufficient-decrease constant of the line search
_BACKTRACKS = 40  # halvings of the Newton step before giving up
_MAX_STEP = 0.5  # rad, largest joint-angle change of one Newton step (free motors can spin)
_FULL_LOAD = 1.0 - 1e-12  # a continuation step reaching past this load factor goes to 1 exactly
_MIN_LOAD_STEP = 1e-6  # smallest continuation step in the load factor before giving up
_CONTROLLER_STEP = 1e-6  # rad, central-difference step of the controller's du/dq


@dataclass(frozen=True, eq=False)
class Equilibrium:
    """A static equilibrium of the arm.

    Attributes
    ----------
    q : ndarray, (nv,)
        Relative joint angles, rad.
    motor_torque : ndarray, (N,)
        Motor torques, N m: the given ones (motors free) or those that hold the
        locked motors.
    ends : ndarray, (N, 2)
        (x, y) of every link end, m; the last row is the tip.
    tip_rotation : float
        Angle of the last rod from +x, rad (sum of q).
    residual : float
        Largest torque imbalance on the moving joints, N m.
    iterations : int
        Newton iterations in all.
    load_steps : int
        Accepted continuation steps.
    """

    q: np.ndarray
    motor_torque: np.ndarray
    ends: np.ndarray
    tip_rotation: float
    residual: float
    iterations: int
    load_steps: int

    def __post_init__(self) -> None:
        for array in (self.q, self.motor_torque, self.ends):
            array.setflags(write=False)

    @property
    def tip(self) -> np.ndarray:
        """(x, y) of the tip, m, (2,)."""
        return self.ends[-1]


def _newton_direction(H: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Solve H d = r, shifting H by mu I until it is positive definite (a descent direction for Pi)."""
    mu = 0.0
    scale = max(float(np.max(np.abs(np.diag(H)))), np.finfo(float).tiny)
    while True:
        try:
            return scipy.linalg.cho_solve(scipy.linalg.cho_factor(H + mu * np.eye(len(r))), r)
        except scipy.linalg.LinAlgError:
            mu = max(10.0 * mu, 1e-10 * scale)


def _limited(d: np.ndarray) -> float:
    """Largest factor <= 1 that keeps every joint-angle change of d within _MAX_STEP."""
    return min(1.0, _MAX_STEP / max(float(np.max(np.abs(d))), np.finfo(float).tiny))


def _tangent(H: np.ndarray, g: np.ndarray) -> np.ndarray | None:
    """dq/dlambda = H^-1 g along a stable branch, None where H is not positive definite."""
    try:
        return scipy.linalg.cho_solve(scipy.linalg.cho_factor(H), g)
    except scipy.linalg.LinAlgError:
        return None


class _Loading:
    """The loads of one equilibrium search at full load factor, seen from the moving joints ``dofs``."""

    def __init__(self, arm: ArmModel, dofs: np.ndarray, *, force: np.ndarray, moment: float, u: np.ndarray) -> None:
        self.arm, self.dofs, self.force, self.moment, self.u = arm, dofs, force, moment, u
        self.kappa = arm.stiffness
        self.actuation = arm.B @ u
        self.floor = np.finfo(float).eps * max(1.0, float(np.max(self.kappa)))
        self.gravity_scale = arm.gravity_torque_scale  # gravity's torques vanish at a hanging equilibrium
        self.data = arm.create_data()

    def loads(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """All load torques on every joint, (nv,), and their derivative -d/dq, (nv, nv)."""
        arm, data = self.arm, self.data
        tau, G = tip_load_torque(arm, q, force=self.force, moment=self.moment, data=data)
        tau = tau + self.actuation
        if arm.has_gravity:
            tau = tau - pin.computeGeneralizedGravity(arm.model, data, q)
            G = G - pin.computeGeneralizedGravityDerivatives(arm.model, data, q)
        return tau, G

    def balance(self, q: np.ndarray, lam: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Residual r, tangent H = -dr/dq and unit load torque g = dr/dlambda on the moving joints."""
        dofs, kappa = self.dofs, self.kappa
        tau, G = self.loads(q)
        g = tau[dofs]
        r = -kappa[dofs] * np.sin(q[dofs]) + lam * g
        H = np.diag(kappa[dofs] * np.cos(q[dofs])) - lam * G[np.ix_(dofs, dofs)]
        return r, H, g

    def potential(self, q: np.ndarray, lam: float) -> float:
        return potential_energy(
            self.arm, q, force=lam * self.force, moment=lam * self.moment, motor_torque=lam * self.u, gravity=lam, data=self.data
        )

    def tolerance(self, lam: float, g: np.ndarray, tol: float) -> float:
        """Largest torque imbalance accepted at load factor lam: ``tol`` times the largest load torque."""
        return tol * max(lam * max(float(np.max(np.abs(g))), self.gravity_scale), self.floor)


def _check_loads(arm: ArmModel, *, force, moment: float, motor_torque, motors) -> tuple[np.ndarray, np.ndarray]:
    """(force, u) of ``static_equilibrium`` as finite arrays, or ConfigError naming the argument."""
    force = np.asarray(force, dtype=float)
    if force.shape != (2,) or not np.all(np.isfinite(force)):
        raise ConfigError(f"force must be a finite (F_x, F_y), got {force!r}")
    if not np.isfinite(moment):
        raise ConfigError(f"moment must be finite, got {moment!r}")
    if motor_torque is not None and isinstance(motors, str) and motors == "locked":
        raise ConfigError("motor_torque needs motors='free' (locked motors return the torques that hold them)")
    u = np.zeros(arm.n_motors) if motor_torque is None else np.asarray(motor_torque, dtype=float)
    if u.shape != (arm.n_motors,) or not np.all(np.isfinite(u)):
        raise ConfigError(f"motor_torque must be finite with shape ({arm.n_motors},), got {u.shape}")
    return force, u


def _check_start(arm: ArmModel, q0) -> np.ndarray:
    """q0 as a finite (nv,) array, or ConfigError."""
    q = np.array(q0, dtype=float)
    if q.shape != (arm.nv,) or not np.all(np.isfinite(q)):
        raise ConfigError(f"q0 must be finite with shape ({arm.nv},)")
    return q


def _line_search(loading: _Loading, q: np.ndarray, lam: float, d: np.ndarray, r: np.ndarray) -> np.ndarray | None:
    """q + alpha d with alpha backtracked from the step limit until Pi (or the residual) decreases; None if never."""
    pi0, slope, size = loading.potential(q, lam), -float(r @ d), float(np.max(np.abs(r)))
    alpha = _limited(d)
    for _ in range(_BACKTRACKS):
        trial = q.copy()
        trial[loading.dofs] += alpha * d
        # Sufficient decrease of Pi; near the solution, where rounding hides
        # the decrease of Pi, a decrease of the residual.
        if loading.potential(trial, lam) <= pi0 + _ARMIJO * alpha * slope:
            return trial
        if np.max(np.abs(loading.balance(trial, lam)[0])) <= (1.0 - _ARMIJO * alpha) * size:
            return trial
        alpha *= 0.5
    return None


def _newton(loading: _Loading, q: np.ndarray, lam: float, *, tol: float, max_iterations: int) -> tuple[np.ndarray, int] | None:
    """Newton iterations at load factor lam: (q, iterations), or None if they fail."""
    for it in range(max_iterations + 1):
        r, H, g = loading.balance(q, lam)
        if np.max(np.abs(r)) <= loading.tolerance(lam, g, tol):
            return q, it
        if it == max_iterations:
            return None
        trial = _line_search(loading, q, lam, _newton_direction(H, r), r)
        if trial is None:
            return None
        q = trial
    return None


def _predict(loading: _Loading, q: np.ndarray, lam: float, target: float) -> np.ndarray:
    """Euler predictor along the branch, H dq/dlambda = g, where the branch is stable (q itself elsewhere)."""
    _, H, g = loading.balance(q, lam)
    guess = q.copy()
    tangent = _tangent(H, g)
    if tangent is not None:
        predicted = (target - lam) * tangent
        guess[loading.dofs] += _limited(predicted) * predicted
    return guess


def _continuation(
    loading: _Loading, q: np.ndarray, *, load_steps: int, tol: float, max_iterations: int
) -> tuple[np.ndarray, int, int]:
    """The load factor raised from 0 to 1 in adaptive steps, each solved by Newton: (q, iterations, accepted steps)."""
    lam, step, iterations, accepted = 0.0, 1.0 / load_steps, 0, 0
    while lam < 1.0:
        target = 1.0 if lam + step > _FULL_LOAD else lam + step
        solved = _newton(loading, _predict(loading, q, lam, target), target, tol=tol, max_iterations=max_iterations)
        if solved is None:
            step *= 0.5
            if step < _MIN_LOAD_STEP:
                raise ModelError(f"no static equilibrium found beyond load factor {lam:.6g}")
            continue
        q, it = solved
        iterations += it
        accepted += 1
        lam = target
        step = min(2.0 * step, 1.0 / load_steps)
    return q, iterations, accepted


def static_equilibrium(
    arm: ArmModel,
    *,
    force=(0.0, 0.0),
    moment: float = 0.0,
    motor_torque=None,
    motors: str | tuple[str, ...] = "locked",
    q0=None,
    load_steps: int = 10,
    tol: float = 1e-10,
    max_iterations: int = 40,
) -> Equilibrium:
    """Equilibrium under a dead tip load and motor torques (large deflections).

    Parameters
    ----------
    arm : ArmModel
    force : array_like, (2,)
        Tip force (F_x, F_y) in the world frame, N; it keeps its direction.
    moment : float
        Tip couple about z, N m.
    motor_torque : array_like, (N,), optional
        Motor torques u, N m, on the free motors (zero by default).
    motors : {"locked", "free"} or sequence of them, one per motor
        Locked: motor joints held at their angles in ``q0``.  Free: they move
        under ``motor_torque``.
    q0 : array_like, (nv,), optional
        Initial configuration (straight along +x by default), rad: the start of
        the continuation, unloaded; it need not be an equilibrium.  Locked motors
        stay at its motor angles, free ones start there; it chooses the branch
        (``linearize.motor_configuration(arm, [-pi / 2])`` finds a link hanging
        down under g = (0, -g)).
    load_steps : int
        Continuation steps in the load factor at the start; halved where
        Newton fails, regrown after successes.
    tol : float
        Convergence: largest torque imbalance at most ``tol`` times the
        largest load torque, on the moving joints.
    max_iterations : int
        Newton iterations per continuation step.

    Returns
    -------
    Equilibrium

    Raises
    ------
    ValueError
        On bad arguments, or when no equilibrium is found (e.g. free motors whose
        torques the tip load cannot balance): the message says at which load factor.
    """
    dofs = moving_dofs(arm, motors=motors)
    force, u = _check_loads(arm, force=force, moment=moment, motor_torque=motor_torque, motors=motors)
    q = _check_start(arm, arm.neutral() if q0 is None else q0)
    if isinstance(load_steps, bool) or not isinstance(load_steps, (int, np.integer)) or load_steps < 1:
        raise ConfigError(f"load_steps must be a positive integer, got {load_steps!r}")
    if len(dofs) == 0:
        raise ModelError("nothing moves: every joint of the arm is a locked motor")
    loading = _Loading(arm, dofs, force=force, moment=moment, u=u)
    q, iterations, accepted = _continuation(loading, q, load_steps=load_steps, tol=tol, max_iterations=max_iterations)
    tau, _ = loading.loads(q)
    r = -loading.kappa * np.sin(q) + tau
    locked = ~np.isin(arm.motor_v, dofs)
    held = np.where(locked, u - r[arm.motor_v], u)
    return Equilibrium(
        q=q,
        motor_torque=np.array(held, dtype=float),
        ends=arm.ends(q, loading.data),
        tip_rotation=float(np.sum(q)),
        residual=float(np.max(np.abs(r[dofs]))),
        iterations=iterations,
        load_steps=accepted,
    )


class _ClosedLoop:
    """The rest balance -kappa sin q - g(q) + B u(t, q, 0) of ``closed_loop_equilibrium`` on the joints ``dofs``."""

    def __init__(self, arm: ArmModel, controller, *, held: list[int], t: float) -> None:
        self.arm, self.controller, self.t = arm, controller, t
        self.dofs = np.setdiff1d(np.arange(arm.nv), arm.motor_v[held]) if held else np.arange(arm.nv)
        self.mask = np.ones(arm.n_motors)
        self.mask[held] = 0.0
        self.data = arm.create_data()
        self.rest = np.zeros(arm.nv)

    def control(self, q: np.ndarray) -> np.ndarray:
        """The controller's torques at rest at q, zero on held motors."""
        n = self.arm.n_motors
        u = np.asarray(self.controller(self.t, q, self.rest), dtype=float)
        if u.shape != (n,) or not np.all(np.isfinite(u)):
            raise ConfigError(f"the controller must return {n} finite torques at rest, got {u.tolist()}")
        return u * self.mask

    def residual(self, q: np.ndarray) -> np.ndarray:
        arm = self.arm
        r = -arm.stiffness * np.sin(q) + arm.B @ self.control(q)
        if arm.has_gravity:
            r = r - pin.computeGeneralizedGravity(arm.model, self.data, q)
        return r

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """d residual / dq on the moving joints: springs and gravity exact, the controller by central differences."""
        arm = self.arm
        J = -np.diag(arm.stiffness * np.cos(q))
        if arm.has_gravity:
            J = J - pin.computeGeneralizedGravityDerivatives(arm.model, self.data, q)
        for k in self.dofs:
            e = np.zeros(arm.nv)
            e[k] = _CONTROLLER_STEP
            J[:, k] += arm.B @ ((self.control(q + e) - self.control(q - e)) / (2.0 * _CONTROLLER_STEP))
        return J[np.ix_(self.dofs, self.dofs)]

    def line_search(self, q: np.ndarray, d: np.ndarray, norm: float) -> np.ndarray | None:
        """q + alpha d, alpha backtracked from the step limit until the residual's norm decreases; None if never."""
        alpha = _limited(d)
        for _ in range(_BACKTRACKS):
            trial = q.copy()
            trial[self.dofs] += alpha * d
            if float(np.linalg.norm(self.residual(trial)[self.dofs])) <= (1.0 - _ARMIJO * alpha) * norm:
                return trial
            alpha *= 0.5
        return None


def closed_loop_equilibrium(
    arm: ArmModel,
    controller,
    *,
    q0,
    held_motors=(),
    t: float = 0.0,
    tol: float = 1e-10,
    max_iterations: int = 60,
) -> Equilibrium:
    """Equilibrium at rest of the arm under a feedback controller (motors free), large deflections.

    Solves  -kappa sin q - g(q) + B u(t, q, 0) = 0  on the joints not held, by Newton's
    method with the exact tangent of springs and gravity and the controller's du/dq by
    central differences, steps of at most 0.5 rad, backtracking on the largest imbalance.
    It starts from the links' equilibrium with every motor held at its angle in ``q0``
    (``static_equilibrium``), which chooses the branch.

    Parameters
    ----------
    arm : ArmModel
    controller : callable (t, q, v) -> u, (N,)
        Evaluated at rest (v = 0) at time ``t``; the entries of held motors are ignored.
    q0 : array_like, (nv,)
        Start, rad: its motor angles (e.g. the controller's reference) and links.
    held_motors : sequence of int
        Motors (numbered from 0) held at their angles in ``q0`` (prescribed).
    t : float
        Time the controller is evaluated at, s.
    tol : float
        Convergence: largest torque imbalance at most ``tol`` times the torque scale
        (gravity's, or the largest controller torque).
    max_iterations : int
        Newton iterations.

    Returns
    -------
    Equilibrium
        ``motor_torque`` the controller's torques there (zero on held motors).

    Raises
    ------
    ValueError
        When no equilibrium is found from ``q0``; the message gives the motor angles it started from.
    """
    held = sorted(int(m) for m in held_motors)
    q = _check_start(arm, q0)
    start = q[arm.motor_v].tolist()
    failed = f"no static equilibrium of the closed loop found from motor angles {np.round(start, 6).tolist()} rad"
    try:
        q = static_equilibrium(arm, motors="locked", q0=q).q.copy()
    except ValueError as e:
        raise ModelError(f"{failed} ({e})") from e
    loop = _ClosedLoop(arm, controller, held=held, t=t)
    dofs = loop.dofs
    scale = max(arm.gravity_torque_scale, float(np.max(np.abs(loop.control(q)), initial=0.0)), np.finfo(float).eps)
    for it in range(max_iterations + 1):
        r = loop.residual(q)
        size = float(np.max(np.abs(r[dofs])))
        if size <= tol * scale:
            return Equilibrium(
                q=q,
                motor_torque=loop.control(q),
                ends=arm.ends(q, loop.data),
                tip_rotation=float(np.sum(q)),
                residual=size,
                iterations=it,
                load_steps=0,
            )
        if it == max_iterations:
            break
        d = -np.linalg.lstsq(loop.jacobian(q), r[dofs], rcond=None)[0]
        trial = loop.line_search(q, d, float(np.linalg.norm(r[dofs])))
        if trial is None:
            break
        q = trial
    raise ModelError(failed)
