"""The identification's least-squares problem: coordinates z -> arm and sensors -> one run per record ->
residuals scaled by the noise level (``fitting`` fits it; the module docstring there says how).

``IdentifyProblem`` and ``IdentifyResult`` sit here, below the pre-fit, the statistics and the fit, which
all read them.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from flexarm_pin.config.run_inputs import initial_state
from flexarm_pin.control.controllers import TorqueTable
from flexarm_pin.core.jsonio import sha256
from flexarm_pin.errors import ConfigError
from flexarm_pin.identify.config import IdentifySpec, RecordInput, arm_with
from flexarm_pin.identify.records import noise_level, window_slice
from flexarm_pin.identify.sensor_model import SensorModel
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams
from flexarm_pin.preshape.optimize import IterationLog
from flexarm_pin.simulation.integrate import simulate
from flexarm_pin.simulation.prescribed import AngleTable, PrescribedMotion
from flexarm_pin.simulation.results import RunResult
from flexarm_pin.simulation.stepping import GRID_ROUNDING, Stepping

FD_STEP = 1e-6  # step of the forward differences in the coordinates z (relative for log-scale parameters)


def signal_of(run: RunResult, name: str) -> np.ndarray:
    """The simulated signal ``name`` (records' names: root_moment_<i>, tip_x, ...) of a run, (K,)."""
    if name in ("tip_x", "tip_y"):
        return run.ends[:, -1, "xy".index(name[-1])]
    if name.startswith("tip_acceleration_"):
        assert run.tip_acceleration is not None
        return run.tip_acceleration[:, "xy".index(name[-1])]
    field, i = name.rsplit("_", 1)
    values = getattr(run, field)
    if values is None and field == "drive_deflection":
        raise ConfigError(f"signal {name}: the arm has no compliant drive (drive_stiffness)")
    if int(i) > values.shape[1]:
        raise ConfigError(f"signal {name}: the arm has {values.shape[1]} motors")
    return values[:, int(i) - 1]


@dataclass(frozen=True, eq=False)
class IdentifyProblem:
    """The least-squares problem of a config: r(z) over every record's fit window (module docstring)."""

    spec: IdentifySpec
    sigma: tuple[dict[str, float], ...]  # per record: signal -> noise level (signal units)
    noise_source: dict[str, str]  # signal -> "given" | "estimated"

    @classmethod
    def from_spec(cls, spec: IdentifySpec) -> IdentifyProblem:
        sigma, source = [], {}
        for rec in spec.records:
            levels = {}
            for name in spec.sensors:
                if name not in rec.record.signals:
                    continue
                if name in spec.noise:
                    levels[name], source[name] = spec.noise[name], "given"
                    continue
                y = rec.record.signals[name][window_slice(rec.record, rec.fit_window, what="fit window")]
                level = noise_level(y)
                if not (np.isfinite(level) and level > 0):
                    raise ConfigError(
                        f"{rec.record.name}: cannot estimate the noise of {name} (noise-free or too few samples): "
                        f"give it as sensors.{name}.noise"
                    )
                levels[name], source[name] = level, "estimated"
            sigma.append(levels)
        return cls(spec, tuple(sigma), source)

    # ---------------------------------------------------------------- coordinates
    @property
    def keys(self) -> list[str]:
        return [p.key for p in self.spec.parameters]

    def _unit(self, p) -> float:
        return p.upper - p.lower

    def to_z(self, values) -> np.ndarray:
        return np.array([np.log(v) if p.log else v / self._unit(p) for p, v in zip(self.spec.parameters, values, strict=True)])

    def values(self, z) -> np.ndarray:
        """Physical values of coordinates z, (p,)."""
        return np.array([np.exp(x) if p.log else x * self._unit(p) for p, x in zip(self.spec.parameters, z, strict=True)])

    @property
    def z_start(self) -> np.ndarray:
        return self.to_z([p.start for p in self.spec.parameters])

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self.to_z([p.lower for p in self.spec.parameters]), self.to_z([p.upper for p in self.spec.parameters])

    def arm_params(self, values) -> ArmParams:
        arm_values = {k: v for k, v in zip(self.keys, values, strict=True) if k.startswith("arm.")}
        return arm_with(self.spec.start, arm_values, second_moments=self.spec.second_moments)

    def sensors(self, values) -> dict[str, SensorModel]:
        out = dict(self.spec.sensors)
        for key, v in zip(self.keys, values, strict=True):
            if key.startswith("sensors."):
                _, name, field = key.split(".")
                change: dict[str, Any] = {field: float(v)}
                out[name] = replace(out[name], **change)
        return out

    # ---------------------------------------------------------------- runs and residuals
    def runs(self, values, *, stepping: Stepping | None = None) -> list[RunResult]:
        """One run per record at physical ``values``, sampled at the record's rate up to its last window's end."""
        arm = ArmModel.from_params(self.arm_params(values))
        return [run_record(arm, rec, stepping=stepping or self.spec.stepping) for rec in self.spec.records]

    def predicted(self, values, runs: list[RunResult]) -> list[dict[str, np.ndarray]]:
        """Per record: fitted signal -> what its sensor reads of the run, (K_run,)."""
        sensors = self.sensors(values)
        out = []
        for rec, run in zip(self.spec.records, runs, strict=True):
            readings = {n: sensors[n].apply(run.t, signal_of(run, n)) for n in sensors if n in rec.record.signals}
            if rec.bias_window is not None:  # the record's bias removal, done to the model's readings as well
                sl = window_slice(rec.record, rec.bias_window, what="bias window")
                readings = {n: y - np.mean(y[sl]) for n, y in readings.items()}
            out.append(readings)
        return out

    def residual_parts(self, predicted, *, window: str = "fit") -> list[dict[str, np.ndarray]]:
        """Per record: signal -> (measured - predicted) / sigma over the window's non-NaN samples."""
        out = []
        for rec, sigma, pred in zip(self.spec.records, self.sigma, predicted, strict=True):
            w = rec.fit_window if window == "fit" else rec.validation_window
            parts = {}
            if w is not None:
                sl = window_slice(rec.record, w, what=f"{window} window")
                for name, y in pred.items():
                    measured = rec.record.signals[name][sl]
                    keep = np.isfinite(measured)
                    parts[name] = (measured[keep] - y[sl][keep]) / sigma[name]
            out.append(parts)
        return out

    def residuals_at(self, values) -> np.ndarray:
        parts = self.residual_parts(self.predicted(values, self.runs(values)))
        return np.concatenate([r for rec in parts for r in rec.values()])

    @property
    def n_residuals(self) -> int:
        n = 0
        for rec in self.spec.records:
            sl = window_slice(rec.record, rec.fit_window, what="fit window")
            n += sum(int(np.isfinite(rec.record.signals[s][sl]).sum()) for s in self.spec.sensors if s in rec.record.signals)
        return n

    # the optimizer's protocol (optimize.ResidualProblem)
    def workspace(self) -> None:
        return None  # every evaluation builds its own arm: the parameters change it

    def evaluate(self, workspace: None, z) -> np.ndarray:
        return self.residuals_at(self.values(np.asarray(z, dtype=float)))

    def fd_steps(self) -> np.ndarray:
        return np.full(len(self.spec.parameters), FD_STEP)

    def fingerprint(self) -> str:
        parts: list[str | bytes] = [self.spec.source, json.dumps([self.keys, repr(self.spec.start), repr(self.spec.stepping)])]
        for rec in self.spec.records:
            parts.append(rec.record.t.tobytes())
            for name in sorted(rec.record.signals):
                parts.append(name.encode() + np.ascontiguousarray(rec.record.signals[name]).tobytes())
        return sha256(*parts)


def run_record(arm: ArmModel, rec: RecordInput, *, stepping: Stepping) -> RunResult:
    """The run of ``arm`` under a record's inputs, from its first sample (t = 0 of the run) to its last window's end.

    With a ``bias_window`` the record's fitted signals had their mean over it removed: ``predicted``
    removes the model readings' mean over the same window, so that any signal (a tip position, a
    root moment under gravity) compares like with like.

    Motor angles are prescribed (a C2 spline through them); torques are applied as a table.
    The arm starts at rest, at its static equilibrium under gravity if it has any.
    """
    r = rec.record
    dt = 1.0 / r.rate_hz
    t_end = max(w[1] for w in rec.windows)
    k_end = min(int(np.ceil((t_end - r.t[0]) * r.rate_hz - GRID_ROUNDING)), len(r.t) - 1)
    t = r.t - r.t[0]
    prescribed = controller = None
    if rec.inputs == "motor_angles":
        assert r.motor_angles is not None
        prescribed = PrescribedMotion(tuple(range(arm.n_motors)), AngleTable(t, r.motor_angles))
    else:
        assert r.torques is not None
        controller = TorqueTable(t, r.torques)
    q0, v0 = initial_state(arm, equilibrium=arm.has_gravity, prescribed=prescribed, controller=controller)
    run = simulate(arm, controller, duration=k_end * dt, output_dt=dt, stepping=stepping, q0=q0, v0=v0, prescribed=prescribed)
    if len(run.t) != k_end + 1:
        raise RuntimeError(f"the run of {r.name} has {len(run.t)} samples, expected {k_end + 1}")
    return run


@dataclass(frozen=True, eq=False)
class IdentifyResult:
    """A fit: values, statistics, the runs at the start and at the fit, and how the optimizer fared."""

    keys: tuple[str, ...]
    start: np.ndarray  # (p,), physical values the fit started from (after the pre-fit)
    nominal: np.ndarray  # (p,), the config's start values (before the pre-fit)
    values: np.ndarray  # (p,), fitted
    z: np.ndarray  # (p,), fitted coordinates
    jacobian: np.ndarray  # (m, p), dr/dz at the fit
    cost: float  # |r|^2 at the fit
    cost_start: float
    status: str  # "converged" | "max_evaluations"
    message: str
    nfev: int  # simulations of every record (Jacobian columns included) / records
    n_iterations: int
    wall_time_s: float
    prefit: dict
    log: tuple[IterationLog, ...]
