"""Point resolution: a scenario dict -> everything a worker needs (``PointSpec``) and its hash.

A point's key hashes its resolved inputs (defaults filled in, the URDF and torque
table as digests of their contents) and the code (``code_fingerprint``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from flexarm_pin.config.files import (
    COGGING_KEYS,
    FRICTION_KEYS,
    STEPPING_KEYS,
    InitialSettings,
    Scenario,
    SimulationSettings,
    TrajectorySettings,
    control_from_dict,
    scenario_from_dict,
)
from flexarm_pin.config.run_inputs import scenario_prescribed, scenario_torque_table
from flexarm_pin.config.scenario import check_control_path
from flexarm_pin.control.trajectories import DEFAULT_T_F, two_link_lengths
from flexarm_pin.core.jsonio import sha256
from flexarm_pin.core.provenance import code_fingerprint
from flexarm_pin.errors import ConfigError
from flexarm_pin.model.params import ArmParams
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.studies.sweep.common import check_table, choice, digest
from flexarm_pin.studies.sweep.keys import CONTROL_KEYS, PAPER_KEYS
from flexarm_pin.studies.sweep.models import arm_model

if TYPE_CHECKING:
    from flexarm_pin.simulation.prescribed import PrescribedMotion

FORMAT = "flexarm-sweep/1"  # part of every point's hash: bump when a point's meaning changes


@dataclass(frozen=True, eq=False)
class PointSpec:
    """The resolved inputs of one point: what a worker runs, and what its hash is of.

    ``inputs`` names every input in scenario vocabulary (defaults filled in), a URDF
    file and a torque table as the SHA-256 digests of their contents; ``key`` is the
    hash of ``inputs`` and of ``code_fingerprint()``.  The other fields carry what a
    worker needs (the contents).
    """

    run: str
    inputs: dict
    arm: ArmParams | None
    urdf: str  # the arm's URDF text
    disturbances: Disturbances
    trajectory: TrajectorySettings | None
    simulation: SimulationSettings | None = None  # simulate: duration and output_dt
    integrator: dict = field(
        default_factory=dict
    )  # tol, dt, order given by the scenario (integrate.simulate's defaults otherwise)
    torque_table: tuple[np.ndarray, np.ndarray, str | None] | None = None  # simulate: (t (K,), tau (K, N), after_end)
    control: dict = field(default_factory=dict)  # kp, kd (and kd_pd, feedforward), resolved
    paper: dict = field(default_factory=dict)  # basis, degree, optimizer, max_evaluations, max_torque
    key: str = ""
    metrics: tuple[str, ...] = ()  # simulate: the study's metric strings over the run's signals (signal_metrics)
    nv: int = 0  # joints of the arm (memory sizing: a Pinocchio Data takes about 34 nv^3 bytes)
    scenario: Scenario | None = None  # simulate: the point's scenario as flexarm simulate reads it (paths absolute)
    prescribed: PrescribedMotion | None = None  # simulate: the motion of [input] motor_angles, read at resolution
    controller: str | None = None  # simulate: the study's "FILE.py:FUNCTION" (path absolute), loaded by the worker
    check: bool = False  # check the run(s) for their accuracy (``simulate(check=True)``; paper: the closed loops)


def resolve(
    run: str, scenario: dict, *, metrics: tuple[str, ...] = (), controller: str | None = None, check: bool = False
) -> PointSpec:
    """A scenario dict (paths absolute) -> PointSpec; ValueError naming the bad value.

    ``metrics`` (the study's metric strings) are part of the key when given: a point
    with other metrics is another point.  ``controller`` ("FILE.py:FUNCTION", simulate
    only) is the user's controller, as ``flexarm simulate --controller`` takes it: the
    key holds its file's SHA-256 (not that of the files it reads).  ``check`` (the study's
    ``check = true``) is part of the key when true.
    """
    from flexarm_pin.model.urdf import arm_to_urdf

    extra = frozenset({"control", "paper"} & set(scenario))
    sc = scenario_from_dict(scenario, Path("/"), extra_sections=extra)
    if isinstance(sc.arm, ArmParams):
        params, urdf = sc.arm, arm_to_urdf(sc.arm)
    else:
        params, urdf = None, sc.arm.text
    model = arm_model(urdf)  # the arm's facts (motors, joints) from its model
    control = control_from_dict(scenario.get("control", {}), model.n_motors, allowed=frozenset(CONTROL_KEYS[run]))
    inputs: dict[str, Any] = {"run": run}
    if params is not None:
        inputs["arm"] = {k: x for k, x in asdict(params).items() if k != "sensors" or x}  # no sensors: as before them
    else:
        inputs["arm"] = {"urdf_sha256": sha256(urdf)}
    inputs["disturbances"] = _disturbance_inputs(sc.disturbances)
    if run == "paper":
        spec = _resolve_paper(sc, scenario, control, inputs, urdf)
    else:
        spec = _resolve_simulate(sc, scenario, control, inputs, urdf, model)
        if controller is not None:
            from flexarm_pin.control.user_code import file_sha256, parse_spec

            path, function = parse_spec(controller)
            inputs["controller"] = {"function": function, "sha256": file_sha256(path)}
            object.__setattr__(spec, "controller", controller)
    # the inputs hold the parameters, or the digests of a given URDF and torque table; a
    # URDF generated from parameters is left out: its generator (urdf.py and the
    # templates) is part of the code fingerprint, as is everything else that runs a point
    hashed: dict[str, Any] = {"format": FORMAT, "code": code_fingerprint(), "inputs": inputs}
    if metrics:  # without them, the key of a point is the same as before metrics existed
        hashed["metrics"] = list(metrics)
    if check:  # likewise: a point checked for its accuracy has one more figure
        hashed["check"] = True
    object.__setattr__(spec, "key", digest(hashed))
    object.__setattr__(spec, "metrics", tuple(metrics))
    object.__setattr__(spec, "nv", int(model.nv))
    object.__setattr__(spec, "check", bool(check))
    return spec


def unresolved_key(run: str, scenario: dict) -> str:
    """The key of a point whose scenario does not resolve: a hash of the raw scenario and of the code."""
    return digest({"format": FORMAT, "code": code_fingerprint(), "run": run, "unresolved": scenario})


def _resolve_trajectory(sc) -> TrajectorySettings | None:
    t = sc.trajectory
    if t is None:
        return None
    t_f = DEFAULT_T_F[t.kind] if t.t_f is None else t.t_f  # TrajectorySettings checked t_f and extension
    return TrajectorySettings(kind=t.kind, t_f=float(t_f), extension=float(t.extension), elbow=t.elbow)


def _resolve_simulate(sc, scenario: dict, control: dict, inputs: dict, urdf: str, model) -> PointSpec:
    traj = _resolve_trajectory(sc)
    check_control_path(control, has_path=traj is not None)
    sim = sc.simulation
    if traj is not None and "duration" not in scenario.get("simulation", {}):
        # a task-time sweep must simulate the whole task: the duration follows the path
        assert traj.t_f is not None  # filled in by _resolve_trajectory
        sim = SimulationSettings(**{**asdict(sim), "duration": traj.t_f + traj.extension})
    sc = replace(sc, simulation=sim, trajectory=traj)
    # as run_scenario reads them: the angles checked to cover the run, the torque table beside them
    prescribed = scenario_prescribed(sc, model)
    tt = scenario_torque_table(sc, model, prescribed)
    table = None if tt is None else (tt.t, tt.tau, tt.after_end)
    if sc.torque_table is not None:
        inputs["input"] = {"torque_table_sha256": sha256(sc.torque_table.read_bytes()), "after_end": sc.after_end}
    if sc.motor_angles is not None:
        given = inputs.setdefault("input", {"after_end": sc.after_end})
        given["motor_angles_sha256"] = sha256(sc.motor_angles.read_bytes())
    if sc.initial != InitialSettings():
        inputs["initial"] = asdict(sc.initial)
    inputs["simulation"] = {"duration": sim.duration, "output_dt": sim.output_dt}
    inputs["integrator"] = integrator = _integrator(sc, scenario)
    inputs["trajectory"] = None if traj is None else asdict(traj)
    inputs["control"] = control
    params = sc.arm if isinstance(sc.arm, ArmParams) else None
    return PointSpec(
        "simulate", inputs, params, urdf, sc.disturbances, traj, sim, integrator, table, control,
        scenario=sc, prescribed=prescribed,
    )  # fmt: skip


def _integrator(sc, scenario: dict) -> dict:
    """The stepping keys the scenario gives, as in TOML (``config.stepping_from_options`` maps them)."""
    given = scenario.get("simulation", {})
    return {k: getattr(sc.simulation, k) for k in STEPPING_KEYS if k in given}


def _resolve_paper(sc, scenario: dict, control: dict, inputs: dict, urdf: str) -> PointSpec:
    from flexarm_pin.preshape.optimize import METHODS
    from flexarm_pin.preshape.shaping import BASES
    from flexarm_pin.studies.paper import DEFAULT_DEGREE, KD, KD_PD, KP

    if not isinstance(sc.arm, ArmParams):
        raise ConfigError("run = 'paper' needs arm parameters, not a URDF")
    two_link_lengths(sc.arm, where="run = 'paper'")
    traj = _resolve_trajectory(sc)
    assert traj is not None  # paper_base gives every paper study a [trajectory]
    p = check_table(scenario.get("paper", {}), PAPER_KEYS, "paper")
    paper: dict[str, Any] = {
        "basis": choice(p, "basis", "legendre", BASES, "paper"),
        "optimizer": choice(p, "optimizer", "gauss_newton", METHODS, "paper"),
        "max_torque": _max_torque(p.get("max_torque")),
    }
    for name, default, low in (("degree", DEFAULT_DEGREE[traj.kind], 0), ("max_evaluations", None, 1)):
        x = p.get(name, default)
        if x is not None and (isinstance(x, bool) or not isinstance(x, int) or x < low):
            raise ConfigError(f"paper.{name} must be an integer of at least {low}, got {x!r}")
        paper[name] = x
    for gain, paper_gains in (("kp", KP), ("kd", KD), ("kd_pd", KD_PD)):
        control.setdefault(gain, [float(g) for g in paper_gains])
    inputs["trajectory"] = {k: v for k, v in asdict(traj).items() if k != "elbow"}
    inputs["control"] = control
    inputs["paper"] = paper
    inputs["integrator"] = integrator = _integrator(sc, scenario)
    return PointSpec("paper", inputs, sc.arm, urdf, sc.disturbances, traj, integrator=integrator, control=control, paper=paper)


def _max_torque(value: Any) -> list[float] | None:
    """paper.max_torque: None or two positive torques (N m), as a list."""
    if value is None:
        return None
    from flexarm_pin.preshape.optimize import check_max_torque

    try:
        bound = check_max_torque(value, 2)
    except ValueError as e:
        raise ConfigError(f"paper.{e}") from e
    return None if bound is None else bound.tolist()


def _disturbance_inputs(d: Disturbances) -> dict:
    out: dict[str, Any] = {"friction": d.friction is not None, "cogging": d.cogging is not None}
    if d.friction is not None:
        f = asdict(d.friction)
        out.update({key: f[name] for key, name in FRICTION_KEYS.items()})
    if d.cogging is not None:
        c = asdict(d.cogging)
        out.update({key: list(c[name]) if name == "coefficients" else c[name] for key, name in COGGING_KEYS.items()})
    return out
