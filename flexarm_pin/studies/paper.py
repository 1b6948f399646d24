"""The paper's control pipeline for one case, end to end (section 3, eqs. 16-22).

    desired path (eqs. 20-22) -> rigid torques tau_0 (rigid) -> optimal pre-shaping (eqs. 16-18,
    continuation) -> open-loop run -> closed loop of eq. 19 (friction and cogging on) -> plain-PD
    baseline -> CaseResult (case_result), runs, and the report (given by the caller: paper_report)

``run_case`` returns a ``CaseResult`` (its fields the keys of ``summary.json``) and, given an
output directory, writes there: ``summary.json``, the runs ``open_loop.npz`` (optimal torques
alone, no disturbances, no feedback), ``preshaped_pd.npz`` (eq. 19 with disturbances),
``pd.npz`` (the baseline), ``zvd_pd.npz`` (a ZVD-shaped rigid reference under the PD of eq. 19,
``shaped_pd``) and ``rigid_open_loop.npz``; with a ``report`` (``studies.paper_report.write_case_report``,
as ``flexarm paper`` passes it) also the figures, ``report.md`` and ``replay.html``.  Every number
of the summary is recomputable from the saved runs (tests/test_paper.py recomputes them).

All runs use the same stepping (the adaptive default unless
``stepping`` says otherwise); the integrator treats the closed loops' PD feedback
implicitly (``control.JointPD.feedback_gains``).  The relative tip error is
|tip - tip_desired| / (l1 + l2) over the whole run, [0, t_f + extension].
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from flexarm_pin.control.controllers import JointPD, JointReference, TorqueTable, check_gains
from flexarm_pin.control.trajectories import DEFAULT_EXTENSION, KINDS, TipPath, make_path
from flexarm_pin.core.fileio import write_text_atomic
from flexarm_pin.core.provenance import provenance
from flexarm_pin.errors import ConfigError
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.preshape.optimize import DEFAULT_TOLERANCE, MAX_WORKERS, ShapingProblem, ShapingResult
from flexarm_pin.preshape.shaping import make_basis
from flexarm_pin.simulation.integrate import resolved_stepping, simulate
from flexarm_pin.simulation.results import RunResult
from flexarm_pin.simulation.stepping import Stepping
from flexarm_pin.studies.case_result import (
    CLEARLY_BELOW,
    TASK_TIP_ERROR,
    CaseResult,
    case_result,
    infeasible_result,
    max_rel_tip_error,
)
from flexarm_pin.studies.continuation import (
    CONTINUATION_ERROR,
    CONTINUATION_FACTOR,
    CONTINUATION_GROWTH,
    CONTINUATION_MIN_REFINE,
    CONTINUATION_MIN_STEP,
    CONTINUATION_ON_TRACK,
    CONTINUATION_RETRIES,
    CONTINUATION_RETRY,
    CONTINUATION_RUNGS,
    RUNG_TOLERANCE,
    preshape_case,
    rung_checkpoint,
)
from flexarm_pin.studies.shaped_pd import shaped_pd_run

CASES = KINDS  # the paper's two paths, eqs. 20 and 22
KP = (25.0, 22.0)  # N m/rad, eq. 19 and the baseline
KD = (0.42, 0.22)  # N m s/rad, eq. 19
KD_PD = (4.2, 2.2)  # N m s/rad, the plain-PD baseline
PAPER_DEGREE = {"linear": 6, "parabolic": 8}  # n_d of eq. 17 in the paper
# n_d of run_case.  The paper's n_d leave about 5 % open-loop tip error on our model; these gave
# the lowest J of the degrees tried from a zero start (linear 6, 10, 12, 16; parabolic 8, 10, 12,
# 14, 16).  The optimum is local: from zero, n_d = 16 lands the linear case in a worse basin.
DEFAULT_DEGREE = {"linear": 12, "parabolic": 16}
PAPER_MAX_REL_TIP_ERROR_PRESHAPED_PD = 0.045  # "less than 4.5 %", both cases
PAPER_MAX_REL_TIP_ERROR_PD = 0.30  # "about 30 %"
PAPER_COEFFICIENTS = {  # Tables 1 and 2: a_h^(i) of t^h, t in s, h = 0..n_d
    "linear": (
        (113.65, -590.40, 102.40, 210.97, 3612.9, -3800.3, -0.00178),
        (-0.1364, 105.65, -780.47, 1570.4, -848.80, -108.65, -0.01214),
    ),
    "parabolic": (
        (0.8090, 1.114, -11.239, -1.681, 1.297, 19.485, 14.592, -6.116, -15.732),
        (0.2139, -1.434, 2.659, 0.0668, -9.700, 10.966, 3.453, -5.661, -0.2856),
    ),
}
CHECKPOINT = "optimize_checkpoint.json"
PAPER_DISTURBANCES = Disturbances.paper()  # of the closed loops (frozen: a safe default)
RUN_FILES = ("open_loop.npz", "preshaped_pd.npz", "pd.npz", "zvd_pd.npz", "rigid_open_loop.npz")
TOLERANCE = DEFAULT_TOLERANCE  # of the final optimization (optimize_shaping's default)

MessageProgress = Callable[[str], None]
# Writes a case's figures, report.md and replay.html: (out_dir, result, runs, *, arm, progress, data) -> None.
CaseReport = Callable[..., None]

__all__ = [
    "CASES",
    "CHECKPOINT",
    "CLEARLY_BELOW",
    "CONTINUATION_ERROR",
    "CONTINUATION_FACTOR",
    "CONTINUATION_GROWTH",
    "CONTINUATION_MIN_REFINE",
    "CONTINUATION_MIN_STEP",
    "CONTINUATION_ON_TRACK",
    "CONTINUATION_RETRIES",
    "CONTINUATION_RETRY",
    "CONTINUATION_RUNGS",
    "DEFAULT_DEGREE",
    "KD",
    "KD_PD",
    "KP",
    "PAPER_COEFFICIENTS",
    "PAPER_DEGREE",
    "PAPER_DISTURBANCES",
    "PAPER_MAX_REL_TIP_ERROR_PD",
    "PAPER_MAX_REL_TIP_ERROR_PRESHAPED_PD",
    "RUNG_TOLERANCE",
    "RUN_FILES",
    "TASK_TIP_ERROR",
    "TOLERANCE",
    "CaseReport",
    "CaseResult",
    "MessageProgress",
    "case_path",
    "max_rel_tip_error",
    "run_case",
    "rung_checkpoint",
]  # fmt: skip


def case_path(case: str, arm: ArmParams, *, t_f: float | None = None, extension: float = DEFAULT_EXTENSION) -> TipPath:
    """The desired tip path of a paper case on ``arm``'s two links (eq. 20 or 22, ``trajectories.make_path``).

    ``t_f`` defaults to the paper's (1 s linear, 1.25 s parabolic); ``extension`` (s)
    is the time past t_f with the end point held.
    """
    if case not in CASES:
        raise ConfigError(f"case must be one of {CASES}, got {case!r}")
    return make_path(case, arm, t_f=t_f, extension=extension, where="the paper's cases")


@threadpool_limits.wrap(limits=1, user_api="blas")  # small matrices: a second BLAS thread only waits on a busy machine
def run_case(
    case: str,
    *,
    arm: ArmParams | None = None,
    t_f: float | None = None,
    extension: float = DEFAULT_EXTENSION,
    kp=KP,
    kd=KD,
    kd_pd=KD_PD,
    disturbances: Disturbances = PAPER_DISTURBANCES,
    basis: str = "legendre",
    degree: int | None = None,
    optimizer: str = "gauss_newton",
    max_evaluations: int | None = None,
    max_torque=None,
    tolerance: float = TOLERANCE,
    workers: int = MAX_WORKERS,
    stepping: Stepping | None = None,
    out_dir: str | Path | None = None,
    progress: MessageProgress | None = None,
    report: CaseReport | None = None,
    check: bool = False,
) -> CaseResult:
    """Run one paper case end to end and return its result (with single-threaded BLAS, see ``cli.main``).

    Parameters
    ----------
    case, arm : {"linear", "parabolic"}, ArmParams
        Eq. 20 or eq. 22, on a two-link arm (the paper's, 2 x 99 rods, by default).
    t_f, extension : float
        Task time (the paper's by default) and the time past it, simulated and in J, s.
    kp, kd, kd_pd : pair of float
        Gains of eq. 19 (N m/rad, N m s/rad) and the baseline's K_D (its K_P is ``kp``).
    disturbances : Disturbances
        On both closed loops (``PAPER_DISTURBANCES`` by default); none in the optimization and the open loop.
    basis, degree : str, int
        Functions p_h of eq. 17 and n_d (``DEFAULT_DEGREE`` by default; the paper's 6 and 8 leave 5 %).
    optimizer, max_evaluations, max_torque, tolerance, workers, stepping
        As in ``optimize_shaping`` (the budget per rung, ``continuation``) and ``integrate.simulate``.
    out_dir, progress : path, callable (str) -> None, optional
        Where to write the summary and the runs (nothing if omitted; a checkpoint left there
        resumes), and what receives one line per optimizer iteration and per stage.
    report, check : callable, optional; bool
        With ``out_dir``: writes the figures, report.md and replay.html (``studies.paper_report.write_case_report``);
        ``check`` runs the closed loops with ``simulate(check=True)`` (``CaseResult.accuracy_estimate_m``).

    Returns ``CaseResult`` (errors None and no runs written without a correction within the torque bound); raises
    ``SimulationInterrupted`` on Ctrl-C (a KeyboardInterrupt), an interrupted optimization keeping its checkpoint in ``out_dir``.
    """
    start, say = time.perf_counter(), progress or (lambda line: None)
    params = ArmParams() if arm is None else arm
    path = case_path(case, params, t_f=t_f, extension=extension)
    shaping = make_basis(basis, degree=DEFAULT_DEGREE[case] if degree is None else degree, t_f=path.t_f)
    gains = {name: check_gains(name, g, 2) for name, g in (("kp", kp), ("kd", kd), ("kd_pd", kd_pd))}
    out_dir = None if out_dir is None else Path(out_dir)
    model = ArmModel.from_params(params)
    problem = ShapingProblem.from_path(model, path, shaping, stepping=stepping, max_torque=max_torque)
    say(f"{case}: {problem.n_parameters} coefficients ({shaping.name}, n_d = {shaping.degree}), optimizer {optimizer}")
    data = model.create_data()  # the one scratch Data of the case (large: DATA_BYTES_PER_NV3 nv^3 bytes)
    rigid_open_loop = problem.simulate(model, np.zeros(problem.n_parameters), data=data)
    result, rungs = preshape_case(
        model, params, path, problem, rigid_open_loop, optimizer=optimizer, max_evaluations=max_evaluations, data=data,
        tolerance=tolerance, workers=workers, checkpoint=None if out_dir is None else out_dir / CHECKPOINT, say=say,
    )  # fmt: skip
    runs = {"rigid_open_loop": _rigid_run(rigid_open_loop, problem, path)}
    if result.status == "infeasible":
        wall = time.perf_counter() - start
        done = infeasible_result(case, path, problem, result, runs["rigid_open_loop"], params=params, rungs=rungs, wall=wall)
    else:
        say("simulating: open loop, pre-shaped + PD, plain PD" + (", each closed loop checked" if check else ""))
        runs = {**_simulate_runs(model, problem, result, path, gains, disturbances, data=data, check=check), **runs}
        done = case_result(
            case, path, problem, result, runs, gains=gains, disturbances=disturbances, params=params,
            paper=_paper_numbers(case), rungs=rungs, wall=time.perf_counter() - start,
        )  # fmt: skip
    integrator = resolved_stepping(model, problem.stepping)  # every default filled in
    done = replace(done, stepping=integrator, provenance=provenance(integrator=integrator))
    if out_dir is not None:
        done = _write_outputs(out_dir, done, runs, model, say, data=data, report=report, start=start)
    return done


def _rigid_run(rigid_open_loop: RunResult, problem: ShapingProblem, path: TipPath) -> RunResult:
    """The run under tau_0 alone as saved: with the desired link ends and the case in its metadata."""
    meta = {**rigid_open_loop.meta, "case": path.kind, "t_f": path.t_f, "extension": path.extension, "run": "rigid_open_loop"}
    return rigid_open_loop.replace(ends_desired=problem.ends_desired, meta=meta)


def _paper_numbers(case: str) -> dict:
    """The paper's own figures for a case, reported beside ours."""
    return {
        "max_rel_tip_error_preshaped_pd": PAPER_MAX_REL_TIP_ERROR_PRESHAPED_PD,
        "max_rel_tip_error_pd": PAPER_MAX_REL_TIP_ERROR_PD,
        "coefficients": [list(row) for row in PAPER_COEFFICIENTS[case]],
    }


def _simulate_runs(
    model, problem: ShapingProblem, result: ShapingResult, path: TipPath, gains, disturbances, *, data=None, check=False
) -> dict[str, RunResult]:
    """The runs of a case: open loop, eq. 19 on the open loop's joint path, plain PD on the rigid one,
    and the ZVD-shaped rigid reference under the PD of eq. 19 (``shaped_pd``); with ``check``, the closed
    loops checked for their accuracy (``simulate(check=True)``).

    The open loop is the optimizer's run at ``result.x`` if it kept one (Gauss-Newton).
    """
    x, kept = result.x, result.get("trajectory")
    t, motor = problem.t, model.motor_v
    data = model.create_data() if data is None else data
    meta = {"case": path.kind, "t_f": path.t_f, "extension": path.extension}
    open_run: RunResult = problem.simulate(model, x, data=data) if kept is None else kept.with_signals(model, data)
    shaping = {"tau_rigid": problem.tau_rigid, "coefficients": problem.coefficients(x), "basis": problem.basis.name}
    open_loop = open_run.replace(ends_desired=problem.ends_desired, meta={**open_run.meta, **meta, "run": "open_loop", **shaping})
    # eq. 19: the desired joint path is the off-line (open-loop) run with the optimal torques
    assert open_run.q is not None and open_run.v is not None  # a run of the problem keeps every joint
    reference = JointReference(t, open_run.q[:, motor], open_run.v[:, motor])
    closed = JointPD(reference, motor, kp=gains["kp"], kd=gains["kd"])
    baseline = JointPD.tracking(model, path, kp=gains["kp"], kd=gains["kd_pd"], sample_dt=problem.output_dt)
    runs = {"open_loop": open_loop}
    closed_loops = (("preshaped_pd", TorqueTable(t, problem.torques(x)) + closed, gains["kd"]), ("pd", baseline, gains["kd_pd"]))
    for name, controller, kd in closed_loops:
        run = simulate(
            model,
            controller,
            duration=t[-1],
            disturbances=disturbances,
            stepping=problem.stepping,
            output_dt=problem.output_dt,
            desired=path,
            data=data,
            check=check,
        )
        extra = {"run": name, "kp": gains["kp"], "kd": kd, "disturbances": asdict(disturbances)}
        runs[name] = run.replace(meta={**run.meta, **meta, **extra})
    runs["zvd_pd"] = shaped_pd_run(
        model, path, kp=gains["kp"], kd=gains["kd"], disturbances=disturbances, stepping=problem.stepping,
        output_dt=problem.output_dt, data=data, check=check,
    )  # fmt: skip
    return runs


def _write_outputs(
    out_dir: Path, result: CaseResult, runs: dict[str, RunResult], model: ArmModel, say: MessageProgress, *, data,
    report: CaseReport | None, start: float,
) -> CaseResult:  # fmt: skip
    """The runs (none for an infeasible task), the report if given, then summary.json; the checkpoints removed.

    Returns ``result`` with the wall time of the whole case, outputs included.
    """
    if result.max_rel_tip_error_open_loop is None:  # infeasible under the torque bound: the summary alone
        out_dir.mkdir(parents=True, exist_ok=True)
    else:
        # zlib releases the GIL: the runs are compressed beside the figures (on the second core, if free)
        with ThreadPoolExecutor(max_workers=1) as pool:
            saved = [pool.submit(run.save, out_dir / f"{name}.npz") for name, run in runs.items()]
            if report is not None:
                report(out_dir, result, runs, arm=model, progress=say, data=data)
            for future in saved:
                future.result()
    (out_dir / CHECKPOINT).unlink(missing_ok=True)
    for saved_rung in out_dir.glob(f"{Path(CHECKPOINT).stem}_rung*{Path(CHECKPOINT).suffix}"):
        saved_rung.unlink()
    result = replace(result, wall_time_s=time.perf_counter() - start)
    write_text_atomic(out_dir / "summary.json", json.dumps(result.to_summary(), indent=2) + "\n")
    return result
