"""The identification's least-squares problem: coordinates z -> arm and sensors -> one run per record ->
residuals scaled by the noise level (``fitting`` fits it; the module docstring there says how).

``IdentifyProblem`` and ``IdentifyResult`` sit here, below the pre-fit, the statistics and the fit, which
all read them.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Any

import numpy as np

from flexarm_pin.config.run_inputs import initial_state
from flexarm_pin.control.controllers import TorqueTable
from flexarm_pin.core.jsonio import sha256
from flexarm_pin.errors import ConfigError
from flexarm_pin.identify.config import IdentifySpec, RecordInput
from flexarm_pin.identify.parameters import arm_with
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


def signal_of(run: RunResult, name: str, *, motor_v: np.ndarray | None = None) -> np.ndarray:
    """The simulated signal ``name`` (records' names: root_moment_<i>, tip_x, sensor_<name>, ...) of a run, (K,).

    ``tip_angle_<i>``, link i's end slope relative to its hub (rad: the sum of its pseudo-joint
    angles), needs the arm's ``motor_v``; ``sensor_<name>`` is a named instrument's reading
    (``sensor_<name>_<axis>`` one axis of an accelerometer).
    """
    if name in ("tip_x", "tip_y"):
        return run.ends[:, -1, "xy".index(name[-1])]
    if name.startswith("tip_acceleration_"):
        assert run.tip_acceleration is not None
        return run.tip_acceleration[:, "xy".index(name[-1])]
    if name.startswith("sensor_"):
        return _instrument_reading(run, name)
    field, i = name.rsplit("_", 1)
    if field == "tip_angle":
        if motor_v is None or run.q is None:
            raise ValueError(f"signal {name}: needs the run's joint angles and the arm's motor indices")
        if int(i) > len(motor_v):
            raise ConfigError(f"signal {name}: the arm has {len(motor_v)} links")
        starts = [int(v) for v in motor_v] + [run.q.shape[1]]
        return run.q[:, starts[int(i) - 1] + 1 : starts[int(i)]].sum(axis=1)
    values = getattr(run, field)
    if values is None and field == "drive_deflection":
        raise ConfigError(f"signal {name}: the arm has no compliant drive (drive_stiffness)")
    if int(i) > values.shape[1]:
        raise ConfigError(f"signal {name}: the arm has {values.shape[1]} motors")
    return values[:, int(i) - 1]


def _instrument_reading(run: RunResult, name: str) -> np.ndarray:
    key = name[len("sensor_") :]
    if key in run.sensors and run.sensors[key].ndim == 1:
        return run.sensors[key]
    base, _, axis = key.rpartition("_")
    axes = run.meta.get("sensor_axes", {}).get(f"sensor_{base}", ["x", "y"])
    if base in run.sensors and run.sensors[base].ndim == 2 and axis in axes:
        return run.sensors[base][:, axes.index(axis)]
    raise ConfigError(
        f"signal {name}: the arm has no such instrument reading (its [sensors]: {', '.join(sorted(run.sensors)) or 'none'}; "
        "an accelerometer's axis is sensor_<name>_x or _y)"
    )


@dataclass(frozen=True, eq=False)
class IdentifyProblem:
    """The least-squares problem of a config: r(z) over every record's fit window (module docstring)."""

    spec: IdentifySpec
    sigma: tuple[dict[str, float], ...]  # per record: signal -> noise level (signal units)
    noise_source: dict[str, str]  # signal -> its records' sources (``record_noise``), joined by ", " where they differ
    noise_sources: tuple[dict[str, str], ...] = ()  # per record: signal -> "given" | "bias window" | "fourth differences"

    @classmethod
    def from_spec(cls, spec: IdentifySpec) -> IdentifyProblem:
        sigma, sources = [], []
        for rec in spec.records:
            levels, source = {}, {}
            for name in spec.sensors:
                if name in rec.record.signals:
                    levels[name], source[name] = record_noise(spec, rec, name)
            sigma.append(levels)
            sources.append(source)
        labels: dict[str, list[str]] = {}
        for source in sources:
            for name, label in source.items():
                if label not in labels.setdefault(name, []):
                    labels[name].append(label)
        return cls(spec, tuple(sigma), {k: ", ".join(v) for k, v in labels.items()}, tuple(sources))

    @cached_property
    def motor_v(self) -> np.ndarray:
        """The arm's motor indices in v (the fitted values never change the joints: segments are not fitted)."""
        return ArmModel.from_params(self.spec.start).motor_v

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
    def runs(self, values, *, stepping: Stepping | None = None, through: str = "fit") -> list[RunResult | None]:
        """One run per record at physical ``values``, sampled at the record's rate.

        ``through = "fit"``: what the fit simulates, each fitted record to its fit window's end, a
        held-out one not at all (None); ``"end"``: every record to its last window's end (once, after the fit).
        """
        arm = ArmModel.from_params(self.arm_params(values))
        stepping = stepping or self.spec.stepping
        out: list[RunResult | None] = []
        for rec in self.spec.records:
            t_end = rec.fit_end if through == "fit" else rec.end
            out.append(None if t_end is None else run_record(arm, rec, stepping=stepping, t_end=t_end))
        return out

    def predicted(self, values, runs: list[RunResult | None]) -> list[dict[str, np.ndarray]]:
        """Per record: fitted signal -> what its sensor reads of the run, (K_run,); {} for a record not run."""
        sensors = self.sensors(values)
        out: list[dict[str, np.ndarray]] = []
        for rec, run in zip(self.spec.records, runs, strict=True):
            if run is None:
                out.append({})
                continue
            readings = {
                n: sensors[n].apply(run.t, signal_of(run, n, motor_v=self.motor_v)) for n in sensors if n in rec.record.signals
            }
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
        return self.residuals_of(values, self.runs(values))

    def residuals_of(self, values, runs: list[RunResult | None]) -> np.ndarray:
        """r, (n_residuals,): the sensor models at ``values`` applied to ``runs`` (the fit's, ``runs(values)``), flat."""
        parts = self.residual_parts(self.predicted(values, runs))
        return np.concatenate([r for rec in parts for r in rec.values()])

    @property
    def n_residuals(self) -> int:
        n = 0
        for rec in self.spec.records:
            if rec.fit_window is None:
                continue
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


MIN_NOISE_SAMPLES = 10  # a bias window with fewer valid samples of a signal gives no noise level


def record_noise(spec: IdentifySpec, rec: RecordInput, name: str) -> tuple[float, str]:
    """The noise level (signal units) of signal ``name`` in a record, and where it comes from.

    In this order: ``sensors.<name>.noise`` ("given"); the standard deviation of the measured signal
    over the record's bias window, at rest ("bias window"), when it lies inside the fit window and
    holds MIN_NOISE_SAMPLES; the fourth differences over the fit window ("fourth differences",
    ``noise_level``), only for a signal neither its sensor nor its record says is ``filtered``: a
    filter the noise passed through makes it smooth, and the estimate meaningless.  A held-out
    record's noise (reported, never fitted) is estimated alike over its validation window.
    """
    if name in spec.noise:
        return spec.noise[name], "given"
    y = rec.record.signals[name]
    window = rec.fit_window or rec.validation_window
    assert window is not None  # config: a held-out record has a validation window
    if rec.bias_window is not None and rec.bias_window[0] >= window[0] - 1e-12 and rec.bias_window[1] <= window[1] + 1e-12:
        at_rest = y[window_slice(rec.record, rec.bias_window, what="bias window")]
        at_rest = at_rest[np.isfinite(at_rest)]
        if at_rest.size >= MIN_NOISE_SAMPLES and np.std(at_rest) > 0:
            return float(np.std(at_rest, ddof=1)), "bias window"
    if name in spec.filtered or rec.filtered:
        said = f"sensors.{name}.filtered" if name in spec.filtered else f"record {rec.record.name}: filtered"
        raise ConfigError(
            f"{rec.record.name}: cannot estimate the noise of {name}, a filtered signal ({said}): fourth differences "
            f"hold for white noise only; give sensors.{name}.noise or a bias_window at rest inside the fit window"
        )
    level = noise_level(y[window_slice(rec.record, window, what="fit window")])
    if not (np.isfinite(level) and level > 0):
        raise ConfigError(
            f"{rec.record.name}: cannot estimate the noise of {name} (noise-free or too few samples): "
            f"give it as sensors.{name}.noise"
        )
    return level, "fourth differences"


def run_record(arm: ArmModel, rec: RecordInput, *, stepping: Stepping, t_end: float | None = None) -> RunResult:
    """The run of ``arm`` under a record's inputs, from its first sample (t = 0 of the run) to ``t_end``.

    ``t_end`` (s, record time; default: the record's last window's end) is rounded up to the
    record's next sample.

    With a ``bias_window`` the record's fitted signals had their mean over it removed: ``predicted``
    removes the model readings' mean over the same window, so that any signal (a tip position, a
    root moment under gravity) compares like with like.

    Motor angles are prescribed (a C2 spline through them); torques are applied as a table.
    The arm starts at rest, at its static equilibrium under gravity if it has any.
    """
    r = rec.record
    dt = 1.0 / r.rate_hz
    t_end = rec.end if t_end is None else t_end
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
    status: str  # "converged" | "max_iterations"
    message: str
    nfev: int  # simulations of each fitted record (Jacobian columns included)
    n_iterations: int
    wall_time_s: float
    prefit: dict
    log: tuple[IterationLog, ...]
    n_jacobians: int = 0  # Jacobians computed in this run (each: one simulation per arm parameter and fitted record)
