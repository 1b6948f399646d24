"""LQG output feedback on a reduced linear model, run as a sampled controller on the nonlinear plant.

linearize -> reduce -> (this module) gains -> ``LQGController(t, q, v)`` -> integrator

Design (discrete time, sample time T_s, zero-order hold: ``scipy.signal.cont2discrete``):

* LQR: u_k = -K xhat_k minimizing sum x^T Q x + u^T R u, with Q = C_z^T W_z C_z on
  performance outputs z (tip position, motor angles) plus a small multiple of the
  identity; K from ``scipy.linalg.solve_discrete_are``.
* Kalman filter (current estimator): xhat_k = xbar_k + L (y_k - C_y xbar_k),
  xbar_{k+1} = A_d xhat_k + B_d u_k, with process noise on the motor torques
  (friction and cogging act there) and measurement noise per sensor;
  L = P C^T (C P C^T + V)^-1 from the dual Riccati equation.

The measurements y are the motor angles and the root moments (``linearize``: the
bending moment in the first spring of each link, kappa sin q, what a strain gauge at
the link root reads).  Controller and estimator work on the deviation e = x - x_ref
from a reference state (e.g. the rigid motion, ``reference_states``), measured as
y - y(q0) - C_y x_ref; the feedforward torque (e.g. the rigid torques tau_0) is
assumed to carry the reference, and what it does not (the deflection that the
acceleration takes, the model's error away from q0) enters e as a disturbance:
u(t) = tau_ff(t) + du_k for t_k <= t < t_{k+1}, du_k = -K ehat_k.

The controller has state (the estimate).  The integrator calls it at increasing and,
after a rejected step, earlier times: the k-th update happens at the first call with
t >= t_k, with the state given there (the integrator's prediction, within its local
error), and any later call in [t_k, t_{k+1}) returns the stored du_k.  ``reset()``
restarts it; one controller object serves one run at a time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.signal

from flexarm_pin.design.linear import LinearModel, output_map
from flexarm_pin.errors import ConfigError
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.simulation.stepping import GRID_ROUNDING

MEASURED = ("motor_angles", "root_moments")


@dataclass(frozen=True, eq=False)
class LQGDesign:
    """Discrete LQG gains of a linear model.

    Attributes
    ----------
    model : LinearModel
        The continuous model designed on; its first ``n_measured`` outputs are measured.
    sample_time : float
        T_s, s.
    Ad, Bd : ndarray
        Zero-order-hold discretization.
    K : ndarray, (N, n)
        State feedback du = -K xhat.
    L : ndarray, (n, p)
        Kalman gain of the current estimator.
    n_measured : int
    """

    model: LinearModel
    sample_time: float
    Ad: np.ndarray
    Bd: np.ndarray
    K: np.ndarray
    L: np.ndarray
    n_measured: int

    @property
    def measurement_matrix(self) -> np.ndarray:
        return self.model.C[: self.n_measured]

    def closed_loop_poles(self, plant: LinearModel | None = None) -> np.ndarray:
        """Eigenvalues of the discrete loop of the controller and a linear plant (|z| < 1: stable).

        ``plant`` defaults to the design model; pass the full model (same inputs and
        measured outputs, e.g. linearized elsewhere along the path) to see the reduced
        design's spillover.
        """
        d = self
        if plant is None:
            Ap, Bp, Cp = d.Ad, d.Bd, d.measurement_matrix
        else:
            Ap, Bp, *_ = scipy.signal.cont2discrete((plant.A, plant.B, plant.C, plant.D), d.sample_time, method="zoh")
            Cp = plant.C[: d.n_measured]
        n = d.Ad.shape[0]
        G, H = np.eye(n) - d.L @ d.measurement_matrix, d.L @ Cp  # ehat = G ebar + H x
        top = np.hstack([Ap - Bp @ d.K @ H, -Bp @ d.K @ G])
        bottom = np.hstack([(d.Ad - d.Bd @ d.K) @ H, (d.Ad - d.Bd @ d.K) @ G])
        return np.linalg.eigvals(np.vstack([top, bottom]))


class LQGDesignError(ConfigError):
    """A design's arguments are invalid, or its model admits no LQG (see ``design_lqg``); a ConfigError."""


MARGINAL = 1e-6  # |z| >= 1 - MARGINAL counts as unstable or marginal: it decays by e only after 10^6 samples
_PROCESS_NOISE_FLOOR = 1e-12  # added to the process noise covariance's diagonal: positive definite without torque noise
RANK_TOL = 1e-9  # singular value (of unit-scaled rows) under which the PBH test calls a direction unseen (unreached)


def _positive(name: str, value) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise LQGDesignError(f"{name} must be a positive number, got {value!r}") from None
    if not (np.isfinite(x) and x > 0):
        raise LQGDesignError(f"{name} must be positive and finite, got {value!r}")
    return x


def unseen_modes(A: np.ndarray, C: np.ndarray, *, margin: float = MARGINAL) -> np.ndarray:
    """Eigenvalues of A with |z| >= 1 - margin whose modes the rows of C do not see (discrete time).

    The PBH test at those eigenvalues, done on their invariant subspace at once: an
    ordered Schur form A U1 = U1 T11 gives the marginal and unstable block, and (A, C)
    is detectable if and only if (T11, C U1) is observable.  Observability does not
    change under T11 -> (T11 - I) / s, which takes the near-identity block of a sampled
    model (I + O(T_s)) to O(1), and every row of C is scaled to unit length, so that
    the rank test is free of the sample time and of the outputs' units.  An empty
    result means detectable (with C -> B^T and A -> A^T: stabilizable).
    """
    A = np.asarray(A, dtype=float)
    T, U, k = scipy.linalg.schur(A, output="complex", sort=lambda z: abs(z) >= 1 - margin)
    if k == 0:
        return np.zeros(0, dtype=complex)
    rows = np.linalg.norm(C, axis=1)
    Cn = np.asarray(C, dtype=float)[rows > 0] / rows[rows > 0, None]
    N = T[:k, :k] - np.eye(k)
    scale = np.linalg.norm(N, 2)
    if scale > 0:
        N = N / scale
    blocks = [Cn @ U[:, :k]]
    for _ in range(k - 1):
        blocks.append(blocks[-1] @ N)
    O = np.vstack(blocks) if Cn.size else np.zeros((1, k))
    _, sv, Vh = np.linalg.svd(O)  # Vh: (k, k)
    sv = np.concatenate([sv, np.zeros(k - len(sv))])
    unseen = sv <= RANK_TOL  # O's rows are unit rows of C on orthonormal U1, times powers of a unit-norm N
    if not unseen.any():
        return np.zeros(0, dtype=complex)
    V = Vh[unseen].conj().T  # an orthonormal basis of the unseen subspace, which T11 leaves invariant
    return np.linalg.eigvals(V.conj().T @ T[:k, :k] @ V)


def _solve_riccati(which: str, cause: str, A, B, Q, R) -> np.ndarray:
    try:
        P = scipy.linalg.solve_discrete_are(A, B, Q, R)
    except Exception as e:  # scipy versions differ in what they raise (LinAlgError, ValueError)
        raise LQGDesignError(
            f"the {which} Riccati equation failed to solve ({' '.join(str(e).split())}); likely cause: {cause}"
        ) from e
    if not np.all(np.isfinite(P)):
        raise LQGDesignError(f"the {which} Riccati equation gave a non-finite solution; likely cause: {cause}")
    return P


def _check_n_measured(model: LinearModel, n_measured) -> int:
    p = len(model.output_names)
    if isinstance(n_measured, bool) or not isinstance(n_measured, int | np.integer) or not 1 <= n_measured <= p:
        raise LQGDesignError(f"n_measured must be an integer from 1 to {p} (the model's outputs), got {n_measured!r}")
    return int(n_measured)


def _check_torque_noise(torque_noise) -> float:
    try:
        torque_noise = float(torque_noise)
    except (TypeError, ValueError):
        raise LQGDesignError(f"torque_noise must be a number, got {torque_noise!r}") from None
    if not (np.isfinite(torque_noise) and torque_noise >= 0):
        raise LQGDesignError(f"torque_noise must be finite and >= 0, got {torque_noise!r}")
    return torque_noise


def _check_measurement_noise(measurement_noise, n_measured: int) -> np.ndarray:
    try:
        noise = np.asarray(measurement_noise, dtype=float)
    except (TypeError, ValueError):
        raise LQGDesignError(f"measurement_noise must be {n_measured} numbers, got {measurement_noise!r}") from None
    if noise.shape != (n_measured,):
        raise LQGDesignError(f"measurement_noise must have n_measured = {n_measured} entries, got shape {noise.shape}")
    if not np.all(np.isfinite(noise) & (noise > 0)):
        raise LQGDesignError(f"measurement_noise must be positive and finite, got {noise.tolist()}")
    return noise


def _check_performance(model: LinearModel, performance) -> np.ndarray:
    """The weights W_z of ``performance`` in its order, each named output checked against the model's."""
    if not isinstance(performance, dict):
        raise LQGDesignError(f"performance must be a dict of output name -> weight, got {type(performance).__name__}")
    unknown = sorted(set(performance) - set(model.output_names), key=str)
    if unknown:
        raise LQGDesignError(f"performance names unknown output {unknown[0]!r} (the model has {', '.join(model.output_names)})")
    return np.array([_positive(f"performance[{name!r}]", w) for name, w in performance.items()], dtype=float)


def _check_reached_and_seen(Ad: np.ndarray, Bd: np.ndarray, measurement_matrix: np.ndarray, measured: str) -> None:
    """LQGDesignError unless the motors reach and the measurements see every unstable or marginal mode (PBH)."""
    unreached = unseen_modes(Ad.T, Bd.T)
    if unreached.size:
        raise LQGDesignError(
            f"the model is not stabilizable: the motor torques do not reach its mode(s) at z = {_eigenvalues(unreached)}"
        )
    unseen = unseen_modes(Ad, measurement_matrix)
    if unseen.size:
        raise LQGDesignError(
            f"the model is not detectable: the measured outputs ({measured}) do not see its unstable or marginal "
            f"mode(s) at z = {_eigenvalues(unseen)}; measure outputs that see every rigid and undamped mode"
        )


def _lqr_gain(Ad: np.ndarray, Bd: np.ndarray, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """K = (R + B^T P B)^-1 B^T P A of the discrete LQR, P from its Riccati equation."""
    P = _solve_riccati(
        "LQR (state feedback)",
        "the motors do not reach every unstable or marginal mode (not stabilizable), or the model is too large and stiff "
        "to solve: reduce it first (reduce.modal_truncation)",
        Ad, Bd, Q, R,
    )  # fmt: skip
    return np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)


def _kalman_gain(Ad: np.ndarray, measurement_matrix: np.ndarray, Wn: np.ndarray, Vn: np.ndarray, measured: str) -> np.ndarray:
    """L = S C^T (C S C^T + V)^-1 of the current estimator, S the prior covariance from the dual Riccati equation."""
    S = _solve_riccati(
        "Kalman filter (estimator)",
        f"the measured outputs ({measured}) do not see every unstable or marginal mode (not detectable), "
        "or the model is too large and stiff to solve: reduce it first (reduce.modal_truncation)",
        Ad.T, measurement_matrix.T, Wn, Vn,  # S: the prior covariance
    )  # fmt: skip
    return S @ measurement_matrix.T @ np.linalg.inv(measurement_matrix @ S @ measurement_matrix.T + Vn)


def _check_loops(Ad: np.ndarray, Bd: np.ndarray, K: np.ndarray, L: np.ndarray, measurement_matrix: np.ndarray) -> None:
    """LQGDesignError unless the gains are finite and both loops stable (the Riccati solutions the stabilizing ones)."""
    if not (np.all(np.isfinite(K)) and np.all(np.isfinite(L))):
        raise LQGDesignError("the LQG gains are not finite; reduce the model first (reduce.modal_truncation)")
    for which, loop in (("LQR", Ad - Bd @ K), ("Kalman filter", Ad - Ad @ L @ measurement_matrix)):
        radius = np.abs(np.linalg.eigvals(loop)).max()
        if not radius < 1.0:  # the Riccati solution was not the stabilizing one
            raise LQGDesignError(
                f"the {which} gain does not stabilize the model (spectral radius {radius:.12g}); reduce the model first "
                "(reduce.modal_truncation) or check that the motors reach and the measurements see every marginal mode"
            )


def design_lqg(
    model: LinearModel,
    *,
    n_measured: int,
    sample_time: float,
    performance: dict,
    input_weight: float,
    torque_noise: float,
    measurement_noise,
    state_weight: float = 1e-6,
) -> LQGDesign:
    """LQR and Kalman gains (see the module docstring).

    Parameters
    ----------
    model : LinearModel
        Its first ``n_measured`` outputs are the measurements.
    n_measured : int
        From 1 to the model's number of outputs.
    sample_time : float
        T_s, s.
    performance : dict
        Output name -> weight W_z (per unit of the output squared, positive): the
        performance outputs z and the diagonal of W_z; any outputs, measured or not.
    input_weight : float
        R = input_weight I, 1/(N m)^2, positive.
    torque_noise : float
        Standard deviation of the torque disturbance on every motor, N m (per sample), >= 0.
    measurement_noise : array_like, (n_measured,)
        Standard deviation of every measurement (units of the output), positive.
    state_weight : float
        Added to Q's diagonal, so that every state is weighted; positive.

    Raises
    ------
    LQGDesignError (a ConfigError, so a ValueError)
        On an invalid argument (named in the message), checked before anything is
        solved; when the model is not stabilizable by the motors or its measurements
        do not see every unstable or marginal mode (the PBH test, ``unseen_modes``);
        and when a Riccati solver fails, gives a non-finite solution or gains that
        leave a loop unstable.
    """
    n_measured = _check_n_measured(model, n_measured)
    sample_time = _positive("sample_time", sample_time)
    input_weight = _positive("input_weight", input_weight)
    state_weight = _positive("state_weight", state_weight)
    torque_noise = _check_torque_noise(torque_noise)
    noise = _check_measurement_noise(measurement_noise, n_measured)
    weights = _check_performance(model, performance)

    n = model.n_states
    Ad, Bd, *_ = scipy.signal.cont2discrete((model.A, model.B, model.C, model.D), sample_time, method="zoh")
    measured = ", ".join(model.output_names[:n_measured])
    measurement_matrix = model.C[:n_measured]
    _check_reached_and_seen(Ad, Bd, measurement_matrix, measured)
    Cz = model.C[[model.output_names.index(name) for name in performance]]
    Q = Cz.T @ np.diag(weights) @ Cz + state_weight * np.eye(n)
    R = input_weight * np.eye(model.B.shape[1])
    K = _lqr_gain(Ad, Bd, Q, R)
    Vn = np.diag(noise**2)
    Wn = torque_noise**2 * Bd @ Bd.T + _PROCESS_NOISE_FLOOR * np.eye(n)
    L = _kalman_gain(Ad, measurement_matrix, Wn, Vn, measured)
    _check_loops(Ad, Bd, K, L, measurement_matrix)
    return LQGDesign(model, sample_time, Ad, Bd, K, L, n_measured)


def _eigenvalues(z: np.ndarray) -> str:
    z = np.asarray(z, dtype=complex)
    return ", ".join(f"{v.real:.6g}" if abs(v.imag) < 1e-9 else f"{v.real:.6g}{v.imag:+.3g}j" for v in z)


class LQGController:
    """u(t) = feedforward(t) + du_k: the sampled LQG of ``design`` (see the module docstring).

    Parameters
    ----------
    design : LQGDesign
        Its model's measured outputs must be ``MEASURED`` (motor angles, root moments).
    arm : ArmModel
        The plant, to read the sensors from (q).
    reference_state : callable t -> ndarray (n,)
        The desired state of the design model at time t (s), e.g. a rigid motion
        projected on a reduced model's states (``reference_states``).
    feedforward : callable (t, q, v) -> u, optional
        E.g. a ``TorqueTable`` of the rigid torques.
    """

    def __init__(self, design: LQGDesign, arm: ArmModel, *, reference_state, feedforward=None):
        names = design.model.output_names[: design.n_measured]
        expected = tuple(output_map(arm, MEASURED, arm.neutral())[0])
        if names != expected:
            raise ConfigError(f"the LQG measures {expected}, its model's first outputs are {names}")
        self.design = design
        self.arm = arm
        self.reference_state = reference_state
        self.feedforward = feedforward
        self._y0 = output_map(arm, MEASURED, design.model.q0)[1]
        self.reset()

    def reset(self) -> None:
        self._ebar = np.zeros(self.design.model.n_states)
        self._du: list[np.ndarray] = []

    def _update(self, k: int, q: np.ndarray) -> None:
        d = self.design
        x_ref = self.reference_state(k * d.sample_time)
        error = output_map(self.arm, MEASURED, q)[1] - self._y0 - d.measurement_matrix @ x_ref
        ehat = self._ebar + d.L @ (error - d.measurement_matrix @ self._ebar)
        du = -d.K @ ehat
        self._ebar = d.Ad @ ehat + d.Bd @ du
        self._du.append(du)

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        k = int(np.floor(t / self.design.sample_time + GRID_ROUNDING))
        while len(self._du) <= k:
            self._update(len(self._du), q)
        du = self._du[k]
        return du if self.feedforward is None else du + np.asarray(self.feedforward(t, q, v), dtype=float)


def reference_states(model: LinearModel, arm: ArmModel, t, theta, dtheta):
    """t -> the design model's state of the rigid motion theta(t) (links straight), for ``LQGController``.

    ``model`` is a reduced model with a ``projection`` from the full states of
    ``linearize`` (q, v); theta, dtheta (K, N) tabulated at t (K,), held outside.
    """
    if model.projection is None:
        raise ConfigError("reference_states needs a model with a projection from the joint states (modal truncation)")
    nv = arm.nv
    full = np.zeros((len(t), model.projection.shape[1]))
    full[:, arm.motor_v] = np.asarray(theta) - model.q0[arm.motor_v]
    full[:, nv + arm.motor_v] = np.asarray(dtheta)
    states = full @ model.projection.T
    t = np.asarray(t, dtype=float)

    def at(time: float) -> np.ndarray:
        k = int(np.clip(np.searchsorted(t, time), 0, len(t) - 1))
        return states[k]

    return at
