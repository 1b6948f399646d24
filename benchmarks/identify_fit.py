"""Cost of an identification: a 2 x 30-rod arm fitted to a 10 s synthetic record.

The record is made by the model itself (tight adaptive steps, 1 kHz): both motors move and rest
twice; root moments through a 2 Hz second-order filter, tip acceleration unfiltered, white noise
of 1 % of each signal's RMS.  The fit (``identify.fit``: modal pre-fit, trust-region least
squares, finite-difference Jacobian in two worker processes) starts from EI 30 % high, damping
twice and the payload 20 % low.  Prints, from one run: the fit's wall time, its simulations and
iterations, the wall of one simulation of the fit window (the fit's fixed steps), their ratio, the
recovered parameters' errors against their standard errors, and the discretization check.

    python benchmarks/identify_fit.py [--segments 30] [--duration 10] [--workers 2] [--dt 0.0005]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from flexarm_pin.config.files import arm_to_toml
from flexarm_pin.identify.config import FIT_DT, load_identify
from flexarm_pin.identify.fitting import discretization_check, fit
from flexarm_pin.identify.problem import IdentifyProblem
from flexarm_pin.identify.sensor_model import SensorModel
from flexarm_pin.identify.statistics import statistics
from flexarm_pin.identify.synthetic import rest_to_rest, synthetic_record, write_record
from flexarm_pin.model.params import ArmParams, LinkParams, PayloadParams

TRUE = {"arm.links[1].EI": 6.66, "arm.links[2].EI": 4.0, "arm.links.damping": 0.15, "arm.payload.mass": 0.1}


def motion(duration: float):
    def at(t):
        a = rest_to_rest(t, t0=0.3, t1=1.3, angle=0.4) - rest_to_rest(t, t0=0.5 * duration, t1=0.5 * duration + 1.0, angle=0.4)
        b = rest_to_rest(t, t0=0.4, t1=1.4, angle=-0.3) - rest_to_rest(
            t, t0=0.5 * duration + 0.1, t1=0.5 * duration + 1.1, angle=-0.3
        )
        return np.array([a[0], b[0]]), np.array([a[1], b[1]]), np.array([a[2], b[2]])

    return at


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--segments", type=int, default=30)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--dt", type=float, default=FIT_DT, help=f"the fit's fixed step, s (default {FIT_DT:g}, the command's)")
    args = ap.parse_args()
    n, T = args.segments, args.duration
    true = ArmParams(
        links=(LinkParams(segments=n, EI=TRUE["arm.links[1].EI"]), LinkParams(segments=n, EI=TRUE["arm.links[2].EI"])),
        payload=PayloadParams(mass=TRUE["arm.payload.mass"]),
    )
    start = replace(
        true,
        links=tuple(replace(link, EI=1.3 * link.EI, damping=2 * link.damping) for link in true.links),
        payload=replace(true.payload, mass=0.8 * true.payload.mass),
    )
    strain = SensorModel(filter_order=2, cutoff_hz=2.0)
    sensors = {"root_moment_1": strain, "root_moment_2": strain, "tip_acceleration_y": SensorModel()}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        t0 = time.perf_counter()
        header, rows, _ = synthetic_record(true, motion(T), duration=T, sensors=sensors, noise=0.01, seed=7)
        print(
            f"record: {T:g} s at 1 kHz, {len(sensors)} signals, made in {time.perf_counter() - t0:.1f} s (adaptive, tol 1e-9 m)"
        )
        write_record(folder / "record.csv", header, rows)
        (folder / "arm.toml").write_text(arm_to_toml(start))
        lines = ['arm = "arm.toml"', f"fit_window = [0.0, {0.8 * T}]", f"validation_window = [{0.8 * T}, {T}]"]
        lines += [f"[fit]\nworkers = {args.workers}", f"[simulation]\ndt = {args.dt}", '[[record]]\nfile = "record.csv"']
        lines += [f"[sensors.{s}]" + ("\nfilter_order = 2\ncutoff_hz = 2.0" if s.startswith("root") else "") for s in sensors]
        lines += [f'[[parameter]]\nkey = "{k}"\nbounds = [{v / 10}, {v * 10}]' for k, v in TRUE.items()]
        (folder / "identify.toml").write_text("\n".join(lines) + "\n")
        problem = IdentifyProblem.from_spec(load_identify(folder / "identify.toml"))
        walls = []
        for _ in range(3):  # the first loads the compiled kernels: best of three
            t0 = time.perf_counter()
            problem.runs(problem.values(problem.z_start))
            walls.append(time.perf_counter() - t0)
        sim_wall = min(walls)
        t0 = time.perf_counter()
        result = fit(
            problem,
            progress=lambda e: print(
                f"  iteration {e.iteration}: |r|^2 = {e.cost:.6g}, {e.nfev} simulations, {e.elapsed_s:.1f} s"
            ),
        )
        wall = time.perf_counter() - t0
        stats = statistics(problem, result)
        check = discretization_check(problem, result, problem.runs(result.values))
    print(f"arm 2 x {n} rods, nv = {2 * n}; fit: {result.status}, {result.n_iterations} iterations")
    print(f"fit wall {wall:.1f} s (target < 120 s); {result.nfev} simulations of the record")
    print(f"one simulation of the fit window (fixed {1e3 * args.dt:g} ms BDF2, best of 3): {sim_wall:.2f} s wall")
    print(f"fit wall / simulation wall = {wall / sim_wall:.1f}")
    print(f"modal pre-fit: {result.prefit}")
    for p in stats["parameters"]:
        err = p["value"] / TRUE[p["key"]] - 1
        print(
            f"  {p['key']:20s} true {TRUE[p['key']]:.4g}  fitted {p['value']:.5g}  error {100 * err:+.3f} %  "
            f"standard error {100 * p['relative_standard_error']:.3f} %  ({abs(err) / p['relative_standard_error']:.2f} sigma)"
        )
    print(f"residual variance {stats['residual_variance']:.3f} (1: residuals at the noise level)")
    for d in check["signals"]:
        print(f"  discretization: {d['signal']} RMS error {d['error_over_noise']:.3f} of the noise level")
    for d in check["parameters"]:
        print(f"  discretization: {d['key']} moved by {d['shift_over_se']:+.2f} standard errors")


if __name__ == "__main__":
    main()
