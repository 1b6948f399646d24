"""The paper's control pipeline for one case, end to end (section 3, eqs. 16-22).

    desired path (eqs. 20-22) -> rigid torques tau_0 (rigid) -> optimal pre-shaping (eqs. 16-18,
    optimize) -> open-loop run -> closed loop of eq. 19 (friction and cogging on) -> plain-PD
    baseline -> summary, runs, figures, report

``run_case`` returns the summary (the keys of ``summary.json``) and, given an
output directory, writes there: ``summary.json``, the runs ``open_loop.npz``
(optimal torques alone, no disturbances, no feedback), ``preshaped_pd.npz``
(eq. 19 with disturbances), ``pd.npz`` (the baseline) and ``zvd_pd.npz`` (a
ZVD-shaped rigid reference under the PD of eq. 19, ``shaped_pd``), the figures
(``report.runs``), ``report.md`` and ``replay.html``.  Every number of the summary
is recomputable from the saved runs (tests/test_paper.py recomputes them).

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
from dataclasses import asdict
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from flexarm_pin.control.controllers import JointPD, JointReference, TorqueTable, check_gains
from flexarm_pin.control.trajectories import TipPath, linear_path, parabolic_path
from flexarm_pin.core.fileio import write_text_atomic
from flexarm_pin.core.provenance import provenance
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.preshape.gauss_newton import Linearization
from flexarm_pin.preshape.optimize import IterationLog, ShapingProblem, ShapingResult, optimize_shaping
from flexarm_pin.preshape.shaping import make_basis
from flexarm_pin.simulation.integrate import resolved_stepping, simulate
from flexarm_pin.simulation.results import RunResult
from flexarm_pin.simulation.stepping import Stepping
from flexarm_pin.studies.shaped_pd import shaped_pd_run

CASES = ("linear", "parabolic")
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
# Pre-shaping counts as effective when its open-loop tip error is at most this fraction of tau_0's alone.
CLEARLY_BELOW = 0.5
# Accuracy the task-time study asks of pre-shaped + PD; a task whose best correction within a torque bound
# misses it is reported as not done under that bound.
TASK_TIP_ERROR = 0.05
# Continuation in t_f: a task whose rigid torques alone put the tip more than CONTINUATION_ERROR (of the
# reach) off is first solved at t_f / CONTINUATION_FACTOR^k, the slowest such rung that tau_0 alone tracks
# within it (at most CONTINUATION_RUNGS rungs), each rung's correction rescaled to start the next faster one.
# Measured on 2 x 99 rods (studies/README.md): straight line at 0.6 s, direct 74 % open-loop error, through
# 1.0 and 0.8 s 1.6 %; rigid torques alone 13 % at the paper's t_f and 121-133 % at 0.6 s.
CONTINUATION_ERROR = 0.2
CONTINUATION_FACTOR = 0.8
CONTINUATION_RUNGS = 4  # slower t_f tried for the first rung
CONTINUATION_MIN_STEP = 0.05  # s, smallest step down in t_f chosen by the rescaled start's tracking
# A rung whose search leaves the tip more than CONTINUATION_ON_TRACK (of the reach) off and J above
# CONTINUATION_GROWTH times the last kept rung's has left the good basin: it is dropped and the step from the
# last rung kept is halved (down to CONTINUATION_MIN_REFINE), at most CONTINUATION_RETRIES times; after a kept
# rung the step may double again.  Measured on 2 x 99 rods (studies/README.md): the parabola at 0.6 s went from
# 0.68 s (J = 8e-3) to 0.62 s at J = 0.42 (about 17 %); kept rungs grow J by a factor 1.2-3 per step.
CONTINUATION_ON_TRACK = 0.05
CONTINUATION_GROWTH = 4.0
CONTINUATION_MIN_REFINE = 0.01  # s
CONTINUATION_RETRIES = 6
CONTINUATION_RETRY = 0.1  # a direct search that leaves J above this fraction of tau_0's is redone by continuation
RUNG_TOLERANCE = 1e-2  # optimizer tolerance on the intermediate rungs (a start, not a result)
TOLERANCE = 1e-3  # of the final optimization (optimize_shaping's default)

Progress = Callable[[str], None]


def case_path(case: str, arm: ArmParams, *, t_f: float | None = None, extension: float = 0.5) -> TipPath:
    """The desired tip path of a paper case on ``arm``'s two links (eq. 20 or 22).

    ``t_f`` defaults to the paper's (1 s linear, 1.25 s parabolic); ``extension`` (s)
    is the time past t_f with the end point held.
    """
    if case not in CASES:
        raise ValueError(f"case must be one of {CASES}, got {case!r}")
    if arm.n_links != 2:
        raise ValueError(f"the paper's cases need a two-link arm, got {arm.n_links} links")
    make = linear_path if case == "linear" else parabolic_path
    kw = {"extension": extension} if t_f is None else {"extension": extension, "t_f": t_f}
    return make(arm.links[0].length, arm.links[1].length, **kw)


def max_rel_tip_error(run: RunResult) -> float:
    """max_t |tip - tip_desired| / (l1 + l2) of a run (dimensionless)."""
    return float(np.max(run.relative_tip_error()))


@threadpool_limits.wrap(limits=1, user_api="blas")  # small matrices: a second BLAS thread only waits on a busy machine
def run_case(
    case: str,
    *,
    arm: ArmParams | None = None,
    t_f: float | None = None,
    extension: float = 0.5,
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
    workers: int = 2,
    stepping: Stepping | None = None,
    out_dir: str | Path | None = None,
    progress: Progress | None = None,
) -> dict:
    """Run one paper case end to end and return its summary (with single-threaded BLAS, see ``cli.main``).

    Parameters
    ----------
    case : {"linear", "parabolic"}
        Eq. 20 or eq. 22.
    arm : ArmParams, optional
        A two-link arm; the paper's (2 x 99 rods) by default.
    t_f : float, optional
        Task time, s; the paper's by default.
    extension : float
        Time past t_f, s, simulated and integrated in J with the end point held.
    kp, kd : pair of float
        Gains of eq. 19, N m/rad and N m s/rad.
    kd_pd : pair of float
        Derivative gains of the plain-PD baseline (its K_P is ``kp``), N m s/rad.
    disturbances : Disturbances
        Acting on both closed loops; friction and cogging with the paper's
        values (``PAPER_DISTURBANCES``) by default.  The optimization and the open loop have none.
    basis : {"monomial", "legendre", "bspline"}
        Functions p_h of eq. 17.
    degree : int, optional
        n_d (n_d + 1 functions per motor); ``DEFAULT_DEGREE`` (12 linear, 16 parabolic)
        by default.  The paper's 6 and 8 leave about 5 % open-loop tip error on our model.
    optimizer : {"gauss_newton", "least_squares", "nelder_mead"}
        Gauss-Newton linearizes 2 x 20 and 2 x 30-rod copies of the arm for its
        Jacobians (``gauss_newton.Linearization``) and, for fast tasks, continues in t_f
        (``CONTINUATION_ERROR``).
    max_evaluations : int, optional
        Simulation budget of the optimizer (see ``optimize_shaping``), per rung of a continuation.
    max_torque : pair of float, optional
        Bound on the peak |tau_i| of each pre-shaped torque, N m (Gauss-Newton only).
    tolerance : float
        The optimizer's relative tolerance on J (see ``optimize_shaping``).
    workers : int
        Processes for the least-squares Jacobian (0 to 2).
    stepping : stepping.Fixed or stepping.Adaptive, optional
        Of ``integrate.simulate`` in every run; its default otherwise.
    out_dir : path, optional
        Where to write the summary, runs, figures, report and replay; nothing is
        written if omitted.  An interrupted optimization leaves its checkpoint
        there, and the next run in the same directory resumes from it.
    progress : callable (str) -> None, optional
        Receives one line per optimizer iteration and per stage.

    Returns
    -------
    dict
        The summary (the keys of ``summary.json``): ``max_rel_tip_error_preshaped_pd``,
        ``max_rel_tip_error_pd``, ``max_rel_tip_error_open_loop``,
        ``max_rel_tip_error_rigid_open_loop`` (tau_0 alone), ``coefficients``
        (per motor, lowest first: of t^h for the polynomial bases, else of the
        basis), ``cost`` (J of the open-loop run), ``converged``, ``effective``
        (open-loop error at most ``CLEARLY_BELOW`` of tau_0's), ``feasible`` (False:
        no correction keeps the torques within ``max_torque``, or the best within it
        leaves pre-shaped + PD above ``TASK_TIP_ERROR``), ``warnings`` (one line
        each), ``wall_time_s``, and the settings.  Without a correction within the
        bound the error keys are None and no runs are written.

    Raises
    ------
    KeyboardInterrupt
        If the optimization was interrupted (its checkpoint is kept in ``out_dir``).
    """
    start = time.perf_counter()
    say = progress or (lambda line: None)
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
    checkpoint = None if out_dir is None else out_dir / CHECKPOINT
    result, rungs = _preshape(
        model, params, case, path, problem, rigid_open_loop, optimizer=optimizer, max_evaluations=max_evaluations,
        tolerance=tolerance, workers=workers, checkpoint=checkpoint, say=say, data=data,
    )  # fmt: skip
    meta = {**rigid_open_loop.meta, "case": path.kind, "t_f": path.t_f, "extension": path.extension, "run": "rigid_open_loop"}
    rigid = rigid_open_loop.replace(ends_desired=problem.ends_desired, meta=meta)
    if result.status == "infeasible":
        summary = _infeasible_summary(case, path, problem, result, rigid, rungs, params, time.perf_counter() - start)
        runs = {"rigid_open_loop": rigid}
    else:
        say("simulating: open loop, pre-shaped + PD, plain PD")
        runs = _simulate_runs(model, problem, result.x, path, gains, disturbances, open_run=result.get("trajectory"), data=data)
        runs["rigid_open_loop"] = rigid
        summary = _summary(case, path, problem, result, runs, gains, disturbances, params, time.perf_counter() - start)
        summary["continuation"] = rungs
    summary["stepping"] = resolved_stepping(model, problem.stepping)  # every default filled in
    summary["provenance"] = provenance(integrator=summary["stepping"])
    if out_dir is not None:
        if result.status == "infeasible":
            out_dir.mkdir(parents=True, exist_ok=True)
        else:
            _write_outputs(out_dir, summary, runs, model, say, data=data)
        (out_dir / CHECKPOINT).unlink(missing_ok=True)
        for saved in out_dir.glob(f"{Path(CHECKPOINT).stem}_rung*{Path(CHECKPOINT).suffix}"):
            saved.unlink()
        summary["wall_time_s"] = time.perf_counter() - start
        write_text_atomic(out_dir / "summary.json", json.dumps(summary, indent=2) + "\n")
    return summary


def _preshape(
    model, params, case, path, problem, rigid_open_loop, *, optimizer, max_evaluations, tolerance, workers, checkpoint, say, data
):
    """The optimization of a case; through slower rungs of t_f first when tau_0 alone tracks badly.

    A task whose tau_0 alone tracks within CONTINUATION_ERROR is solved directly; if
    that leaves J above CONTINUATION_RETRY of tau_0's, by continuation as well (the
    better result is kept).  The slowest rung is the first of t_f / CONTINUATION_FACTOR^k whose tau_0 alone
    tracks within CONTINUATION_ERROR; from there each rung steps down by
    CONTINUATION_FACTOR, or less (halving the step, at least CONTINUATION_MIN_STEP)
    until the previous rung's rescaled correction tracks within CONTINUATION_ERROR
    at the faster t_f.  A rung (the final search included) whose search leaves the tip
    more than CONTINUATION_ON_TRACK off and J above CONTINUATION_GROWTH times the last
    kept rung's is dropped ("dropped" in its record) and the
    step from the last rung kept halved, at most CONTINUATION_RETRIES times and down to
    CONTINUATION_MIN_REFINE; each rung kept lets the step double again.  Returns the
    best final result (never worse than tau_0 alone, x = 0, when that is within the
    torque bound) and one record per search.
    """

    def report_iteration(entry: IterationLog) -> None:
        say(f"  iteration {entry.iteration:3d}: J = {entry.cost:.6g}, {entry.nfev} simulations, {entry.elapsed_s:.1f} s")

    kw = {"method": optimizer, "arm": model, "workers": workers, "progress": report_iteration, "data": data}
    if optimizer == "gauss_newton":
        kw["linearization"] = Linearization.of_arm(params, model=model)

    def rung_problem(t_f: float) -> ShapingProblem:
        if t_f == path.t_f:
            return problem
        return _problem_for(problem, case_path(case, params, t_f=t_f, extension=path.extension), model)

    def tracks(rung: ShapingProblem, x) -> bool:
        return _rel_tip_error(rung, rung.simulate(model, x, data=data, signals=False), params.reach) <= CONTINUATION_ERROR

    def on_track(rung: ShapingProblem, res: ShapingResult, cost_kept: float) -> bool:
        if res.cost <= CONTINUATION_GROWTH * cost_kept:
            return True
        if not np.isfinite(res.cost):
            return False
        run = res.get("trajectory")
        run = rung.simulate(model, res.x, data=data, signals=False) if run is None else run
        return _rel_tip_error(rung, run, params.reach) <= CONTINUATION_ON_TRACK

    def search(rung: ShapingProblem, x0, *, tolerance: float, checkpoint: Path | None, start_run=None) -> ShapingResult:
        res = optimize_shaping(
            rung, x0=x0, max_evaluations=max_evaluations, tolerance=tolerance, checkpoint=checkpoint, start_run=start_run, **kw
        )
        if res.status == "interrupted":
            raise KeyboardInterrupt
        return res

    def final(x0) -> ShapingResult:
        start_run = rigid_open_loop if x0 is None and gauss_newton else None  # tau_0 alone: simulated already
        res = search(problem, x0, tolerance=tolerance, checkpoint=checkpoint, start_run=start_run)
        say(f"  {res.status}: J = {res.cost:.6g} after {res.nit} iterations, {res.wall_time_s:.1f} s")
        return res

    gauss_newton, resumed = optimizer == "gauss_newton", checkpoint is not None and checkpoint.exists()
    cost_rigid = problem.cost_of(rigid_open_loop.ends)
    rungs, result = [], None
    if not gauss_newton or resumed or _rel_tip_error(problem, rigid_open_loop, params.reach) <= CONTINUATION_ERROR:
        result = final(None)
        rungs.append(_rung_record(problem, result))
        if gauss_newton and not resumed and result.cost > CONTINUATION_RETRY * cost_rigid:
            say(f"the direct search left J above {CONTINUATION_RETRY:g} of tau_0's: continuing down from slower task times")
            if checkpoint is not None:
                checkpoint.unlink(missing_ok=True)  # the continuation's final search starts afresh from its own start
        else:
            return result, rungs
    t_f = path.t_f
    for _ in range(CONTINUATION_RUNGS):
        t_f /= CONTINUATION_FACTOR
        if tracks(rung_problem(t_f), np.zeros(problem.n_parameters)):
            break
    kept, x = rung_problem(t_f), None  # the last rung kept and its correction (None: tau_0 alone)
    faster, step, ceiling, retries, best, cost_kept = kept, 0.0, np.inf, 0, None, np.inf
    while True:
        is_final = faster is problem
        x0 = None if x is None else _rescaled(kept, x, faster)
        say(f"continuation: t_f = {faster.basis.t_f:.4g} s")
        if is_final:
            res = final(x0)
        else:
            saved = None if checkpoint is None else rung_checkpoint(checkpoint, len(rungs) + 1)
            res = search(faster, x0, tolerance=RUNG_TOLERANCE, checkpoint=saved)
        rungs.append(_rung_record(faster, res))
        if is_final and (best is None or res.cost < best.cost):
            best = res
        if (
            x is not None
            and retries < CONTINUATION_RETRIES
            and step > CONTINUATION_MIN_REFINE
            and not on_track(faster, res, cost_kept)
        ):
            retries, ceiling = retries + 1, step / 2.0
            rungs[-1]["dropped"] = True
            say(f"  the search at t_f = {faster.basis.t_f:.4g} s left the good basin: back to {kept.basis.t_f:.4g} s")
            if is_final and checkpoint is not None:
                checkpoint.unlink(missing_ok=True)
        elif is_final:
            break
        else:
            kept, x, cost_kept, ceiling = faster, res.x, res.cost, 2.0 * ceiling
        t_kept = kept.basis.t_f
        step = min(ceiling, t_kept * (1.0 - CONTINUATION_FACTOR))
        while True:
            faster = rung_problem(max(path.t_f, t_kept - step))
            if step <= CONTINUATION_MIN_STEP or tracks(faster, _rescaled(kept, x, faster)):
                break
            step /= 2.0
    continued = best
    if result is not None and result.cost <= continued.cost:
        return result, rungs  # the direct search's, better after all
    if continued.cost > cost_rigid and problem.torque_excess(np.zeros(problem.n_parameters)) <= 0:
        say("  the continuation ended above tau_0 alone: keeping tau_0")
        zero = np.zeros(problem.n_parameters)
        continued.update(x=zero, coefficients=problem.coefficients(zero), cost=cost_rigid, trajectory=rigid_open_loop)
    return continued, rungs


def rung_checkpoint(checkpoint: Path, i: int) -> Path:
    """The checkpoint of rung i (from 1, slowest first) of a continuation beside the case's own."""
    return checkpoint.with_name(f"{checkpoint.stem}_rung{i}{checkpoint.suffix}")


def _problem_for(problem: ShapingProblem, path: TipPath, model) -> ShapingProblem:
    """The problem of ``path`` with the same basis kind and degree, weights, sampling, stepping and torque bound."""
    basis = make_basis(problem.basis.name, degree=problem.basis.degree, t_f=path.t_f)
    return ShapingProblem.from_path(
        model, path, basis, weights=problem.weights, output_dt=float(problem.t[1] - problem.t[0]),
        stepping=problem.stepping, max_torque=problem.max_torque,
    )  # fmt: skip


def _rescaled(source: ShapingProblem, x, target: ShapingProblem) -> np.ndarray:
    """Coefficients of ``target`` whose correction is ``source``'s in normalized time t / t_f, scaled by (t_f,s / t_f,t)^2.

    The rigid torques scale as 1 / t_f^2 along the same normalized path; the correction is given the same scaling.
    """
    ratio = source.basis.t_f / target.basis.t_f
    inside = target.t <= target.basis.t_f
    goal = ratio**2 * source.basis.correction(target.t[inside] * ratio, source.coefficients(x))
    unit = target.basis.correction(target.t[inside], np.eye(target.basis.size))
    return np.linalg.lstsq(unit, goal, rcond=None)[0].T.ravel()


def _rung_record(problem: ShapingProblem, result: ShapingResult) -> dict:
    return {
        "t_f": float(problem.basis.t_f),
        "status": result.status,
        "cost": float(result.cost),
        "cost_start": float(result.cost_start),
        "iterations": int(result.nit),
        "simulations": int(result.nfev),
        "wall_time_s": float(result.wall_time_s),
    }


def _rel_tip_error(problem: ShapingProblem, run: RunResult, reach: float) -> float:
    """max_t |tip - tip_d| / reach of an open-loop run of ``problem``."""
    ends = run.ends
    return float(np.max(np.linalg.norm(ends[:, -1] - problem.ends_desired[:, -1], axis=1)) / reach)


def _simulate_runs(
    model, problem: ShapingProblem, x, path: TipPath, gains, disturbances, *, open_run=None, data=None
) -> dict[str, RunResult]:
    """The runs of a case: open loop, eq. 19 on the open loop's joint path, plain PD on the rigid one,
    and the ZVD-shaped rigid reference under the PD of eq. 19 (``shaped_pd``).

    ``open_run``: the open-loop run under ``problem.torques(x)`` if already simulated (the optimizer's).
    """
    t, motor = problem.t, model.motor_v
    data = model.create_data() if data is None else data
    meta = {"case": path.kind, "t_f": path.t_f, "extension": path.extension}
    open_run = problem.simulate(model, x, data=data) if open_run is None else open_run.with_signals(model, data)
    shaping = {"tau_rigid": problem.tau_rigid, "coefficients": problem.coefficients(x), "basis": problem.basis.name}
    open_loop = open_run.replace(ends_desired=problem.ends_desired, meta={**open_run.meta, **meta, "run": "open_loop", **shaping})
    # eq. 19: the desired joint path is the off-line (open-loop) run with the optimal torques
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
        )
        extra = {"run": name, "kp": gains["kp"], "kd": kd, "disturbances": asdict(disturbances)}
        runs[name] = run.replace(meta={**run.meta, **meta, **extra})
    runs["zvd_pd"] = shaped_pd_run(
        model, path, kp=gains["kp"], kd=gains["kd"], disturbances=disturbances, stepping=problem.stepping,
        output_dt=problem.output_dt, data=data,
    )  # fmt: skip
    if any(run.status == "interrupted" for run in runs.values()):
        raise KeyboardInterrupt
    return runs


def _summary(
    case, path: TipPath, problem: ShapingProblem, result, runs, gains, disturbances, params: ArmParams, wall: float
) -> dict:
    basis = problem.basis
    coefficients = basis.power_coefficients(result.coefficients) if basis.polynomial else result.coefficients
    names = ("preshaped_pd", "pd", "open_loop", "zvd_pd", "rigid_open_loop")
    errors = {f"max_rel_tip_error_{name}": max_rel_tip_error(runs[name]) for name in names}
    out = {
        "case": case,
        **errors,
        "coefficients": coefficients.tolist(),
        "coefficients_form": "monomial t^h, t in s" if basis.polynomial else f"{basis.name} basis",
        "basis_coefficients": result.coefficients.tolist(),
        "cost": problem.cost_of(runs["open_loop"].ends),
        "cost_rigid": problem.cost_of(runs["rigid_open_loop"].ends),
        "zvd": {
            **runs["zvd_pd"].meta["design_mode"],
            "delay_s": float(runs["zvd_pd"].meta["shaper"]["times_s"][-1]),
            "duration_s": float(runs["zvd_pd"].t[-1]),
        },
        **_verdict(problem, result, errors),
        "peak_torque_preshaped": np.max(np.abs(problem.torques(result.x)), axis=0).tolist(),
        "wall_time_s": wall,
        **_settings(path, problem, result, params),
        "kp": gains["kp"].tolist(),
        "kd": gains["kd"].tolist(),
        "kd_pd": gains["kd_pd"].tolist(),
        "disturbances": asdict(disturbances),
        "paper": {
            "max_rel_tip_error_preshaped_pd": PAPER_MAX_REL_TIP_ERROR_PRESHAPED_PD,
            "max_rel_tip_error_pd": PAPER_MAX_REL_TIP_ERROR_PD,
            "coefficients": [list(row) for row in PAPER_COEFFICIENTS[case]],
        },
    }
    return out


def _infeasible_summary(
    case, path: TipPath, problem: ShapingProblem, result, rigid: RunResult, rungs, params: ArmParams, wall: float
) -> dict:
    """The summary of a task whose torques cannot stay within max_torque: no correction, no closed-loop runs."""
    skipped = ("preshaped_pd", "pd", "open_loop", "zvd_pd")
    errors: dict[str, float | None] = {f"max_rel_tip_error_{name}": None for name in skipped}
    errors["max_rel_tip_error_rigid_open_loop"] = max_rel_tip_error(rigid)
    return {
        "case": case,
        **errors,
        "coefficients": None,
        "cost": None,
        "cost_rigid": problem.cost_of(rigid.ends),
        **_verdict(problem, result, errors),
        "peak_torque_rigid": np.max(np.abs(problem.tau_rigid), axis=0).tolist(),
        "wall_time_s": wall,
        **_settings(path, problem, result, params),
        "continuation": rungs,
    }


def _verdict(problem: ShapingProblem, result, errors: dict) -> dict:
    """converged, effective, feasible and the warnings of a result."""
    bound = None if problem.max_torque is None else tuple(float(x) for x in problem.max_torque)
    converged = result.status == "converged"
    warnings = []
    if result.status == "infeasible":
        feasible, effective = False, False
        warnings.append(f"infeasible under the torque limit {bound} N m: no correction keeps the torques within it")
    else:
        open_loop, rigid = errors["max_rel_tip_error_open_loop"], errors["max_rel_tip_error_rigid_open_loop"]
        effective = open_loop <= CLEARLY_BELOW * rigid
        feasible = bound is None or errors["max_rel_tip_error_preshaped_pd"] <= TASK_TIP_ERROR
        if not converged:
            warnings.append(f"the optimizer did not converge ({result.status}: {result.message})")
        if not effective:
            warnings.append(
                f"pre-shaping is not clearly better than tau_0 alone: open-loop tip error {100 * open_loop:.2f} % "
                f"against {100 * rigid:.2f} % (more than {CLEARLY_BELOW:g} of it)"
            )
        if not feasible:
            warnings.append(
                f"infeasible under the torque limit {bound} N m: the best correction found within it leaves "
                f"pre-shaped + PD {100 * errors['max_rel_tip_error_preshaped_pd']:.2f} % off (above {100 * TASK_TIP_ERROR:g} %)"
            )
    return {"converged": converged, "effective": effective, "feasible": feasible, "max_torque": bound, "warnings": warnings}


def _settings(path: TipPath, problem: ShapingProblem, result, params: ArmParams) -> dict:
    basis = problem.basis
    return {
        "basis": basis.name,
        "degree": int(basis.degree),
        "optimizer": result.method,
        "optimization": {
            "status": result.status,
            "message": result.message,
            "iterations": int(result.nit),
            "simulations": int(result.nfev),
            "jacobians": int(result.get("jacobians", 0)),
            "wall_time_s": float(result.wall_time_s),
            "log": [asdict(e) for e in result.log],
        },
        "t_f": path.t_f,
        "extension": path.extension,
        "elbow": path.elbow,
        "weights": problem.weights.tolist(),
        "segments": [link.segments for link in params.links],
        "output_dt": float(problem.output_dt),
    }


def _write_outputs(out_dir: Path, summary: dict, runs: dict[str, RunResult], model: ArmModel, say: Progress, *, data) -> None:
    from flexarm_pin.report.paper import write_case_report

    # zlib releases the GIL: the runs are compressed beside the figures (on the second core, if free)
    with ThreadPoolExecutor(max_workers=1) as pool:
        saved = [pool.submit(run.save, out_dir / f"{name}.npz") for name, run in runs.items()]
        write_case_report(out_dir, summary, runs, arm=model, progress=say, data=data)
        for future in saved:
            future.result()
