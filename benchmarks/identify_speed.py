"""What an identification costs against one simulation: a 50 s record at 100 Hz, 2 x 20 rods, 7 parameters.

The record is the model's own (tight adaptive steps, sampled at 100 Hz): both motors make four
rest-to-rest moves; the root moments behind a 2 Hz second-order filter, the tip acceleration
unfiltered, white noise of 1 % of each signal's RMS.  Fit window 0-40 s, validation 40-50 s.  The
fit (``identify.fit``, quiet: no progress callback) starts from EI 30 % high, damping twice, the
payload 20 % light and the gauge gain 10 % high.  Prints, from one run: the fit's wall time, its
simulations (``IdentifyResult.nfev``: of the record, Jacobian columns included; a sensor
parameter's column needs none), its iterations, the wall of one simulation of the fit window alone
(the fit's fixed steps, best of five: three before the fit, two after), their ratio (the aim: at
most 40), the same ratio on idle cores (the simulations that run one after the other: each trial
point alone, each Jacobian's columns in rounds of ``--workers``), the fit's CPU time (every
process) over one simulation's, the iteration log, the
bias of fixed steps of 0.5, 1 and 2 ms (how far each moves the parameters, in standard errors:
``step_shifts``) and the parameters' errors against their standard errors.  ``--dt`` sets the fit's fixed step
(``[simulation] dt``): 1 ms by default, the coarsest of the three whose bias stays below identify's
warning limit (``SHIFT_LIMIT``, 0.5 standard errors) on this record (measured: 0.21 at 1 ms, 0.87 at
2 ms; identify's own default, 0.5 ms: 0.05).  ``--cache DIR`` keeps the record (made with tight
adaptive steps: about 45 s for 50 s) for the next run.

    python benchmarks/identify_speed.py [--segments 20] [--duration 50] [--workers 2] [--dt 1e-3] [--cache DIR]
"""

from __future__ import annotations

import argparse
import math
import os
import resource
import shutil
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from flexarm_pin.config.arm_file import arm_to_toml
from flexarm_pin.identify.config import load_identify
from flexarm_pin.identify.fitting import CHECK_TOL, fit
from flexarm_pin.identify.problem import IdentifyProblem
from flexarm_pin.identify.sensor_model import SensorModel
from flexarm_pin.identify.statistics import covariance, statistics
from flexarm_pin.identify.synthetic import rest_to_rest, synthetic_record, write_record
from flexarm_pin.model.params import ArmParams, LinkParams, PayloadParams
from flexarm_pin.simulation.stepping import Adaptive, Fixed

RATE_HZ = 100.0
TRUE = {
    "arm.links[1].EI": 6.66,
    "arm.links[2].EI": 4.0,
    "arm.links[1].damping": 0.15,
    "arm.links[2].damping": 0.1,
    "arm.payload.mass": 0.1,
    "arm.payload.inertia": 0.005,
    "sensors.root_moment_2.gain": 1.0,
}
START_FACTOR = {"EI": 1.3, "damping": 2.0, "mass": 0.8, "inertia": 1.2, "gain": 1.1}


def motion(duration: float):
    """Four moves of each motor, out and back twice, the second motor 0.1 s later, resting between."""
    starts = np.linspace(0.5, duration - 4.0, 4)
    signs = (1.0, -1.0, 1.0, -1.0)

    def at(t):
        a = sum(s * rest_to_rest(t, t0=t0, t1=t0 + 1.2, angle=0.5) for s, t0 in zip(signs, starts, strict=True))
        b = sum(s * rest_to_rest(t, t0=t0 + 0.1, t1=t0 + 1.3, angle=-0.4) for s, t0 in zip(signs, starts, strict=True))
        return np.array([a[0], b[0]]), np.array([a[1], b[1]]), np.array([a[2], b[2]])

    return at


def start_value(key: str) -> float:
    return TRUE[key] * START_FACTOR[key.rsplit(".", 1)[1]]


def step_shifts(problem: IdentifyProblem, result, dts) -> dict[float, np.ndarray]:
    """Per fixed step dt (s): how far its bias moves each fitted parameter, in white standard errors.

    ``fitting.discretization_check``'s first-order measure, -(J^T J)^-1 J^T (r_fixed - r_adaptive),
    for several steps against one adaptive reference run (tip tolerance ``CHECK_TOL``) at the fitted values.
    """

    def flat(parts):
        return np.concatenate([r for rec in parts for r in rec.values()])

    values = result.values
    reference = flat(problem.residual_parts(problem.predicted(values, problem.runs(values, stepping=Adaptive(CHECK_TOL)))))
    se_z = np.sqrt(np.diag(covariance(result.jacobian, result.cost)[0]))
    out = {}
    for dt in dts:
        runs = problem.runs(values, stepping=Fixed(dt))  # what the fit simulates: to the fit window's end
        assert runs[0] is not None and abs(runs[0].t[-1] - problem.spec.records[0].fit_end) < 1e-9, runs[0].t[-1]
        fixed = flat(problem.residual_parts(problem.predicted(values, runs)))
        out[dt] = -np.linalg.lstsq(result.jacobian, fixed - reference, rcond=None)[0] / se_z
    return out


def one_simulation(problem: IdentifyProblem, z) -> tuple[float, float]:
    """Wall and CPU time, s, of one simulation of ``problem``'s records (here: of the fit window alone) at z."""
    c0, t0 = time.process_time(), time.perf_counter()
    problem.runs(problem.values(z))
    return time.perf_counter() - t0, time.process_time() - c0


def cpu_seconds() -> float:
    """CPU time of this process and of its finished children (the fit's worker processes), s."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--segments", type=int, default=20)
    ap.add_argument("--duration", type=float, default=50.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--dt", type=float, default=1e-3, help="the fit's fixed step, s")
    ap.add_argument("--cache", type=Path, default=None, help="folder that keeps the record between runs")
    args = ap.parse_args()
    n, T = args.segments, args.duration
    fit_end = 0.8 * T
    true = ArmParams(
        links=(
            LinkParams(segments=n, EI=TRUE["arm.links[1].EI"], damping=TRUE["arm.links[1].damping"]),
            LinkParams(segments=n, EI=TRUE["arm.links[2].EI"], damping=TRUE["arm.links[2].damping"]),
        ),
        payload=PayloadParams(mass=TRUE["arm.payload.mass"], inertia=TRUE["arm.payload.inertia"]),
    )
    start = replace(
        true,
        links=tuple(
            replace(link, EI=start_value(f"arm.links[{i}].EI"), damping=start_value(f"arm.links[{i}].damping"))
            for i, link in enumerate(true.links, start=1)
        ),
        payload=PayloadParams(mass=start_value("arm.payload.mass"), inertia=start_value("arm.payload.inertia")),
    )
    strain = SensorModel(filter_order=2, cutoff_hz=2.0)
    sensors = {"root_moment_1": strain, "root_moment_2": strain, "tip_acceleration_y": SensorModel()}
    print(f"load average before: {os.getloadavg()[0]:.1f} (2 cores)")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        cached = None if args.cache is None else args.cache / f"identify_speed_{n}x{T:g}s.csv"
        if cached is not None and cached.exists():
            shutil.copy(cached, folder / "record.csv")
            print(f"record: {T:g} s at {RATE_HZ:g} Hz, {len(sensors)} signals, from {cached}")
        else:
            t0 = time.perf_counter()
            header, rows, _ = synthetic_record(true, motion(T), duration=T, sensors=sensors, noise=0.01, seed=3, rate_hz=RATE_HZ)
            print(f"record: {T:g} s at {RATE_HZ:g} Hz, {len(sensors)} signals, made in {time.perf_counter() - t0:.1f} s")
            write_record(folder / "record.csv", header, rows)
            if cached is not None:
                cached.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy(folder / "record.csv", cached)
        (folder / "arm.toml").write_text(arm_to_toml(start))
        lines = ['arm = "arm.toml"', f"fit_window = [0.0, {fit_end}]", f"validation_window = [{fit_end}, {T}]"]
        lines.append(f"[simulation]\ndt = {args.dt!r}")
        lines += [f"[fit]\nworkers = {args.workers}", '[[record]]\nfile = "record.csv"']
        for s in sensors:
            lines.append(f"[sensors.{s}]" + ("\nfilter_order = 2\ncutoff_hz = 2.0" if s.startswith("root") else ""))
            if s == "root_moment_2":
                lines.append(f"gain = {{ start = {start_value('sensors.root_moment_2.gain')}, bounds = [0.5, 2.0] }}")
        for k, v in TRUE.items():
            if k.startswith("arm."):
                lines.append(f'[[parameter]]\nkey = "{k}"\nbounds = [{v / 10}, {v * 10}]')
        (folder / "identify.toml").write_text("\n".join(lines) + "\n")
        problem = IdentifyProblem.from_spec(load_identify(folder / "identify.toml"))
        # one simulation of the fit window alone: the records without their validation windows
        alone = replace(problem.spec, records=tuple(replace(r, validation_window=None) for r in problem.spec.records))
        fit_window_only = replace(problem, spec=alone)
        one_run = [one_simulation(fit_window_only, problem.z_start) for _ in range(3)]  # the first loads the kernels
        cpu0, t0 = cpu_seconds(), time.perf_counter()
        result = fit(problem)
        wall, cpu = time.perf_counter() - t0, cpu_seconds() - cpu0
        load_after = os.getloadavg()[0]
        one_run += [one_simulation(fit_window_only, result.values) for _ in range(2)]  # the load may have changed
        sim_wall, sim_cpu = min(w for w, _ in one_run), min(c for _, c in one_run)
        stats = statistics(problem, result)
        shifts = step_shifts(problem, result, sorted({problem.spec.stepping.dt, 5e-4, 1e-3, 2e-3}))
    dt = problem.spec.stepping.dt
    print(f"arm 2 x {n} rods, nv = {2 * n}, {len(TRUE)} parameters (one a sensor gain); fixed steps of {dt:g} s")
    print(f"fit: {result.status}, {result.n_iterations} iterations; pre-fit: {result.prefit.get('reason') or 'applied'}")
    print(f"fit wall {wall:.1f} s (target 120 s); {result.nfev} simulations of the record (Jacobian columns included)")
    print(f"one simulation of the fit window 0-{fit_end:g} s (the fit's fixed steps, best of 5): {sim_wall:.2f} s wall")
    print(f"fit wall / one simulation of the fit window = {wall / sim_wall:.1f} (aim: at most 40)")
    print(f"load average after: {load_after:.1f}")
    n_arm = sum(not k.startswith("sensors.") for k in problem.keys)
    serial = result.nfev - n_arm * result.n_jacobians  # the trial points, each simulated alone
    rounds = serial + result.n_jacobians * math.ceil(n_arm / max(args.workers, 1))
    print(
        f"{result.n_jacobians} Jacobians ({n_arm} simulated columns each), {serial} trial points: {rounds} simulations "
        f"one after the other on {args.workers} workers, the ratio on idle cores"
    )
    print(f"CPU time of the fit (every process) / of one simulation = {cpu / sim_cpu:.1f} ({result.nfev} simulations)")
    log = "; ".join(f"{e.cost:.8g}, {e.nfev}, {e.elapsed_s:.0f}" for e in result.log)
    print(f"iterations (cost, simulations so far, elapsed s): {log}")
    print("fixed steps of dt move the fitted parameters (against tight adaptive steps) by, in standard errors:")
    for step, shift in shifts.items():
        print(f"  dt = {step:g} s: " + ", ".join(f"{x:+.2f}" for x in shift) + f" (largest {np.max(np.abs(shift)):.2f})")
    for p in stats["parameters"]:
        err = p["value"] - TRUE[p["key"]]
        print(
            f"  {p['key']:28s} true {TRUE[p['key']]:.4g}  fitted {p['value']:.5g}  "
            f"error {err / p['standard_error']:+.2f} standard errors ({p['value']!r})"
        )


if __name__ == "__main__":
    main()
