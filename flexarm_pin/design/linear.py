"""Linear state-space models of the arm about a static equilibrium.

parameters -> URDF -> Pinocchio model -> torques -> (this module) A, B, C, D -> designs

The plant y' = f(y, u), y = (q, v[, tau_f]) (eqs. 11-15 in the URDF's relative
coordinates), is linearized about a rest state (q0, v = 0, tau_f = 0) held by the
motor torques u0:

    dy' = A dy + B du,      dout = C dy + D du   (D = 0: no output feeds through).

A and B are ``dynamics.state_jacobian``: Pinocchio's ABA derivatives plus the exact
derivatives of the springs (-kappa cos q0), dampers (-c) and, when they act, of
cogging and friction:

* cogging (eq. 15) becomes a motor spring of stiffness -d tau_cg/d theta at theta0:
  exact, and small (0.33 N m/rad at theta = 0 on the paper's motors);
* friction (eq. 14) adds one state tau_f per motor; at rest (w = 0, tau_f = 0) its
  rate linearizes to dtau_f' = k_f dw, a bristle spring k_f = 1000 N m/rad holding the
  motor: the sticking regime, valid only while |tau_f| < tau_S (0.2 N m).  Sliding
  friction is not differentiable at w = 0, so a linear model cannot hold it; by
  default (no disturbances) friction and cogging are left out and the motors are free.

Outputs, chosen by group (``OUTPUTS``), are exact first-order maps of (q, v):
motor angles and rates, root moments (``sensors.root_moment``, the package's one
definition: the bending moment at each link's root from its first springs' kappa sin(q),
which a strain gauge at the root measures), link-end and
tip positions (x, y in the world frame), and deflections (the y of each link's end
in the frame of its hub body, i.e. across the line the rigid link would point along; behind a
compliant drive's spring, so that the drive's deflection is not counted in it), and drive
deflections (each drive spring's angle, ``ArmModel.drive_deflection``).
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from flexarm_pin.core.fileio import write_bytes_atomic
from flexarm_pin.core.jsonio import sha256
from flexarm_pin.core.version import __version__
from flexarm_pin.errors import ConfigError
from flexarm_pin.model.arm import ArmModel, root_moment_springs
from flexarm_pin.model.dynamics import holding_torques, state_jacobian
from flexarm_pin.model.sensors import root_moment
from flexarm_pin.model.torques import Disturbances

OUTPUTS = ("motor_angles", "motor_rates", "root_moments", "end_positions", "tip_position", "deflections", "drive_deflections")
DEFAULT_OUTPUTS = ("motor_angles", "tip_position")
# N m, absolute: largest torque imbalance of a joint without a motor at q0 (model.modes.EQUILIBRIUM_RTOL is relative)
EQUILIBRIUM_ATOL = 1e-8
CONTROL_EXTRA = "pip install 'flexarm-pin[control]'  (python-control)"


def check_outputs(outputs) -> tuple[str, ...]:
    """Output groups as a tuple, or a ValueError naming an unknown or repeated one."""
    outputs = tuple(outputs)
    if not outputs:
        raise ConfigError(f"outputs must name at least one of {', '.join(OUTPUTS)}")
    for name in outputs:
        if name not in OUTPUTS:
            raise ConfigError(f"unknown output {name!r} (allowed: {', '.join(OUTPUTS)})")
    if len(set(outputs)) != len(outputs):
        raise ConfigError(f"outputs repeat a group: {', '.join(outputs)}")
    return outputs


def _hub_joint_ids(arm: ArmModel) -> list[int]:
    return [next(j for j in range(1, arm.model.njoints) if arm.model.joints[j].idx_v == k) for k in arm.hub_v]


def output_map(arm: ArmModel, outputs, q: np.ndarray, v: np.ndarray | None = None, data: pin.Data | None = None):
    """Values and exact Jacobians of the output groups at (q, v).

    Parameters
    ----------
    arm : ArmModel
    outputs : sequence of str
        Groups from ``OUTPUTS``, in the order wanted.
    q, v : ndarray, (nv,)
        Joint angles (rad) and rates (rad/s); v = 0 by default.
    data : pinocchio.Data, optional
        Scratch space for the kinematic groups (``ArmModel.create_data``); a new one if omitted.

    Returns
    -------
    names : list of str
        One per output row: ``theta_i`` (rad), ``dtheta_i`` (rad/s), ``root_moment_i``
        (N m), ``link{i}_end_x``/``_y`` (m), ``tip_x``/``tip_y`` (m), ``deflection_i`` (m),
        ``drive_deflection_i`` (rad, 0 for a rigid drive).
    y : ndarray, (ny,)
    Cq, Cv : ndarray, (ny, nv)
        dy/dq and dy/dv.
    """
    outputs = check_outputs(outputs)
    nv = arm.nv
    q = np.asarray(q, dtype=float)
    v = np.zeros(nv) if v is None else np.asarray(v, dtype=float)
    model = arm.model
    needs_kinematics = {"end_positions", "tip_position", "deflections"} & set(outputs)
    kin, end_J, end_p = None, [], []
    if needs_kinematics:
        if not arm.end_frames:
            raise ConfigError("the arm has no link{i}_end frames: no end positions or deflections")
        kin = arm.create_data() if data is None else data
        pin.computeJointJacobians(model, kin, q)
        pin.updateFramePlacements(model, kin)
        world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        end_J = [pin.getFrameJacobian(model, kin, f, world).reshape(6, nv) for f in arm.end_frames]  # (6,) when nv = 1
        end_p = [kin.oMf[f].translation.copy() for f in arm.end_frames]
    names, rows_y, rows_q, rows_v = [], [], [], []

    def add(name, y, cq, cv=None):
        names.append(name)
        rows_y.append(y)
        rows_q.append(cq)
        rows_v.append(np.zeros(nv) if cv is None else cv)

    for group in outputs:
        if group in ("end_positions", "tip_position", "deflections"):
            _kinematic_rows(arm, group, kin, end_J, end_p, add)
        else:
            _joint_rows(arm, group, q, v, add)
    return names, np.array(rows_y), np.array(rows_q), np.array(rows_v)


def _joint_rows(arm: ArmModel, group: str, q: np.ndarray, v: np.ndarray, add) -> None:
    """``add(name, y, dy/dq[, dy/dv])`` each row of a group read from the joints: motor angles and rates,
    root moments, drive deflections (``output_map``)."""
    nv = arm.nv
    eye = np.eye(nv)
    if group == "motor_angles":
        for i, k in enumerate(arm.motor_v, start=1):
            add(f"theta_{i}", q[k], eye[k])
    elif group == "motor_rates":
        for i, k in enumerate(arm.motor_v, start=1):
            add(f"dtheta_{i}", v[k], np.zeros(nv), eye[k])
    elif group == "root_moments":
        moments = root_moment(arm, q)[0]
        for i, springs in enumerate(root_moment_springs(arm), start=1):
            if not springs:
                raise ConfigError(f"link {i} has no spring joint (a rigid link): no root moment to measure")
            cq = np.zeros(nv)
            for k, w in springs:
                cq[k] += w * arm.stiffness[k] * np.cos(q[k])
            add(f"root_moment_{i}", moments[i - 1], cq)
    elif group == "drive_deflections":
        for i, (k, compliant) in enumerate(zip(arm.hub_v, arm.compliant_drives, strict=True), start=1):
            add(f"drive_deflection_{i}", q[k] if compliant else 0.0, eye[k] if compliant else np.zeros(nv))


def _kinematic_rows(arm: ArmModel, group: str, kin: pin.Data, end_J: list, end_p: list, add) -> None:
    """``add(name, y, dy/dq)`` each row of a group read from the frames (``kin`` after the joint Jacobians):
    end positions, tip position, deflections (``output_map``)."""
    nv, model = arm.nv, arm.model
    world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    if group == "end_positions":
        for i, (J, p) in enumerate(zip(end_J, end_p, strict=True), start=1):
            add(f"link{i}_end_x", p[0], J[0])
            add(f"link{i}_end_y", p[1], J[1])
    elif group == "tip_position":
        add("tip_x", end_p[-1][0], end_J[-1][0])
        add("tip_y", end_p[-1][1], end_J[-1][1])
    elif group == "deflections":
        for i, j in enumerate(_hub_joint_ids(arm), start=1):
            frame = kin.oMi[j]
            Jm = pin.getJointJacobian(model, kin, j, world).reshape(6, nv)
            R = frame.rotation[:2, :2]
            local = R.T @ (end_p[i - 1][:2] - frame.translation[:2])
            # d(R^T d) = R^T dd - omega x (R^T d), in the plane: the y row loses omega x_local
            dlocal_y = (R.T @ (end_J[i - 1][:2] - Jm[:2]))[1] - local[0] * Jm[5]
            add(f"deflection_{i}", local[1], dlocal_y)


@dataclass(frozen=True, eq=False)
class LinearModel:
    """Continuous-time linear model dy' = A dy + B du, dout = C dy + D du about an equilibrium.

    Attributes
    ----------
    A : ndarray, (n, n)
    B : ndarray, (n, N)
    C : ndarray, (p, n)
    D : ndarray, (p, N)
    state_names, input_names, output_names : tuple of str
        States ``q_<joint>`` (rad) for every URDF joint in order, then ``v_<joint>``
        (rad/s), then ``tau_f_<i>`` (N m, with friction); inputs ``tau_<i>`` (N m), the
        motor torques; outputs as ``output_map``.  A reduced model's states are modal.
    q0 : ndarray, (nv,)
        The equilibrium, rad.
    u0 : ndarray, (N,)
        The motor torques that hold it, N m.
    provenance : dict
        How the model was made: package version, arm URDF digest, disturbances, output
        groups, reduction (JSON-serializable).
    projection : ndarray, (n, n_full), optional
        For a reduced model: its states from the full model's, x = projection @ x_full
        (modal truncation sets it); None otherwise.
    configuration : dict
        The operating point (``statics.configuration_record``): ``motor_angles``, ``q``,
        ``equilibrium`` (found by the equilibrium search), ``equilibrium_residual`` (N m,
        on the joints the motors do not hold) and ``held_motors`` (all: u0 holds them).
        Empty in a file written before it was kept.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    q0: np.ndarray
    u0: np.ndarray
    provenance: dict = field(default_factory=dict)
    projection: np.ndarray | None = None
    configuration: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        n, m, p = len(self.state_names), len(self.input_names), len(self.output_names)
        for name, shape in (("A", (n, n)), ("B", (n, m)), ("C", (p, n)), ("D", (p, m))):
            x = np.asarray(getattr(self, name), dtype=float)
            if x.shape != shape:
                raise ConfigError(f"linear model {name} must have shape {shape}, got {x.shape}")
            x.setflags(write=False)
            object.__setattr__(self, name, x)
        for name in ("state_names", "input_names", "output_names"):
            object.__setattr__(self, name, tuple(getattr(self, name)))

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    def poles(self) -> np.ndarray:
        """Eigenvalues of A, 1/s, sorted by modulus."""
        lam = np.linalg.eigvals(self.A)
        return lam[np.argsort(np.abs(lam), kind="stable")]

    def oscillatory_modes(self) -> tuple[np.ndarray, np.ndarray]:
        """Natural frequencies (Hz) and damping ratios of A's underdamped eigenvalue pairs, lowest first.

        lambda = -zeta omega_n +- j omega_n sqrt(1 - zeta^2): f = |lambda| / (2 pi),
        zeta = -Re(lambda) / |lambda|.
        """
        lam = np.linalg.eigvals(self.A)
        lam = lam[lam.imag > 1e-9 * np.max(np.abs(lam))]
        lam = lam[np.argsort(np.abs(lam), kind="stable")]
        return np.abs(lam) / (2 * np.pi), -lam.real / np.abs(lam)

    def frequency_response(self, omega) -> np.ndarray:
        """G(j omega) = C (j omega I - A)^-1 B + D, (len(omega), p, N)."""
        omega = np.atleast_1d(np.asarray(omega, dtype=float))
        eye = np.eye(self.n_states)
        return np.stack([self.C @ np.linalg.solve(1j * w * eye - self.A, self.B) + self.D for w in omega])

    def to_control(self):
        """The model as a python-control ``StateSpace`` with its signal names (needs the extra)."""
        try:
            import control
        except ImportError as e:
            raise ImportError(f"LinearModel.to_control needs python-control: {CONTROL_EXTRA}") from e
        return control.ss(
            self.A, self.B, self.C, self.D,
            states=list(self.state_names), inputs=list(self.input_names), outputs=list(self.output_names),
        )  # fmt: skip

    def arrays(self) -> dict:
        """The keys of the saved file: A, B, C, D, names, q0, u0, provenance and configuration (JSON text)."""
        return {
            "A": self.A,
            "B": self.B,
            "C": self.C,
            "D": self.D,
            "state_names": np.array(self.state_names),
            "input_names": np.array(self.input_names),
            "output_names": np.array(self.output_names),
            "q0": self.q0,
            "u0": self.u0,
            "provenance": json.dumps(self.provenance),
            "configuration": json.dumps(self.configuration),
        }

    def save(self, path: str | Path) -> None:
        """Write ``.npz`` (numpy) or ``.mat`` (MATLAB, ``scipy.io.savemat``), atomically."""
        path = Path(path)
        buf = io.BytesIO()
        if path.suffix == ".npz":
            np.savez(buf, **self.arrays())
        elif path.suffix == ".mat":
            import scipy.io

            arrays = self.arrays()
            for key in ("state_names", "input_names", "output_names"):
                arrays[key] = np.array(arrays[key], dtype=object)  # a cell array of strings in MATLAB
            scipy.io.savemat(buf, arrays, oned_as="column")
        else:
            raise ConfigError(f"linear model file must end in .npz or .mat, got {path.name!r}")
        write_bytes_atomic(path, buf.getvalue())

    @classmethod
    def load(cls, path: str | Path) -> LinearModel:
        """Read a ``.npz`` written by ``save``."""
        try:
            with np.load(path) as f:
                d = {k: f[k] for k in f.files}
        except (OSError, ValueError) as e:
            raise ConfigError(f"cannot read linear model {path}: {e}") from e
        return cls(
            d["A"], d["B"], d["C"], d["D"],
            tuple(map(str, d["state_names"])), tuple(map(str, d["input_names"])), tuple(map(str, d["output_names"])),
            d["q0"], d["u0"], json.loads(str(d["provenance"])),
            configuration=json.loads(str(d["configuration"])) if "configuration" in d else {},
        )  # fmt: skip


def state_names(arm: ArmModel, *, friction: bool) -> list[str]:
    """``q_<joint>``, ``v_<joint>`` in URDF order, then ``tau_f_<i>`` with friction."""
    joints = list(arm.model.names)[1:]
    names = [f"q_{j}" for j in joints] + [f"v_{j}" for j in joints]
    return names + ([f"tau_f_{i}" for i in range(1, arm.n_motors + 1)] if friction else [])


def motor_configuration(arm: ArmModel, motor_angles) -> np.ndarray:
    """q with the motors at ``motor_angles`` (rad, (N,)) and every pseudo-joint straight."""
    theta = np.asarray(motor_angles, dtype=float)
    if theta.shape != (arm.n_motors,) or not np.all(np.isfinite(theta)):
        raise ConfigError(f"motor angles must be {arm.n_motors} finite numbers (rad), got {np.asarray(motor_angles).tolist()}")
    q = arm.neutral()
    q[arm.motor_v] = theta
    return q


def linearize(
    arm: ArmModel,
    *,
    q=None,
    disturbances: Disturbances = Disturbances(),
    outputs=DEFAULT_OUTPUTS,
    equilibrium_tol: float = EQUILIBRIUM_ATOL,
    data: pin.Data | None = None,
) -> LinearModel:
    """Linear model of the arm at rest at q (straight by default), inputs the motor torques.

    Parameters
    ----------
    arm : ArmModel
    q : array_like, (nv,), optional
        The rest configuration, rad; it must be a static equilibrium with the motors
        holding it (any q whose springs are relaxed is one without gravity:
        ``motor_configuration``; under gravity
        ``statics.static_equilibrium(arm, q0=motor_configuration(arm, angles)).q``, the
        motors locked at ``angles``).  Straight by default.
    disturbances : Disturbances
        Friction adds its states (sticking regime), cogging its motor stiffness; see
        the module docstring.  None by default.
    outputs : sequence of str
        Groups from ``OUTPUTS``; motor angles and tip position by default.
    equilibrium_tol : float
        Largest torque imbalance accepted on a joint without a motor, N m (absolute; ``EQUILIBRIUM_ATOL``).
    data : pinocchio.Data, optional
        Scratch space (``ArmModel.create_data``); a new one if omitted.

    Raises
    ------
    ValueError
        If q has the wrong shape or is not finite, an output group is unknown, or q is
        not an equilibrium (naming the joint and its imbalance).
    """
    q0 = arm.neutral() if q is None else np.array(q, dtype=float)
    if q0.shape != (arm.nv,) or not np.all(np.isfinite(q0)):
        raise ConfigError(f"q must be {arm.nv} finite joint angles (rad), got shape {q0.shape}")
    outputs = check_outputs(outputs)
    data = arm.create_data() if data is None else data
    u0, residual = holding_torques(arm, q0, disturbances=disturbances, data=data)
    worst = int(np.argmax(np.abs(residual)))
    if abs(residual[worst]) > equilibrium_tol:
        joint = arm.model.names[1 + worst]
        raise ConfigError(
            f"q is not a static equilibrium: {residual[worst]:.3g} N m unbalanced at joint {joint}; "
            "find one with flexarm_pin.model.statics.static_equilibrium (motors locked at the angles wanted), "
            "or flexarm linearize --equilibrium"
        )
    friction = disturbances.friction is not None
    v0, z0 = np.zeros(arm.nv), np.zeros(arm.n_motors)
    A, B = state_jacobian(arm, q0, v0, u0, z0, disturbances, data)
    names, _, Cq, Cv = output_map(arm, outputs, q0, v0, data)
    C = np.hstack([Cq, Cv, np.zeros((len(names), arm.n_motors if friction else 0))])
    provenance = {
        "made_by": f"flexarm_pin {__version__} linearize",
        "urdf_sha256": sha256(arm.urdf),
        "disturbances": {"friction": friction, "cogging": disturbances.cogging is not None},
        "outputs": list(outputs),
        "linearization": "Pinocchio ABA derivatives + exact spring, damper, cogging and friction derivatives",
    }
    from flexarm_pin.model.statics import configuration_record

    configuration = configuration_record(
        arm, q0, equilibrium=False, held_motors=range(1, arm.n_motors + 1), residual=float(np.max(np.abs(residual)))
    )
    return LinearModel(
        A, B, C, np.zeros((len(names), arm.n_motors)),
        tuple(state_names(arm, friction=friction)), tuple(f"tau_{i}" for i in range(1, arm.n_motors + 1)), tuple(names),
        q0, u0, provenance, configuration=configuration,
    )  # fmt: skip


def with_motor_pd(model: LinearModel, arm: ArmModel, *, kp, kd) -> LinearModel:
    """The linear model closed by the collocated PD du = -K_P dtheta - K_D dtheta' (eq. 19).

    ``model`` must have the full states of ``linearize`` (q, v, ...); kp, kd (N,) in
    N m/rad and N m s/rad.  The inputs stay: they now add to the PD's torque.
    """
    nv = arm.nv
    if model.state_names[: 2 * nv] != tuple(state_names(arm, friction=False)):
        raise ConfigError("with_motor_pd needs a model with the full joint states of linearize")
    gain = np.zeros((arm.n_motors, model.n_states))
    gain[np.arange(arm.n_motors), arm.motor_v] = np.asarray(kp, dtype=float)
    gain[np.arange(arm.n_motors), nv + arm.motor_v] = np.asarray(kd, dtype=float)
    return replace(
        model,
        A=model.A - model.B @ gain,
        provenance={**model.provenance, "closed_by": {"kp": list(map(float, kp)), "kd": list(map(float, kd))}},
    )
