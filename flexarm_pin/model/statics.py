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

``configuration_record`` is the description of an operating point that the
modes and linear-model outputs carry (motor angles, q, whether it came from the
equilibrium search, its torque imbalance, the held motors).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import scipy.linalg

from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.dynamics import gravity_energy
from flexarm_pin.model.modes import moving_dofs

_ARMIJO = 1e-4  # sufficient-decrease constant of the line search
_BACKTRACKS = 40  # halvings of the Newton step before giving up
_MAX_STEP = 0.5  # rad, largest joint-angle change of one Newton step (free motors can spin)


def tip_load_torque(arm: ArmModel, q: np.ndarray, *, force, moment: float = 0.0, data: pin.Data | None = None):
    """Generalized force of a dead tip load and its derivative (planar serial chain).

    With p_j the origin of joint j (all turning about z) and p the tip,

        tau_j = ((p - p_j) x F)_z + M,       i.e. J^T (F, M),
        dtau_j / dq_k = -(p - p_max(j, k)) . F,

    since d(p - p_j)/dq_k = e_z x (p - p_max(j, k)) and (e_z x d) x F = -(d . F) e_z.
    The derivative is symmetric, as it must be for a conservative load.

    Parameters
    ----------
    arm : ArmModel
    q : ndarray, (nv,)
        Relative joint angles, rad.
    force : array_like, (2,)
        Tip force (F_x, F_y) in the world frame, N.
    moment : float
        Tip couple about z, N m.
    data : pinocchio.Data, optional
        Scratch space (``ArmModel.create_data``), a new one if omitted.

    Returns
    -------
    tau : ndarray, (nv,)
        J(q)^T w, N m.
    G : ndarray, (nv, nv)
        d tau / d q, N m/rad.
    """
    if not arm.end_frames:
        raise ValueError("the arm has no link{i}_end frames: no tip to load")
    points = arm.nodes(q, data)[:, :2]
    force = np.asarray(force, dtype=float)
    lever = points[-1] - points[:-1]
    tau = lever[:, 0] * force[1] - lever[:, 1] * force[0] + moment
    along = lever @ force
    index = np.arange(arm.nv)
    G = -along[np.maximum.outer(index, index)]
    return tau, G


def potential_energy(
    arm: ArmModel,
    q: np.ndarray,
    *,
    force,
    moment: float = 0.0,
    motor_torque=None,
    gravity: float = 1.0,
    data: pin.Data | None = None,
) -> float:
    """Pi(q) of the module docstring, J: springs (eq. 9) minus the work of the loads from q = 0.

    Parameters
    ----------
    arm : ArmModel
    q : ndarray, (nv,)
        Relative joint angles, rad.
    force : array_like, (2,)
        Dead tip force, N.
    moment : float
        Tip couple, N m.
    motor_torque : array_like, (N,), optional
        Constant motor torques, N m (none by default).
    gravity : float
        Factor on the model's gravity (1: as it is).
    data : pinocchio.Data, optional
        Scratch space (``ArmModel.create_data``), a new one if omitted.
    """
    data = arm.create_data() if data is None else data
    tip = arm.ends(q, data)[-1] - arm.ends(arm.neutral(), data)[-1]
    work = np.asarray(force, dtype=float) @ tip + moment * float(np.sum(q))
    if motor_torque is not None:
        work += float(np.asarray(motor_torque, dtype=float) @ q[arm.motor_v])
    if arm.has_gravity:
        work -= gravity * (gravity_energy(arm, q, data) - gravity_energy(arm, arm.neutral(), data))
    return float(np.sum(arm.stiffness * (1.0 - np.cos(q)))) - work


def torque_imbalance(arm: ArmModel, q: np.ndarray, *, held_motors=(), data: pin.Data | None = None) -> float:
    """Largest torque imbalance kappa sin q + g(q) at rest on the joints not held, N m (no tip load, no motor torque).

    Parameters
    ----------
    arm : ArmModel
    q : ndarray, (nv,)
        Relative joint angles, rad.
    held_motors : sequence of int
        Motors (numbered from 1) whose torque holds them: their joints are left out.
    data : pinocchio.Data, optional
        Scratch space (``ArmModel.create_data``), a new one if omitted.
    """
    data = arm.create_data() if data is None else data
    q = np.asarray(q, dtype=float)
    r = arm.stiffness * np.sin(q)
    if arm.has_gravity:
        r = r + pin.computeGeneralizedGravity(arm.model, data, q)
    free = np.setdiff1d(np.arange(arm.nv), [arm.motor_v[i - 1] for i in held_motors])
    return float(np.max(np.abs(r[free]), initial=0.0))


def configuration_record(
    arm: ArmModel, q: np.ndarray, *, equilibrium: bool, held_motors=(), residual: float | None = None
) -> dict:
    """The operating point an output is about, as JSON-ready values.

    Parameters
    ----------
    arm : ArmModel
    q : ndarray, (nv,)
        The configuration, rad.
    equilibrium : bool
        Whether q came from the equilibrium search (``static_equilibrium``).
    held_motors : sequence of int
        Motors (numbered from 1) held at their angles (locked, or by constant torques).
    residual : float, optional
        Largest torque imbalance on the joints not held, N m; ``torque_imbalance`` by default.

    Returns
    -------
    dict
        ``motor_angles`` (rad, (N,)), ``q`` (rad, (nv,)), ``equilibrium``,
        ``equilibrium_residual`` (N m) and ``held_motors`` (motor numbers from 1).
    """
    q = np.asarray(q, dtype=float)
    held = sorted(int(i) for i in held_motors)
    if residual is None:
        residual = torque_imbalance(arm, q, held_motors=held)
    return {
        "motor_angles": q[arm.motor_v].tolist(),
        "q": q.tolist(),
        "equilibrium": bool(equilibrium),
        "equilibrium_residual": float(residual),
        "held_motors": held,
    }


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
    force = np.asarray(force, dtype=float)
    if force.shape != (2,) or not np.all(np.isfinite(force)):
        raise ValueError(f"force must be a finite (F_x, F_y), got {force!r}")
    if not np.isfinite(moment):
        raise ValueError(f"moment must be finite, got {moment!r}")
    if motor_torque is not None and isinstance(motors, str) and motors == "locked":
        raise ValueError("motor_torque needs motors='free' (locked motors return the torques that hold them)")
    u = np.zeros(arm.n_motors) if motor_torque is None else np.asarray(motor_torque, dtype=float)
    if u.shape != (arm.n_motors,) or not np.all(np.isfinite(u)):
        raise ValueError(f"motor_torque must be finite with shape ({arm.n_motors},), got {u.shape}")
    q = arm.neutral() if q0 is None else np.array(q0, dtype=float)
    if q.shape != (arm.nv,) or not np.all(np.isfinite(q)):
        raise ValueError(f"q0 must be finite with shape ({arm.nv},)")
    if isinstance(load_steps, bool) or not isinstance(load_steps, (int, np.integer)) or load_steps < 1:
        raise ValueError(f"load_steps must be a positive integer, got {load_steps!r}")
    if len(dofs) == 0:
        raise ValueError("nothing moves: every joint of the arm is a locked motor")
    kappa = arm.stiffness
    actuation = arm.B @ u
    floor = np.finfo(float).eps * max(1.0, float(np.max(kappa)))
    gravity_scale = arm.gravity_torque_scale  # gravity's torques vanish at a hanging equilibrium
    data = arm.create_data()

    def loads(q):
        """All load torques on every joint, (nv,), and their derivative -d/dq, (nv, nv)."""
        tau, G = tip_load_torque(arm, q, force=force, moment=moment, data=data)
        tau = tau + actuation
        if arm.has_gravity:
            tau = tau - pin.computeGeneralizedGravity(arm.model, data, q)
            G = G - pin.computeGeneralizedGravityDerivatives(arm.model, data, q)
        return tau, G

    def balance(q, lam):
        """Residual r, tangent H = -dr/dq and unit load torque g = dr/dlambda on the moving joints."""
        tau, G = loads(q)
        g = tau[dofs]
        r = -kappa[dofs] * np.sin(q[dofs]) + lam * g
        H = np.diag(kappa[dofs] * np.cos(q[dofs])) - lam * G[np.ix_(dofs, dofs)]
        return r, H, g

    def potential(q, lam):
        return potential_energy(arm, q, force=lam * force, moment=lam * moment, motor_torque=lam * u, gravity=lam, data=data)

    def newton(q, lam):
        """Newton iterations at load factor lam: (q, iterations), or None if they fail."""
        for it in range(max_iterations + 1):
            r, H, g = balance(q, lam)
            if np.max(np.abs(r)) <= tol * max(lam * max(float(np.max(np.abs(g))), gravity_scale), floor):
                return q, it
            if it == max_iterations:
                return None
            d = _newton_direction(H, r)
            pi0, slope, size = potential(q, lam), -float(r @ d), float(np.max(np.abs(r)))
            alpha = _limited(d)
            for _ in range(_BACKTRACKS):
                trial = q.copy()
                trial[dofs] += alpha * d
                # Sufficient decrease of Pi; near the solution, where rounding hides
                # the decrease of Pi, a decrease of the residual.
                if potential(trial, lam) <= pi0 + _ARMIJO * alpha * slope:
                    break
                if np.max(np.abs(balance(trial, lam)[0])) <= (1.0 - _ARMIJO * alpha) * size:
                    break
                alpha *= 0.5
            else:
                return None
            q = trial
        return None

    lam, step, iterations, accepted = 0.0, 1.0 / load_steps, 0, 0
    while lam < 1.0:
        target = 1.0 if lam + step > 1.0 - 1e-12 else lam + step
        # Euler predictor along the branch, H dq/dlambda = g, where the branch is stable.
        _, H, g = balance(q, lam)
        guess = q.copy()
        tangent = _tangent(H, g)
        if tangent is not None:
            predicted = (target - lam) * tangent
            guess[dofs] += _limited(predicted) * predicted
        solved = newton(guess, target)
        if solved is None:
            step *= 0.5
            if step < 1e-6:
                raise ValueError(f"no static equilibrium found beyond load factor {lam:.6g}")
            continue
        q, it = solved
        iterations += it
        accepted += 1
        lam = target
        step = min(2.0 * step, 1.0 / load_steps)
    tau, _ = loads(q)
    r = -kappa * np.sin(q) + tau
    locked = ~np.isin(arm.motor_v, dofs)
    held = np.where(locked, u - r[arm.motor_v], u)
    return Equilibrium(
        q=q,
        motor_torque=np.array(held, dtype=float),
        ends=arm.ends(q, data),
        tip_rotation=float(np.sum(q)),
        residual=float(np.max(np.abs(r[dofs]))),
        iterations=iterations,
        load_steps=accepted,
    )


_CONTROLLER_STEP = 1e-6  # rad, central-difference step of the controller's du/dq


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
    q = np.array(q0, dtype=float)
    if q.shape != (arm.nv,) or not np.all(np.isfinite(q)):
        raise ValueError(f"q0 must be finite with shape ({arm.nv},)")
    start = q[arm.motor_v].tolist()
    failed = f"no static equilibrium of the closed loop found from motor angles {np.round(start, 6).tolist()} rad"
    try:
        q = static_equilibrium(arm, motors="locked", q0=q).q.copy()
    except ValueError as e:
        raise ValueError(f"{failed} ({e})") from e
    dofs = np.setdiff1d(np.arange(arm.nv), arm.motor_v[held]) if held else np.arange(arm.nv)
    mask = np.ones(arm.n_motors)
    mask[held] = 0.0
    kappa = arm.stiffness
    data = arm.create_data()
    rest = np.zeros(arm.nv)

    def control(q):
        u = np.asarray(controller(t, q, rest), dtype=float)
        if u.shape != (arm.n_motors,) or not np.all(np.isfinite(u)):
            raise ValueError(f"the controller must return {arm.n_motors} finite torques at rest, got {u.tolist()}")
        return u * mask

    def residual(q):
        r = -kappa * np.sin(q) + arm.B @ control(q)
        if arm.has_gravity:
            r = r - pin.computeGeneralizedGravity(arm.model, data, q)
        return r

    def jacobian(q):
        J = -np.diag(kappa * np.cos(q))
        if arm.has_gravity:
            J = J - pin.computeGeneralizedGravityDerivatives(arm.model, data, q)
        for k in dofs:
            e = np.zeros(arm.nv)
            e[k] = _CONTROLLER_STEP
            J[:, k] += arm.B @ ((control(q + e) - control(q - e)) / (2.0 * _CONTROLLER_STEP))
        return J[np.ix_(dofs, dofs)]

    scale = max(arm.gravity_torque_scale, float(np.max(np.abs(control(q)), initial=0.0)), np.finfo(float).eps)
    for it in range(max_iterations + 1):
        r = residual(q)
        size = float(np.max(np.abs(r[dofs])))
        norm = float(np.linalg.norm(r[dofs]))
        if size <= tol * scale:
            u = control(q)
            return Equilibrium(
                q=q,
                motor_torque=u,
                ends=arm.ends(q, data),
                tip_rotation=float(np.sum(q)),
                residual=size,
                iterations=it,
                load_steps=0,
            )
        if it == max_iterations:
            break
        d = -np.linalg.lstsq(jacobian(q), r[dofs], rcond=None)[0]
        alpha = _limited(d)
        for _ in range(_BACKTRACKS):
            trial = q.copy()
            trial[dofs] += alpha * d
            if float(np.linalg.norm(residual(trial)[dofs])) <= (1.0 - _ARMIJO * alpha) * norm:
                break
            alpha *= 0.5
        else:
            break
        q = trial
    raise ValueError(failed)
