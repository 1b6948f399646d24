"""Results of one run: time-first arrays plus what is needed to replay it alone (sixth stage).

``integrate.simulate`` and ``reference.simulate_reference`` both return a ``RunResult``;
plotting, replay and summaries take one; they never simulate.  Saved as npz with
the keys of docs/formats.md (``t``, ``q``, ``v``, ``tau`` (the commanded motor torques
``u``), ``ends``, optionally ``ends_desired``) plus ``z`` (friction torques), any
measured signal the run holds, ``urdf`` (the arm's URDF text) and ``meta`` (JSON:
status, step count, reach, timings, the save mode, the parameters used and ``provenance``:
versions, code fingerprint, command line, time, integrator settings).  The signals a lab
measures (``sensors``) are in every run of the integrators: ``drive_torque``, ``root_moment``,
``deflection``, ``tip_acceleration`` (and ``drive_deflection`` on an arm with a compliant drive),
beside the joint accelerations ``a``, and the readings
of the arm's named instruments (``instruments``, an arm file's ``[sensors]``) in ``sensors``,
saved in every save mode as ``sensor_<name>``, their units in ``meta["units"]`` and an
accelerometer's axes in ``meta["sensor_axes"]``.

A run is saved whole (``save_mode`` "all", the default) or without every joint (``SAVE_MODES``):
"ends" keeps the motors' angles, rates and friction torques (``theta``, ``dtheta``, ``z``)
instead of ``q`` and ``v``; "signals" keeps neither.  A run loaded from such a file has ``q``
and ``v`` None; what needs them says so (``joint_states``).
"""

from __future__ import annotations

import dataclasses
import io
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from flexarm_pin.core.fileio import write_bytes_atomic
from flexarm_pin.core.jsonio import json_default
from flexarm_pin.core.provenance import provenance
from flexarm_pin.errors import ConfigError
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.sensors import axes_labels, instrument_signals, kinematic_signals, root_moment, units

SIGNALS = ("drive_torque", "root_moment", "deflection", "tip_acceleration", "drive_deflection")  # sensors' signals
# What a run file keeps (``RunResult.save``): every mode keeps t, tau, ends, ends_desired, the
# SIGNALS, urdf and meta; "all" adds q, v, z (every joint); "ends" adds theta, dtheta, z (the motors)
SAVE_MODES = ("all", "ends", "signals")  # each keeps a subset of what the one before keeps
KEPT = {"all": ("q", "v", "z"), "ends": ("theta", "dtheta", "z"), "signals": ()}  # beyond what every mode keeps
JOINT_FIELDS = ("q", "v", "z", "theta", "dtheta")  # the fields a save mode keeps or leaves out
IN_MEMORY = ("step_times", "a")  # array fields not saved: the integrator's steps, the joint accelerations
NPZ_KEYS = {"u": "tau"}  # field -> npz key where they differ (CONTRACT.md names the motor torques tau)
RECORD_FIELDS = (
    "status",
    "n_steps",
    "wall_time_s",
    "reach",
    "save_mode",
)  # scalar fields kept in the npz's meta
# a run's meta keys that say how it was stepped (``integrate.resolved_stepping``, the reference's rtol and atol);
# not the [simulation] TOML keys that choose the stepping (``config.STEPPING_KEYS``)
STEPPING_META_KEYS = ("method", "stepping", "tol", "max_dt", "dt", "order", "rtol", "atol")


@dataclass(frozen=True, eq=False)
class RunResult:
    """One simulated run; arrays are time-first, K samples, N motors.

    Any further optional array field (a measured signal, (K, ...)) is saved and
    loaded under its own name.
    """

    t: np.ndarray  # (K,), s
    q: np.ndarray | None  # (K, nv), rad, relative joint angles in URDF joint order; None if saved without them
    v: np.ndarray | None  # (K, nv), rad/s; None as q
    z: np.ndarray | None  # (K, N), N m, motor friction torques tau_f (eq. 14); None if saved with "signals"
    u: np.ndarray  # (K, N), N m, commanded motor torques (before friction and cogging); npz key "tau"
    ends: np.ndarray  # (K, N, 2), m, (x, y) of every link's end
    urdf: str  # the arm's URDF text
    reach: float  # m, base-to-tip distance of the straight arm: the scale of relative errors
    ends_desired: np.ndarray | None = None  # (K, N, 2), m
    status: str = "ok"  # "ok", "interrupted" (Ctrl-C) or "stalled" (integrate.SimulationStalled): the samples so far kept
    n_steps: int = 0  # accepted integration steps
    wall_time_s: float = 0.0  # s, of the integration
    step_times: np.ndarray | None = None  # (n_steps,), s, ends of the accepted steps (fast path only)
    meta: dict = field(default_factory=dict)  # integrator details and the parameters used (JSON-able)
    a: np.ndarray | None = None  # (K, nv), rad/s^2, joint accelerations (not saved)
    drive_torque: np.ndarray | None = None  # (K, N), N m, motor torques applied: commanded, or a prescribed drive's
    root_moment: np.ndarray | None = None  # (K, N), N m, bending moment at each link's root; NaN for a rigid link
    deflection: np.ndarray | None = None  # (K, N), m, each link end off its hub's line, positive to the left
    tip_acceleration: np.ndarray | None = None  # (K, 2), m/s^2, world frame
    drive_deflection: np.ndarray | None = (
        None  # (K, N), rad, compliant drives' twist (hub - rotor), 0 for a rigid one; None: none compliant
    )
    save_mode: str = "all"  # what the run's file keeps, SAVE_MODES: "all" (every joint), "ends" or "signals"
    theta: np.ndarray | None = None  # (K, N), rad, motor angles, in place of q in a run saved with "ends"
    dtheta: np.ndarray | None = None  # (K, N), rad/s, motor rates, in place of v in a run saved with "ends"
    sensors: dict[str, np.ndarray] = field(default_factory=dict)  # the arm's named instruments: name -> (K,) or (K, n_axes)

    @classmethod
    def from_samples(
        cls,
        arm: ArmModel,
        t: np.ndarray,
        q: np.ndarray,
        v: np.ndarray,
        z: np.ndarray,
        u: np.ndarray,
        *,
        a: np.ndarray | None = None,
        desired=None,
        data: pin.Data | None = None,
        signals: bool = True,
        **fields,
    ) -> RunResult:
        """A run of ``arm`` from its samples; link ends and the lab signals (``sensors``) by the
        model's kinematics.

        ``a`` (K, nv) are the joint accelerations (without them, or with ``signals`` False:
        no deflection and tip acceleration, which ``with_signals`` adds later from ``a``);
        ``desired`` is a ``trajectories.TipPath`` (its ``ends_desired(t)`` at
        ``t``), or None; ``data`` is scratch space (``ArmModel.create_data``); further
        keyword arguments are fields (``status``, ``n_steps``, ``meta``, ...).  ``meta``
        gets the run's ``provenance``, with the integrator settings it holds.
        """
        meta = dict(fields.pop("meta", {}))
        meta["provenance"] = provenance(integrator={k: meta[k] for k in STEPPING_META_KEYS if k in meta})
        data = arm.create_data() if data is None else data
        deflection, tip_acceleration = (None, None) if a is None or not signals else kinematic_signals(arm, q, v, a, data)
        sensors = {} if a is None or not signals else instrument_signals(arm, q, v, a, data)
        if sensors:
            meta["units"] = {**meta.get("units", {}), **units(arm)}
            meta["sensor_axes"] = axes_labels(arm)

        return cls(
            t=t,
            q=q,
            v=v,
            z=z,
            u=u,
            ends=arm.ends_trajectory(q, data),
            urdf=arm.urdf,
            reach=arm.reach,
            ends_desired=None if desired is None else desired.ends_desired(t),
            meta=meta,
            a=a,
            drive_torque=u,
            root_moment=root_moment(arm, q),
            deflection=deflection,
            tip_acceleration=tip_acceleration,
            drive_deflection=arm.drive_deflection(q) if np.any(arm.compliant_drives) else None,
            sensors=sensors,
            **fields,
        )

    def with_signals(self, arm: ArmModel, data: pin.Data | None = None) -> RunResult:
        """The run with ``deflection``, ``tip_acceleration`` and the instruments' ``sensors`` from its ``a``
        (of ``arm``, the run's arm), as ``from_samples`` computes them; itself if it has them or has no ``a``."""
        instruments = bool(arm.instruments) and not self.sensors
        if self.a is None or (self.deflection is not None and self.tip_acceleration is not None and not instruments):
            return self
        if arm.urdf != self.urdf:
            raise ConfigError("arm is not the run's arm (their URDFs differ)")
        q, v = self.joint_states("the deflection and tip acceleration")
        deflection, tip_acceleration = kinematic_signals(arm, q, v, self.a, data)
        sensors = instrument_signals(arm, q, v, self.a, data)
        meta = {**self.meta, "units": {**self.meta.get("units", {}), **units(arm)}, "sensor_axes": axes_labels(arm)}
        if not sensors:
            meta = self.meta
        return self.replace(deflection=deflection, tip_acceleration=tip_acceleration, sensors=sensors, meta=meta)

    @property
    def tip(self) -> np.ndarray:
        """(x, y) of the tip, (K, 2), m."""
        return self.ends[:, -1]

    @property
    def tip_error(self) -> np.ndarray:
        """|tip - tip_desired|, (K,), m."""
        if self.ends_desired is None:
            raise ConfigError("this run has no desired path")
        return np.linalg.norm(self.ends[:, -1] - self.ends_desired[:, -1], axis=-1)

    def relative_tip_error(self) -> np.ndarray:
        """|tip - tip_desired| / reach, (K,): the straight arm's reach, whatever the initial state."""
        return self.tip_error / self.reach

    def replace(self, **changes) -> RunResult:
        """A copy with some fields changed (e.g. ``meta``)."""
        return dataclasses.replace(self, **changes)

    def joint_states(self, what: str) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) (K, nv) of every joint, or a ValueError saying that ``what`` (e.g. "the replay")
        needs them and how to get a run that has them."""
        if self.q is None or self.v is None:
            raise ConfigError(
                f'{what} needs every joint\'s angle, and this run was saved with save = "{self.save_mode}": '
                'simulate it again with [simulation] save = "all" (the default)'
            )
        return self.q, self.v

    def motor_states(self, arm: ArmModel) -> tuple[np.ndarray, np.ndarray] | None:
        """Motor angles and rates (K, N), rad and rad/s, of the run of ``arm``; None if saved with "signals"."""
        if self.q is not None and self.v is not None:
            return self.q[:, arm.motor_v], self.v[:, arm.motor_v]
        if self.theta is not None and self.dtheta is not None:
            return self.theta, self.dtheta
        return None

    def reduced(self, mode: str) -> RunResult:
        """The run as a file of save mode ``mode`` keeps it (``SAVE_MODES``); the modes only drop arrays."""
        if mode not in SAVE_MODES:
            raise ConfigError(f"save mode must be one of {', '.join(repr(m) for m in SAVE_MODES)}, got {mode!r}")
        if mode == self.save_mode:
            return self
        if SAVE_MODES.index(mode) < SAVE_MODES.index(self.save_mode):
            lacks = f'a run saved with save = "{self.save_mode}" cannot be saved with "{mode}": it lacks what that keeps'
            raise ConfigError(lacks)
        kept = dict.fromkeys(JOINT_FIELDS)
        if mode == "ends":
            states = self.motor_states(ArmModel.from_urdf(self.urdf))
            assert states is not None  # a run of mode "all" has q and v
            kept.update(theta=states[0], dtheta=states[1], z=self.z)
        return self.replace(**kept, save_mode=mode)

    def save(self, path: str | Path, *, mode: str | None = None) -> None:
        """Write an npz atomically: a failed write leaves no partial file.

        ``mode`` (``SAVE_MODES``; default the run's own ``save_mode``) chooses what the file
        keeps: "all" every joint, "ends" the motors and the link ends, "signals" the link ends
        and the signals (module docstring); ``meta["save_mode"]`` records it.
        """
        run = self.reduced(self.save_mode if mode is None else mode)
        if run is not self:
            return run.save(path)
        arrays: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            x = getattr(self, f.name)
            if f.name not in IN_MEMORY and isinstance(x, np.ndarray):
                # a signal a link does not have (the root moment of a rigid link) is NaN throughout
                absent = np.all(np.isnan(x), axis=0) if f.name in SIGNALS else False
                if not np.all(np.isfinite(x) | absent):
                    raise ConfigError(f"refusing to save non-finite {f.name}")
                arrays[NPZ_KEYS.get(f.name, f.name)] = x
        for name, x in self.sensors.items():  # a strain gauge reads NaN nowhere; every reading must be finite
            if not np.all(np.isfinite(x)):
                raise ConfigError(f"refusing to save non-finite sensor_{name}")
            arrays[f"sensor_{name}"] = x
        arrays["urdf"] = np.array(self.urdf)
        record = {name: getattr(self, name) for name in RECORD_FIELDS}
        arrays["meta"] = np.array(json.dumps({**self.meta, **record}, sort_keys=True, default=json_default))
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        write_bytes_atomic(Path(path), buf.getvalue())

    @classmethod
    def load(cls, path: str | Path) -> RunResult:
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as f:
                d = {k: f[k] for k in f.files}
        except (OSError, ValueError) as e:
            raise ConfigError(f"cannot read run file {path}: {e}") from e
        meta = json.loads(str(d.pop("meta"))) if "meta" in d else {}
        mode = meta.get("save_mode", "all")  # files written before save modes hold every joint
        if mode not in SAVE_MODES:
            raise ConfigError(f"run file {path} has an unknown save_mode {mode!r} (known: {', '.join(SAVE_MODES)})")
        optional = {"z"} if mode == "all" else set()  # files written before z was saved hold every joint
        missing = ({"t", "tau", "ends", "urdf"} | set(KEPT[mode])) - optional - d.keys()
        if missing:
            raise ConfigError(f"run file {path} (save_mode {mode}) lacks {', '.join(sorted(missing))}")
        record = {name: meta.pop(name) for name in RECORD_FIELDS if name in meta}
        if "steps" in meta and "n_steps" not in record:  # files written before n_steps had its name
            record["n_steps"] = meta.pop("steps")
        urdf = str(d.pop("urdf"))
        if "reach" not in record:
            record["reach"] = ArmModel.from_urdf(urdf).reach
        arrays = {f.name: d[NPZ_KEYS.get(f.name, f.name)] for f in dataclasses.fields(cls) if NPZ_KEYS.get(f.name, f.name) in d}
        for name in ("q", "v", "z"):
            arrays.setdefault(name, None)
        if mode != "signals" and arrays["z"] is None:  # files written before z was saved: no friction
            arrays["z"] = np.zeros((len(d["t"]), d["tau"].shape[1]))
        sensors = {k.removeprefix("sensor_"): d[k] for k in d if k.startswith("sensor_")}
        return cls(**arrays, urdf=urdf, **record, meta=meta, sensors=sensors)
