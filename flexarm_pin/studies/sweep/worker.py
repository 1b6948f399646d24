"""One point, on a worker: a ``PointSpec`` -> ``run_scenario`` or the paper's pipeline -> its record."""

from __future__ import annotations

import dataclasses
import gc
import os
import socket
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from flexarm_pin.studies.sweep.common import one_line
from flexarm_pin.studies.sweep.models import arm_and_data
from flexarm_pin.studies.sweep.points import PointSpec


def run_point(spec: PointSpec, *, runs_dir: str | None = None) -> dict:
    """Run one point and return its record; a failure (divergence, bad value) is recorded, not raised.

    Parameters
    ----------
    spec : PointSpec
    runs_dir : str, optional
        Where to keep the point's run(s): ``<runs_dir>/<key>.npz`` (simulate) or
        the case directory ``<runs_dir>/<key>/`` (paper, whose optimizer then
        resumes from its checkpoint if the point is interrupted).

    Returns
    -------
    dict
        ``key``, ``status`` ("ok"; "failed": diverged or invalid, final; "error":
        any other exception, retried by the next run), ``error`` (one line or None),
        ``metrics`` (figures of merit), ``integrator`` (resolved settings), ``wall_time_s``, ``cpu_time_s``, ``host``, ``pid``.
    """
    from flexarm_pin.errors import SimulationDiverged

    start, cpu = time.perf_counter(), time.process_time()
    metrics: dict[str, Any] = {}
    integrator = None
    status, error = "ok", None
    try:
        if spec.run == "simulate":
            metrics, integrator = _run_simulate(spec, runs_dir)
        else:
            metrics, integrator = _run_paper(spec, runs_dir)
    except KeyboardInterrupt:  # Ctrl-C (SimulationInterrupted is an Exception too): stops the sweep, no record
        raise
    except (SimulationDiverged, ValueError) as e:  # the point's own inputs: final
        status, error = "failed", f"{type(e).__name__}: {one_line(e)}"
    except Exception as e:  # anything else (a bug, memory): recorded, and retried by the next run
        status, error = "error", f"{type(e).__name__}: {one_line(e)}"
    return {
        "key": spec.key,
        "status": status,
        "error": error,
        "metrics": metrics,
        "integrator": integrator,  # resolved settings, None if the point failed before running
        "wall_time_s": time.perf_counter() - start,
        "cpu_time_s": time.process_time() - cpu,  # of the worker process: well below wall_time_s on busy cores
        "host": socket.gethostname(),
        "pid": os.getpid(),
    }


def _peaks(prefix: str, tau: np.ndarray) -> dict:
    return {f"{prefix}{i}": float(x) for i, x in enumerate(np.max(np.abs(tau), axis=0), start=1)}


def _run_simulate(spec: PointSpec, runs_dir: str | None) -> tuple[dict, dict]:
    """(figures of merit, resolved integrator settings) of a simulate point: ``run_scenario`` as ``flexarm simulate``
    runs it, the user's controller (``study.controller``) loaded here, in the worker, from its file."""
    from flexarm_pin.config.scenario import run_scenario
    from flexarm_pin.control.controllers import TorqueTable
    from flexarm_pin.studies.sweep.signal_metrics import metric_values

    scenario = spec.scenario
    assert scenario is not None  # resolve fills it in for every simulate point
    arm, data = arm_and_data(spec.urdf)
    if spec.arm is not None and spec.arm.sensors:  # the URDF holds the arm only: mount its instruments
        from flexarm_pin.model.arm import mount

        arm = dataclasses.replace(arm, instruments=mount(arm, spec.arm.links, spec.arm.sensors))
    meta: dict[str, Any] = {"sweep_inputs": spec.inputs}
    controller = None
    if spec.controller is not None:
        from flexarm_pin.control.user_code import file_sha256, parse_spec, user_controller

        controller = user_controller(spec.controller, arm, scenario)
        meta["controller"] = {"spec": spec.controller, "sha256": file_sha256(parse_spec(spec.controller)[0])}
    result = run_scenario(
        scenario,
        arm=arm,
        torque_table=None if spec.torque_table is None else TorqueTable(*spec.torque_table),
        prescribed=spec.prescribed,
        control=spec.control,
        controller=controller,
        meta=meta,
        data=data,
        check=spec.check,
    )
    if result.status != "ok":
        raise RuntimeError(f"simulation {result.status} at t = {result.t[-1]:.3f} s")
    metrics: dict[str, Any] = {}
    if result.ends_desired is not None:
        rel = result.relative_tip_error()
        metrics["max_rel_tip_error"] = float(np.max(rel))
        metrics["final_rel_tip_error"] = float(rel[-1])
    metrics.update(_peaks("peak_tau_", result.u))
    metrics["steps"] = int(result.n_steps)
    metrics.update(metric_values(spec.metrics, result))
    metrics.update(_accuracy(result, arm.n_motors))
    metrics["simulation_wall_time_s"] = float(result.wall_time_s)
    if runs_dir is not None:
        result.save(Path(runs_dir) / f"{spec.key}.npz")
    return metrics, result.meta["provenance"]["integrator"]


def _accuracy(result, n_motors: int) -> dict:
    """A simulate point's figures on its accuracy: ``accuracy_estimate_m`` (a checked point), ``stick_slip_<i>``
    (motor i's repeated rate sign changes, ``meta["stick_slip"]``) and ``warnings`` (the stick-slip warning, or "")."""
    from flexarm_pin.simulation.accuracy import stick_slip_warning

    out: dict[str, Any] = {}
    if "accuracy_estimate_m" in result.meta:
        out["accuracy_estimate_m"] = float(result.meta["accuracy_estimate_m"])
    counted = {m["motor"]: m["count"] for m in result.meta.get("stick_slip", {}).get("motors", [])}
    out.update({f"stick_slip_{i}": int(counted.get(i, 0)) for i in range(1, n_motors + 1)})
    out["warnings"] = stick_slip_warning(result) or ""
    return out


def _run_paper(spec: PointSpec, runs_dir: str | None) -> tuple[dict, dict]:
    """(figures of merit, resolved integrator settings) of a paper point."""
    from flexarm_pin.config.files import stepping_from_options
    from flexarm_pin.simulation.results import RunResult
    from flexarm_pin.studies.case_result import SWEPT_RUNS, error_key
    from flexarm_pin.studies.paper import run_case

    assert spec.trajectory is not None  # every paper point has one
    os.environ.setdefault("MPLBACKEND", "Agg")
    with tempfile.TemporaryDirectory(prefix="flexarm-sweep-") as tmp:
        out = Path(runs_dir) / spec.key if runs_dir is not None else Path(tmp)
        result = run_case(
            spec.trajectory.kind,
            arm=spec.arm,
            t_f=spec.trajectory.t_f,
            extension=spec.trajectory.extension,
            kp=tuple(spec.control["kp"]),
            kd=tuple(spec.control["kd"]),
            kd_pd=tuple(spec.control["kd_pd"]),
            disturbances=spec.disturbances,
            basis=spec.paper["basis"],
            degree=spec.paper["degree"],
            optimizer=spec.paper["optimizer"],
            max_evaluations=spec.paper["max_evaluations"],
            max_torque=spec.paper["max_torque"],
            workers=0,  # the sweep's parallelism is across points (and Dask workers cannot fork)
            stepping=stepping_from_options(spec.integrator),
            out_dir=out,
            check=spec.check,
        )
        peaks = {}
        for run in ("preshaped_pd", "pd", "open_loop"):
            if (out / f"{run}.npz").exists():  # not written for a task infeasible under its torque bound
                peaks.update(_peaks(f"peak_tau_{run}_", RunResult.load(out / f"{run}.npz").u))
    gc.collect()  # run_case built its own ArmModel: free its Data (34 nv^3 bytes) before the next point
    opt = result.optimization
    errors = {error_key(run): _float(result.max_rel_tip_error(run)) for run in SWEPT_RUNS}
    return {
        **errors,
        "cost": _float(result.cost),
        **peaks,
        "converged": bool(result.converged),
        "effective": bool(result.effective),
        "feasible": bool(result.feasible),
        **{f"accuracy_estimate_m_{run}": x for run, x in (result.accuracy_estimate_m or {}).items()},
        "warnings": "; ".join(result.warnings),
        "optimizer_status": opt.get("status"),
        "optimizer_iterations": opt.get("iterations"),
        "optimizer_simulations": opt.get("simulations"),
        "continuation_rungs": len(result.continuation),
        "case_wall_time_s": float(result.wall_time_s),
    }, result.provenance["integrator"]


def _float(x: float | None) -> float | None:
    return None if x is None else float(x)


def warm_worker() -> int:
    """Import the simulator and load its compiled kernels in a worker (part of starting it, not of a point)."""
    from flexarm_pin.model.arm import ArmModel
    from flexarm_pin.model.params import ArmParams, LinkParams
    from flexarm_pin.simulation.integrate import simulate
    from flexarm_pin.studies import paper  # noqa: F401

    simulate(ArmModel.from_params(ArmParams(links=(LinkParams(segments=1),))), duration=0.01)
    return os.getpid()
