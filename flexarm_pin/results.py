"""Results of one run: time-first arrays plus what is needed to replay it alone (sixth stage).

``integrate.simulate`` and ``reference.simulate_reference`` both return a ``RunResult``;
plotting, replay and summaries take one; they never simulate.  Saved as npz with
the keys of docs/formats.md (``t``, ``q``, ``v``, ``tau`` (the commanded motor torques
``u``), ``ends``, optionally ``ends_desired``) plus ``z`` (friction torques), any
measured signal the run holds, ``urdf`` (the arm's URDF text) and ``meta`` (JSON:
status, step count, reach, timings, the parameters used and ``provenance``: versions,
code fingerprint, command line, time, integrator settings).  The signals a lab measures
(``sensors``) are in every run of the integrators: ``drive_torque``, ``root_moment``,
``deflection``, ``tip_acceleration``, beside the joint accelerations ``a``.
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

from .fileio import write_bytes_atomic
from .model import ArmModel
from .provenance import provenance
from .sensors import kinematic_signals, root_moment

SIGNALS = ("drive_torque", "root_moment", "deflection", "tip_acceleration")  # sensors' signals
IN_MEMORY = ("step_times", "a")  # array fields not saved: the integrator's steps, the joint accelerations
NPZ_KEYS = {"u": "tau"}  # field -> npz key where they differ (CONTRACT.md names the motor torques tau)
RECORD_FIELDS = (
    "status",
    "n_steps",
    "wall_time_s",
    "reach",
)  # scalar fields kept in the npz's meta
INTEGRATOR_KEYS = ("method", "stepping", "tol", "max_dt", "dt", "order", "rtol", "atol")  # meta keys: how a run was stepped


@dataclass(frozen=True, eq=False)
class RunResult:
    """One simulated run; arrays are time-first, K samples, N motors.

    Any further optional array field (a measured signal, (K, ...)) is saved and
    loaded under its own name.
    """

    t: np.ndarray  # (K,), s
    q: np.ndarray  # (K, nv), rad, relative joint angles in URDF joint order
    v: np.ndarray  # (K, nv), rad/s
    z: np.ndarray  # (K, N), N m, motor friction torques tau_f (eq. 14)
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
        ``desired`` is a ``trajectories.TipPath`` (its ``ends_desired`` at
        ``t``), or None; ``data`` is scratch space (``ArmModel.create_data``); further
        keyword arguments are fields (``status``, ``n_steps``, ``meta``, ...).  ``meta``
        gets the run's ``provenance``, with the integrator settings it holds.
        """
        from .trajectories import ends_desired

        meta = dict(fields.pop("meta", {}))
        meta["provenance"] = provenance(integrator={k: meta[k] for k in INTEGRATOR_KEYS if k in meta})
        data = arm.create_data() if data is None else data
        deflection, tip_acceleration = (None, None) if a is None or not signals else kinematic_signals(arm, q, v, a, data)

        return cls(
            t=t,
            q=q,
            v=v,
            z=z,
            u=u,
            ends=arm.ends_trajectory(q, data),
            urdf=arm.urdf,
            reach=arm.reach,
            ends_desired=None if desired is None else ends_desired(desired, t),
            meta=meta,
            a=a,
            drive_torque=u,
            root_moment=root_moment(arm, q),
            deflection=deflection,
            tip_acceleration=tip_acceleration,
            **fields,
        )

    def with_signals(self, arm: ArmModel, data: pin.Data | None = None) -> RunResult:
        """The run with ``deflection`` and ``tip_acceleration`` from its ``a`` (of ``arm``, the run's arm),
        as ``from_samples`` computes them; itself if it has them or has no ``a``."""
        if self.a is None or (self.deflection is not None and self.tip_acceleration is not None):
            return self
        if arm.urdf != self.urdf:
            raise ValueError("arm is not the run's arm (their URDFs differ)")
        deflection, tip_acceleration = kinematic_signals(arm, self.q, self.v, self.a, data)
        return self.replace(deflection=deflection, tip_acceleration=tip_acceleration)

    @property
    def tip(self) -> np.ndarray:
        """(x, y) of the tip, (K, 2), m."""
        return self.ends[:, -1]

    @property
    def tip_error(self) -> np.ndarray:
        """|tip - tip_desired|, (K,), m."""
        if self.ends_desired is None:
            raise ValueError("this run has no desired path")
        return np.linalg.norm(self.ends[:, -1] - self.ends_desired[:, -1], axis=-1)

    def relative_tip_error(self) -> np.ndarray:
        """|tip - tip_desired| / reach, (K,): the straight arm's reach, whatever the initial state."""
        return self.tip_error / self.reach

    def replace(self, **changes) -> RunResult:
        """A copy with some fields changed (e.g. ``meta``)."""
        return dataclasses.replace(self, **changes)

    def save(self, path: str | Path) -> None:
        """Write an npz atomically: a failed write leaves no partial file."""
        arrays: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            x = getattr(self, f.name)
            if f.name not in IN_MEMORY and isinstance(x, np.ndarray):
                # a signal a link does not have (the root moment of a rigid link) is NaN throughout
                absent = np.all(np.isnan(x), axis=0) if f.name in SIGNALS else False
                if not np.all(np.isfinite(x) | absent):
                    raise ValueError(f"refusing to save non-finite {f.name}")
                arrays[NPZ_KEYS.get(f.name, f.name)] = x
        arrays["urdf"] = np.array(self.urdf)
        record = {name: getattr(self, name) for name in RECORD_FIELDS}
        arrays["meta"] = np.array(json.dumps({**self.meta, **record}, sort_keys=True, default=_json_default))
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
            raise ValueError(f"cannot read run file {path}: {e}") from e
        missing = {"t", "q", "v", "tau", "ends", "urdf"} - d.keys()
        if missing:
            raise ValueError(f"run file {path} lacks {', '.join(sorted(missing))}")
        meta = json.loads(str(d.pop("meta"))) if "meta" in d else {}
        record = {name: meta.pop(name) for name in RECORD_FIELDS if name in meta}
        if "steps" in meta and "n_steps" not in record:  # files written before n_steps had its name
            record["n_steps"] = meta.pop("steps")
        urdf = str(d.pop("urdf"))
        if "reach" not in record:
            record["reach"] = ArmModel.from_urdf(urdf).reach
        arrays = {f.name: d[NPZ_KEYS.get(f.name, f.name)] for f in dataclasses.fields(cls) if NPZ_KEYS.get(f.name, f.name) in d}
        arrays.setdefault("z", np.zeros((len(d["t"]), d["tau"].shape[1])))
        return cls(**arrays, urdf=urdf, **record, meta=meta)


def _json_default(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    raise TypeError(f"cannot record {type(x).__name__} in run metadata")
