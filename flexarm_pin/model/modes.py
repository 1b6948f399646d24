"""Natural modes of the arm linearized about a static equilibrium (by default the straight arm).

parameters -> URDF -> Pinocchio model -> (this module) small vibrations

About an equilibrium q0 at rest the equations of motion (eq. 11 with eqs. 6-9) linearize to

    M(q0) dv/dt + K dq = 0,      K = diag(kappa cos q0) + dg/dq(q0)   (eq. 9 linearized),

M the joint-space mass matrix (Pinocchio's CRBA), kappa the spring constants read
from the URDF and g the generalized gravity (zero for a horizontal arm, where
q0 = 0 is the straight arm).  Under gravity the straight arm is in general not an
equilibrium: linearizing there is an error; find q0 with
``statics.static_equilibrium`` first.  The natural modes solve the generalized symmetric
eigenproblem K phi = omega^2 M phi (``scipy.linalg.eigh``):

* motors ``"locked"``: the motor joints are held, their rows and columns are
  removed (the clamped-free modes of a single link);
* motors ``"free"``: they are kept with zero stiffness (no motor torque); the
  rigid-body modes (omega = 0, one per stiffness-free joint) are dropped.

Damping (eq. 10) is left out of these undamped modes; ``damping_ratios`` gives each
mode's damping ratio from the damped eigenproblem of the linear model (``linearize``)
with the same motors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import scipy.linalg

from flexarm_pin.errors import ConfigError, ModelError
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.dynamics import holding_torques, state_jacobian
from flexarm_pin.model.torques import Disturbances

MOTORS = ("locked", "free")


def check_motors(motors: str) -> None:
    """Raise a ValueError unless ``motors`` is one of ``MOTORS``."""
    if motors not in MOTORS:
        raise ConfigError(f"motors must be one of {MOTORS}, got {motors!r}")


def moving_dofs(arm: ArmModel, *, motors: str | tuple[str, ...]) -> np.ndarray:
    """Velocity indices that move: all of them, or all but the motors when they are locked.

    Parameters
    ----------
    arm : ArmModel
    motors : {"locked", "free"} or sequence of them, one per motor

    Returns
    -------
    ndarray of int, (m,)
        Ascending velocity indices.
    """
    if isinstance(motors, str):
        check_motors(motors)
        motors = (motors,) * arm.n_motors
    motors = tuple(motors)
    if len(motors) != arm.n_motors:
        raise ConfigError(f"motors needs one choice per motor ({arm.n_motors}), got {len(motors)}")
    for m in motors:
        check_motors(m)
    locked = [v for v, m in zip(arm.motor_v, motors, strict=True) if m == "locked"]
    return np.setdiff1d(np.arange(arm.nv), locked)


@dataclass(frozen=True, eq=False)
class NaturalModes:
    """Undamped natural modes about a static equilibrium, lowest first.

    Attributes
    ----------
    frequencies_hz : ndarray, (K,)
        Natural frequencies f = omega / (2 pi), Hz.
    omega : ndarray, (K,)
        Angular frequencies, rad/s.
    shapes : ndarray, (nv, K)
        Mode shapes in the relative joint angles of the URDF, mass-normalized
        (shapes.T @ M @ shapes = I), zero on locked motors; each column's
        largest entry is positive.
    motors : str
        ``"locked"`` or ``"free"``.
    q : ndarray, (nv,), optional
        The equilibrium linearized about, rad; None: the straight arm.
    """

    frequencies_hz: np.ndarray
    omega: np.ndarray
    shapes: np.ndarray
    motors: str
    q: np.ndarray | None = None

    def __post_init__(self) -> None:
        for array in (self.frequencies_hz, self.omega, self.shapes):
            array.setflags(write=False)


EQUILIBRIUM_RTOL = 1e-8  # relative: torque imbalance allowed at the linearization point over the largest joint torque there
# (design.linear.EQUILIBRIUM_ATOL is the absolute one of linearize, in N m)


def natural_modes(arm: ArmModel, *, count: int | None = None, motors: str = "locked", q=None) -> NaturalModes:
    """Lowest natural modes of the arm linearized about the static equilibrium q.

    Parameters
    ----------
    arm : ArmModel
    count : int, optional
        Number K of modes; all the flexible modes by default.
    motors : {"locked", "free"}
        Motor joints held (removed) or free (zero stiffness, rigid modes dropped).
    q : array_like, (nv,), optional
        Linearization point, rad; the straight arm by default.  It must be a static
        equilibrium of the moving joints (under gravity:
        ``statics.static_equilibrium(arm, motors=motors, q0=...).q``, found from the
        motor angles of ``q0``: ``linearize.motor_configuration(arm, [-pi / 2])`` for a
        link hanging down).

    Returns
    -------
    NaturalModes

    Raises
    ------
    ValueError
        If ``motors`` is unknown, q is not an equilibrium, the arm has no flexible
        mode, or ``count`` is not between 1 and the number of flexible modes.
    """
    dofs = moving_dofs(arm, motors=motors)
    q = arm.neutral() if q is None else np.array(q, dtype=float)
    if q.shape != (arm.nv,) or not np.all(np.isfinite(q)):
        raise ConfigError(f"q must be finite with shape ({arm.nv},)")
    spring = arm.stiffness * np.sin(q)
    data = arm.create_data()
    gravity = np.array(pin.computeGeneralizedGravity(arm.model, data, q))
    imbalance = float(np.max(np.abs((spring + gravity)[dofs]), initial=0.0))
    scale = max(float(np.max(np.abs(gravity))), float(np.max(np.abs(spring))), arm.gravity_torque_scale)
    if imbalance > EQUILIBRIUM_RTOL * scale:
        raise ConfigError(
            f"the arm is not in static equilibrium{' under gravity' if arm.has_gravity else ''} at this "
            f"configuration (torque imbalance {imbalance:.3g} N m): linearize about its equilibrium, "
            f"q = statics.static_equilibrium(arm, motors=..., q0=...).q in Python, or flexarm modes --equilibrium "
            "(from --motor-angles)"
        )
    K = np.diag(arm.stiffness * np.cos(q))
    if arm.has_gravity:
        K = K + pin.computeGeneralizedGravityDerivatives(arm.model, data, q)
    K = K[np.ix_(dofs, dofs)]
    K = 0.5 * (K + K.T)
    # without gravity, K has one zero eigenvalue per stiffness-free joint: the rigid modes;
    # gravity stiffens those joints (pendulum modes), so none is dropped then
    rigid = 0 if arm.has_gravity else int(np.count_nonzero(arm.stiffness[dofs] == 0.0))
    available = len(dofs) - rigid
    if available < 1:
        raise ConfigError(f"the arm has no flexible mode with the motors {motors}")
    count = available if count is None else count
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or not 1 <= count <= available:
        raise ConfigError(f"count must be an integer from 1 to {available} (the flexible modes), got {count!r}")
    M = pin.crba(arm.model, data, q)[np.ix_(dofs, dofs)]
    # K is positive semi-definite with one zero eigenvalue per stiffness-free joint
    # (M is positive definite): skipping exactly that many drops the rigid modes.
    omega2, vectors = scipy.linalg.eigh(K, M, lower=False, subset_by_index=(rigid, rigid + count - 1))
    if omega2[0] < 0:
        raise ModelError("the equilibrium is unstable (a negative stiffness eigenvalue): no natural modes about it")
    signs = np.sign(vectors[np.argmax(np.abs(vectors), axis=0), np.arange(count)])
    shapes = np.zeros((arm.nv, count))
    shapes[dofs] = vectors * signs
    omega = np.sqrt(np.maximum(omega2, 0.0))
    return NaturalModes(frequencies_hz=omega / (2.0 * np.pi), omega=omega, shapes=shapes, motors=motors, q=q)


def mode_deflections(arm: ArmModel, shapes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Transverse deflection along the straight arm of small joint motions.

    Evaluated with Pinocchio's joint and frame Jacobians at q = 0: the y
    velocity of every joint origin (the nodes, base to tip) and of the tip frame
    per unit joint rate.

    Parameters
    ----------
    arm : ArmModel
        An arm with ``link{i}_end`` frames.
    shapes : ndarray, (nv, K)
        Joint-angle vectors, rad (e.g. ``NaturalModes.shapes``).

    Returns
    -------
    x : ndarray, (P,)
        Abscissae of the joints and of the tip along the straight arm, m (P = njoints).
    w : ndarray, (P, K)
        Transverse deflections y at those points, m per unit of ``shapes``.
    """
    if not arm.end_frames:
        raise ConfigError("the arm has no link{i}_end frames: no tip to place")
    model, data = arm.model, arm.create_data()
    q = arm.neutral()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    rows = [pin.getJointJacobian(model, data, j, frame)[1] for j in range(1, model.njoints)]
    rows.append(pin.getFrameJacobian(model, data, arm.end_frames[-1], frame)[1])
    return arm.nodes(q, data)[:, 0], np.array(rows) @ np.asarray(shapes)


def damping_ratios(arm: ArmModel, modes: NaturalModes) -> np.ndarray:
    """Damping ratio of each of ``modes`` from the damped eigenproblem about their equilibrium ``modes.q``.

    The second-order form M dv/dt + C_d v + K q = 0 is read off the plant's state Jacobian A at rest
    under the holding torques (``dynamics.state_jacobian``, as ``linearize``: K = -M dA_v/dq,
    C_d = -M dA_v/dv), restricted to the moving joints
    of ``modes.motors``; its eigenvalues lambda = -zeta omega_n +- j omega_n sqrt(1 - zeta^2)
    give zeta = -Re(lambda) / |lambda|.  Each undamped mode takes the underdamped
    eigenvalue whose eigenvector projects most on its shape (M-weighted).  With the
    paper's dampers, C_d is proportional to K (c / kappa is the same on every spring)
    and zeta = (c / kappa) omega / 2 exactly.

    Returns
    -------
    ndarray, (K,)
        Dimensionless; 0 without damping, 1 for a mode whose damping makes it aperiodic.
    """
    nv = arm.nv
    dofs = moving_dofs(arm, motors=modes.motors)
    data = arm.create_data()
    q = arm.neutral() if modes.q is None else modes.q
    u0, _ = holding_torques(arm, q, data=data)
    A, _ = state_jacobian(arm, q, np.zeros(nv), u0, np.zeros(arm.n_motors), Disturbances(), data)
    M = pin.crba(arm.model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    K = -(M @ A[nv:, :nv])[np.ix_(dofs, dofs)]
    C = -(M @ A[nv:, nv:])[np.ix_(dofs, dofs)]
    Mr = M[np.ix_(dofs, dofs)]
    m = len(dofs)
    state = np.block([[np.zeros((m, m)), np.eye(m)], [-np.linalg.solve(Mr, K), -np.linalg.solve(Mr, C)]])
    lam, vectors = np.linalg.eig(state)
    shapes = modes.shapes[dofs]
    # M-weighted projections of every eigenvector's angles on the undamped shapes
    x = vectors[:m]
    proj = np.abs(shapes.T @ Mr @ x) / np.sqrt(np.real(np.einsum("ik,ij,jk->k", x.conj(), Mr, x)))
    zeta = np.empty(shapes.shape[1])
    for k in range(shapes.shape[1]):
        best = int(np.argmax(proj[k]))
        zeta[k] = min(1.0, -lam[best].real / abs(lam[best]))
    return zeta
