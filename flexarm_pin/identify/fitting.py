"""Identification: fit arm and sensor parameters to measured records (least squares over simulated runs).

identify config (``identify_config``) -> IdentifyProblem: coordinates z -> arm, sensors -> one run per
record (its measured motor angles prescribed, or its torques applied) -> sensor models -> residuals
-> scipy ``least_squares`` (``optimize``'s evaluator: parallel Jacobian, checkpoint) -> ``IdentifyResult``

Residuals: r = (measured - sensor(simulated)) / sigma per sample, over every record's fit window,
samples where the measurement is NaN left out.  sigma, per record and signal, is the noise level
(``record_noise``): the one the config gives, the spread over a bias window at rest, or, for an
unfiltered signal, the fourth differences of the fit window's samples (``statistics.noise_level``).
The fit's runs stop at each record's fit window's end; held-out records (role "validation") and
the validation windows are simulated after the fit (``runs(..., through="end")``).  Coordinates: ln(value) for positive
parameters, value / (upper - lower) for the others, bounds mapped alike.  The fit's runs take
fixed steps (a smooth cost for the finite-difference Jacobian); ``discretization_check`` reruns the
fitted arm with tight adaptive steps and compares.

The start: the modal pre-fit (``identify_prefit``).  Statistics (``identify_statistics``):
Cov(z) = s^2 (J^T J)^-1 with J the Jacobian of r at the optimum and s^2 = |r|^2 / (m - p) the
residual variance, and the HAC sandwich for correlated residuals; log coordinates give relative
standard errors directly; an identifiability verdict per parameter.  ``fit_starts``: the
multi-start ([fit] starts) over a Latin hypercube within the bounds.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Any

import numpy as np

from flexarm_pin.config.run_inputs import initial_state
from flexarm_pin.control.controllers import TorqueTable
from flexarm_pin.errors import ConfigError
from flexarm_pin.identify.config import IdentifySpec, RecordInput, arm_with
from flexarm_pin.identify.prefit import modal_prefit, prefit_start
from flexarm_pin.identify.records import window_slice
from flexarm_pin.identify.sensor_model import SensorModel
from flexarm_pin.identify.statistics import noise_level
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams
from flexarm_pin.preshape.optimize import Evaluator, IterationLog, Tracker, resume, trust_region
from flexarm_pin.simulation.integrate import SimulationDiverged, simulate
from flexarm_pin.simulation.prescribed import AngleTable, PrescribedMotion
from flexarm_pin.simulation.results import RunResult
from flexarm_pin.simulation.stepping import Adaptive, Stepping

FD_STEP = 1e-6  # step of the forward differences in the coordinates z (relative for log-scale parameters)
CHECK_TOL = 1e-8  # m, local tip error of the discretization check's adaptive runs
TRIAL_POINTS = 10  # scipy's budget of trial points per allowed iteration (rejected steps included): iterations stop first
SHIFT_LIMIT = 0.5  # a parameter moved by more than this many standard errors by the fit's fixed steps: a warning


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
    if int(i) > values.shape[1]:
        raise ValueError(f"signal {name}: the arm has {values.shape[1]} motors")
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
        return arm_with(self.spec.start, arm_values)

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
        parts = self.residual_parts(self.predicted(values, self.runs(values)))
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
        h = hashlib.sha256(self.spec.source.encode())
        h.update(json.dumps([self.keys, repr(self.spec.start), repr(self.spec.stepping)]).encode())
        for rec in self.spec.records:
            h.update(rec.record.t.tobytes())
            for name in sorted(rec.record.signals):
                h.update(name.encode() + np.ascontiguousarray(rec.record.signals[name]).tobytes())
        return h.hexdigest()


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
    k_end = min(int(np.ceil((t_end - r.t[0]) * r.rate_hz - 1e-9)), len(r.t) - 1)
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
    if run.status == "interrupted":
        raise KeyboardInterrupt
    if len(run.t) != k_end + 1:
        raise RuntimeError(f"the run of {r.name} has {len(run.t)} samples, expected {k_end + 1}")
    return run


# -------------------------------------------------------------------- the fit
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
    status: str  # "converged" | "max_iterations" | "interrupted"
    message: str
    nfev: int  # simulations of each fitted record (Jacobian columns included)
    n_iterations: int
    wall_time_s: float
    prefit: dict
    log: tuple[IterationLog, ...]


def fit(
    problem: IdentifyProblem,
    *,
    checkpoint=None,
    progress: Callable[[IterationLog], None] | None = None,
    z0: np.ndarray | None = None,
) -> IdentifyResult:
    """Least squares of r(z) from the pre-fit start (or z0), within the bounds; resumes from ``checkpoint``."""
    spec = problem.spec
    prefit = modal_prefit(problem) if spec.prefit == "modal" and z0 is None else {"applied": False, "reason": "off"}
    start = prefit_start(problem, prefit) if z0 is None else np.asarray(z0, dtype=float)
    lower, upper = problem.bounds
    tracker = Tracker(problem, "identify", checkpoint, progress, start)
    resume(tracker)
    tracker.start = time.perf_counter()
    evaluator = Evaluator(problem, spec.workers)
    res = None
    try:
        try:
            evaluator.residuals(np.clip(tracker.x_best, lower, upper))
        except SimulationDiverged as e:
            raise ValueError(diverged_message(e)) from e
        res = trust_region(
            problem, evaluator, tracker, np.clip(tracker.x_best, lower, upper), TRIAL_POINTS * spec.max_iterations,
            spec.tolerance, bounds=(lower, upper), max_iterations=spec.max_iterations,
        )  # fmt: skip
    except KeyboardInterrupt:
        pass
    finally:
        evaluator.close()
    if res is None:
        status, message, z, jac = "interrupted", "interrupted by the user", tracker.x_best, np.zeros((0, len(start)))
    else:
        status = "converged" if res.success else "max_iterations"
        message, z, jac = str(res.message), res.x, res.jac
    return IdentifyResult(
        keys=tuple(problem.keys),
        start=problem.values(start),
        nominal=np.array([p.start for p in spec.parameters]),
        values=problem.values(z),
        z=np.array(z),
        jacobian=np.asarray(jac),
        cost=float(tracker.cost_best if res is None else 2.0 * res.cost),
        cost_start=tracker.cost_start,
        status=status,
        message=message,
        nfev=tracker.nfev,
        n_iterations=len(tracker.log),
        wall_time_s=time.perf_counter() - tracker.start,
        prefit=prefit,
        log=tuple(tracker.log),
    )


def latin_hypercube(problem: IdentifyProblem, n: int, seed: int) -> np.ndarray:
    """n points (n, p) in the coordinates z, one in each of n equal strata of every coordinate's bounds, seeded."""
    lower, upper = problem.bounds
    rng = np.random.default_rng(seed)
    p = len(lower)
    strata = np.column_stack([rng.permutation(n) for _ in range(p)]) if n else np.zeros((0, p), int)
    return lower + (strata + rng.uniform(size=(n, p))) / max(n, 1) * (upper - lower)


def distinct_minima(z: np.ndarray, costs: np.ndarray, se_z: np.ndarray) -> list[list[int]]:
    """Fits (rows of z, their costs) grouped by minimum, best first: a fit joins the best group whose first
    (lowest-cost) fit lies within one standard error ``se_z`` in every coordinate (1e-3 where se_z is not finite)."""
    scale = np.where(np.isfinite(se_z) & (se_z > 0), se_z, 1e-3)
    groups: list[list[int]] = []
    for k in np.argsort(costs, kind="stable"):
        for g in groups:
            if np.all(np.abs(z[k] - z[g[0]]) <= scale):
                g.append(int(k))
                break
        else:
            groups.append([int(k)])
    return groups


def fit_starts(
    problem: IdentifyProblem, *, checkpoint=None, progress: Callable[[IterationLog], None] | None = None
) -> tuple[IdentifyResult, dict | None]:
    """``fit`` from the pre-fit start and, with ``[fit] starts = N``, from N - 1 Latin-hypercube points.

    Returns the best fit (with its own counts) and, for N > 1, ``multistart``: each start's values,
    fitted values, cost, status and simulations (of each record; ``simulations``: of every start and
    record); the distinct minima (``distinct_minima`` in the best fit's white standard errors), best
    first, with their costs and parameters; and whether the best two are statistically
    indistinguishable: their cost difference, in residual variances, below the 95 % quantile of
    chi^2 with p degrees of freedom (a likelihood-ratio test).  The checkpoint serves the first start only.
    """
    from scipy.stats import chi2

    from flexarm_pin.identify.statistics import covariance

    spec = problem.spec
    first = fit(problem, checkpoint=checkpoint, progress=progress)
    if spec.starts == 1 or first.status == "interrupted":
        return first, None
    results = [first]
    for z0 in latin_hypercube(problem, spec.starts - 1, spec.seed):
        try:
            results.append(fit(problem, progress=progress, z0=z0))
        except ValueError:  # a start whose run diverges: no fit from it
            continue
        if results[-1].status == "interrupted":
            break
    best = min(results, key=lambda r: r.cost)
    cov_z, s2 = covariance(best.jacobian, best.cost)
    groups = distinct_minima(np.array([r.z for r in results]), np.array([r.cost for r in results]), np.sqrt(np.diag(cov_z)))
    minima = [{"cost": results[g[0]].cost, "values": results[g[0]].values.tolist(), "starts": [k + 1 for k in g]} for g in groups]
    p = len(problem.keys)
    threshold = float(chi2.ppf(0.95, p))
    gap = (minima[1]["cost"] - minima[0]["cost"]) / s2 if len(minima) > 1 and s2 > 0 else None
    runs = [
        {
            "start": k + 1, "start_values": r.start.tolist(), "values": r.values.tolist(), "cost": r.cost,
            "status": r.status, "simulations": r.nfev,
        }
        for k, r in enumerate(results)
    ]  # fmt: skip
    summary = {
        "starts": spec.starts, "seed": spec.seed, "keys": list(problem.keys), "runs": runs, "minima": minima,
        "simulations": sum(r.nfev for r in results) * sum(rec.role == "fit" for rec in spec.records),
        "cost_gap_over_variance": gap, "chi2_95": threshold,
        "best_two_indistinguishable": gap is not None and gap < threshold,
    }  # fmt: skip
    return replace(best, prefit=first.prefit), summary  # the pre-fit served the first start


def discretization_check(problem: IdentifyProblem, result: IdentifyResult, runs: list[RunResult | None]) -> dict:
    """The fit's fixed-step runs against adaptive ones (tip tolerance CHECK_TOL) at the fitted values.

    ``signals``: per record and signal, the RMS difference of the sensors' readings over the fit
    window in noise levels.  ``parameters``: how far the fixed steps move each fitted parameter, in
    its standard errors: with Delta = r_fixed - r_adaptive, the fixed-step optimum lies
    -(J^T J)^-1 J^T Delta from the exact model's (to first order), a bias that no standard error
    covers; above SHIFT_LIMIT it calls for a smaller simulation.dt.
    """
    from flexarm_pin.identify.statistics import covariance

    values = result.values
    reference = problem.predicted(values, problem.runs(values, stepping=Adaptive(CHECK_TOL)))
    fixed = problem.predicted(values, runs)
    signals = []
    for rec, sigma, a, b in zip(problem.spec.records, problem.sigma, fixed, reference, strict=True):
        if rec.fit_window is None:
            continue
        sl = window_slice(rec.record, rec.fit_window, what="fit window")
        for name in a:
            e = float(np.sqrt(np.mean((a[name][sl] - b[name][sl]) ** 2)) / sigma[name])
            signals.append({"record": rec.record.name, "signal": name, "error_over_noise": e})
    parameters = []
    if result.jacobian.size:

        def flat(parts):
            return np.concatenate([r for rec in parts for r in rec.values()])

        delta = flat(problem.residual_parts(fixed)) - flat(problem.residual_parts(reference))
        shift = -np.linalg.lstsq(result.jacobian, delta, rcond=None)[0]
        se_z = np.sqrt(np.diag(covariance(result.jacobian, result.cost)[0]))
        for key, dz, se in zip(result.keys, shift, se_z, strict=True):
            parameters.append({"key": key, "shift_over_se": float(dz / se) if np.isfinite(se) and se > 0 else 0.0})
    return {"signals": signals, "parameters": parameters}


def diverged_message(e: SimulationDiverged) -> str:
    return f"the start arm's run diverges ({e}): check the start values and the simulation step"
