"""The pre-shaping problem: the cost J of eq. 16 as a function of the coefficients of eq. 17.

parameters -> URDF -> model -> [rigid tau_0 + shaping] -> integrator -> results
                                      ^                        |
                                      +-- preshape.optimize ---+  (the optimization loop)

A ``ShapingProblem`` fixes everything but the coefficients a_h^(i): the arm (its
URDF), the sample grid on [0, t_f + extension], tau_0, the desired link ends
x_d and the weights R.  Each evaluation simulates the arm without disturbances
under tau_0 + w(t) sum_h a_h p_h(t) and compares the link ends with x_d:

    J = 1/2 int_0^{t_f + ext} e^T R e dt,  e = x - x_d = (elbow, tip) actual minus desired   (eq. 16)

discretized by the trapezoidal rule on the samples, so that J = sum r^2 with
residuals r_k = sqrt(R w_k / 2) e_k (w_k the trapezoid weights, dt inside, dt/2 at the ends).
The runs use the integrator's defaults (adaptive steps) unless the problem's
``stepping`` says otherwise.  Every solver (``preshape.optimize``) works on this problem.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from flexarm_pin.control.controllers import TorqueTable
from flexarm_pin.control.rigid import rigid_torques
from flexarm_pin.control.trajectories import TipPath, ends_desired
from flexarm_pin.core.jsonio import sha256
from flexarm_pin.errors import ConfigError
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.preshape.shaping import Basis
from flexarm_pin.simulation.integrate import sample_times, simulate
from flexarm_pin.simulation.results import RunResult
from flexarm_pin.simulation.stepping import Stepping, check_stepping

PAPER_WEIGHTS = (10.0, 10.0, 100.0, 100.0)  # R = diag(R11, R22, R33, R44), 1/(m^2 s): elbow x, y; tip x, y
FD_TORQUE_STEP = 1e-6  # N m: peak torque change of a finite-difference step, ~sqrt(eps) of the torques
TORQUE_SLACK = 1e-9  # N m: a torque this far beyond max_torque still counts as within it (round-off)
OUTPUT_DT = 1e-3  # s, default sampling of the link ends in J
T_F_RTOL = 1e-12  # relative difference of the basis's and the path's t_f still taken as the same t_f


@dataclass(frozen=True, eq=False)
class ShapingProblem:
    """The optimal control problem of eqs. 16-17 with everything fixed but the coefficients.

    Build it with ``ShapingProblem.from_path``.  Coefficient vectors x are flat,
    motor-major: ``x.reshape(N, n_d + 1)[i]`` are the a_h^(i) of motor i.
    """

    urdf: str  # the arm, rebuilt from it in worker processes
    t: np.ndarray  # (K,), s, uniform samples on [0, t_f + extension]
    tau_rigid: np.ndarray  # (K, N), N m, tau_0 of eq. 17
    ends_desired: np.ndarray  # (K, N, 2), m, x_d of eq. 16
    basis: Basis
    weights: np.ndarray  # (2N,), R diagonal for (x, y) of every link end, base to tip
    output_dt: float  # s, spacing of t
    stepping: Stepping | None = None  # of integrate.simulate; None: its default
    max_torque: np.ndarray | None = None  # (N,), N m: bound on |tau_i(t)| of the pre-shaped torques; None: none

    @classmethod
    def from_path(
        cls,
        arm: ArmModel,
        path: TipPath,
        basis: Basis,
        *,
        weights=PAPER_WEIGHTS,
        output_dt: float = OUTPUT_DT,
        stepping: Stepping | None = None,
        max_torque=None,
    ) -> ShapingProblem:
        """The problem for ``arm`` following ``path`` (eqs. 20-22), corrections in ``basis``.

        Parameters
        ----------
        arm : ArmModel
            A two-link arm.
        path : TipPath
            Desired tip path; J is integrated over [0, path.duration].
        basis : Basis
            Interpolation functions of eq. 17; its t_f must be the path's.
        weights : array_like, shape (4,)
            Diagonal of R, 1/(m^2 s) (the paper: 10, 10, 100, 100).
        output_dt : float
            Sampling of the link ends in J, s.
        stepping : stepping.Fixed or stepping.Adaptive, optional
            For ``integrate.simulate``; its default otherwise.
        max_torque : array_like, shape (N,), optional
            Bound on the peak |tau_i| of each pre-shaped torque (eq. 17), N m.
        """
        if not np.isclose(basis.t_f, path.t_f, rtol=T_F_RTOL, atol=0.0):
            raise ConfigError(f"basis t_f = {basis.t_f} s differs from the path's t_f = {path.t_f} s")
        weights = np.asarray(weights, dtype=float)
        if weights.shape != (2 * arm.n_motors,) or not np.all(np.isfinite(weights)) or np.any(weights < 0):
            raise ConfigError(f"weights must be {2 * arm.n_motors} finite non-negative numbers, got {weights.tolist()}")
        if stepping is not None:
            check_stepping(stepping)
        t = sample_times(path.duration, output_dt)
        return cls(
            arm.urdf, t, rigid_torques(arm, path, t), ends_desired(path, t), basis, weights, output_dt, stepping,
            check_max_torque(max_torque, arm.n_motors),
        )  # fmt: skip

    @property
    def n_motors(self) -> int:
        return self.tau_rigid.shape[1]

    @property
    def n_parameters(self) -> int:
        return self.n_motors * self.basis.size

    def coefficients(self, x) -> np.ndarray:
        """Flat x -> a_h^(i), (N, n_d + 1)."""
        x = np.asarray(x, dtype=float)
        if x.shape != (self.n_parameters,):
            raise ValueError(f"x must have shape ({self.n_parameters},), got {x.shape}")
        return x.reshape(self.n_motors, self.basis.size)

    def torques(self, x) -> np.ndarray:
        """Pre-shaped torques tau_0 + w sum_h a_h p_h at the samples (eq. 17), (K, N), N m."""
        return self.tau_rigid + self.basis.correction(self.t, self.coefficients(x))

    def simulate(self, arm: ArmModel, x, *, data=None, signals: bool = True) -> RunResult:
        """The open-loop run under ``torques(x)``, no disturbances, sampled on ``t``; ``data``, ``signals`` as in ``simulate``."""
        table = TorqueTable(self.t, self.torques(x))
        return simulate(
            arm, table, duration=self.t[-1], output_dt=self.output_dt, stepping=self.stepping, data=data, signals=signals
        )

    def residual_scale(self) -> np.ndarray:
        """sqrt(R w_k / 2) per sample and link-end coordinate, (K, 2N): r = scale (x - x_d)."""
        w = np.full(len(self.t), self.output_dt)
        w[[0, -1]] *= 0.5
        return np.sqrt(0.5 * w[:, None] * self.weights[None, :])

    def residuals_of(self, ends) -> np.ndarray:
        """r = sqrt(R w_k / 2) (x_k - x_d,k) for link ends (K, N, 2), flat (K * 2N,); J = sum r^2."""
        ends = np.asarray(ends, dtype=float)
        if ends.shape != self.ends_desired.shape:
            raise ValueError(f"ends must have shape {self.ends_desired.shape}, got {ends.shape}")
        return (self.residual_scale() * (ends - self.ends_desired).reshape(len(self.t), -1)).ravel()

    def jacobian_of(self, end_sensitivities) -> np.ndarray:
        """dr/dx (K * 2N, P) from d(link ends)/dx (K, N, 2, P)."""
        k, p = len(self.t), self.n_parameters
        return (self.residual_scale()[:, :, None] * np.reshape(end_sensitivities, (k, -1, p))).reshape(-1, p)

    def torque_jacobian(self) -> np.ndarray:
        """d tau / dx at the samples, (K, N, P), N m per unit of x (the torques are affine in x, eq. 17)."""
        unit = self.basis.correction(self.t, np.eye(self.basis.size))  # (K, n_d + 1)
        out = np.zeros((len(self.t), self.n_motors, self.n_parameters))
        for i in range(self.n_motors):
            out[:, i, i * self.basis.size : (i + 1) * self.basis.size] = unit
        return out

    def torque_constraints(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The bound |tau_i(t_k)| <= max_torque_i as G x <= g over the samples, or None without a bound."""
        if self.max_torque is None:
            return None
        c = self.torque_jacobian().reshape(-1, self.n_parameters)
        tau0, bound = self.tau_rigid.ravel(), np.tile(self.max_torque, len(self.t))
        return np.vstack([c, -c]), np.concatenate([bound - tau0, bound + tau0])

    def torque_excess(self, x) -> float:
        """max_k,i (|tau_i(t_k)| - max_torque_i), N m (<= 0 within the bound; -inf without one)."""
        if self.max_torque is None:
            return -np.inf
        return float(np.max(np.abs(self.torques(x)) - self.max_torque[None, :]))

    def cost_of(self, ends) -> float:
        """J of eq. 16 (trapezoidal rule) for link ends (K, N, 2), m^2 / m^2 = dimensionless."""
        r = self.residuals_of(ends)
        return float(r @ r)

    def residuals(self, arm: ArmModel, x, *, data=None) -> np.ndarray:
        """Simulate under ``torques(x)`` and return the residuals of J, (K * 2N,).

        Raises ``SimulationDiverged`` if the run diverges, ``SimulationInterrupted`` on Ctrl-C.
        """
        run = self.simulate(arm, x, data=data, signals=False)  # only the link ends count
        return self.residuals_of(run.ends)

    @property
    def n_residuals(self) -> int:
        return len(self.t) * self.weights.size

    def workspace(self, arm: ArmModel | None = None) -> tuple[ArmModel, object]:
        """(arm, Data): the problem's arm (built from ``urdf`` if omitted) and scratch space for its runs."""
        arm = ArmModel.from_urdf(self.urdf) if arm is None else arm
        return arm, arm.create_data()

    def evaluate(self, workspace: tuple[ArmModel, object], x) -> np.ndarray:
        """``residuals`` with a ``workspace()``."""
        arm, data = workspace
        return self.residuals(arm, x, data=data)

    def fd_steps(self) -> np.ndarray:
        """Finite-difference step per parameter, (N (n_d + 1),): a peak torque change of FD_TORQUE_STEP."""
        return np.tile(FD_TORQUE_STEP / self.peak_correction(), self.n_motors)

    def peak_correction(self) -> np.ndarray:
        """max_t |w(t) p_h(t)| per basis function, (n_d + 1,), on the samples."""
        unit = self.basis.correction(self.t, np.eye(self.basis.size))
        return np.max(np.abs(unit), axis=0)

    def fingerprint(self) -> str:
        """SHA-256 of everything that defines the problem (for checkpoints)."""
        parts = [self.urdf.encode()]
        for a in (self.t, self.tau_rigid, self.ends_desired, self.weights, self.max_torque):
            if a is not None:
                parts.append(np.ascontiguousarray(a, dtype=float).tobytes())
        settings = [self.basis.name, int(self.basis.degree), float(self.basis.t_f), repr(self.stepping)]
        parts.append(json.dumps(settings, sort_keys=True).encode())
        return sha256(b"".join(parts))


def check_max_torque(max_torque, n_motors: int) -> np.ndarray | None:
    """``max_torque`` as (N,) positive finite N m, or None; a ValueError naming the problem otherwise."""
    if max_torque is None:
        return None
    try:
        bound = np.asarray(max_torque, dtype=float).ravel()
    except (TypeError, ValueError) as e:
        raise ConfigError(f"max_torque must be {n_motors} numbers (N m), got {max_torque!r}") from e
    if bound.shape != (n_motors,) or not np.all(np.isfinite(bound)) or np.any(bound <= 0):
        raise ConfigError(
            f"max_torque must be {n_motors} positive finite torques (N m), got {np.atleast_1d(max_torque).tolist()}"
        )
    return bound
