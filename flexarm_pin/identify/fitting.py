"""Identification: fit arm and sensor parameters to measured records (least squares over simulated runs).

identify config (``identify.config``) -> IdentifyProblem (``identify.problem``): coordinates z -> arm, sensors -> one run per
record (its measured motor angles prescribed, or its torques applied) -> sensor models -> residuals
-> scipy ``least_squares`` (``optimize``'s evaluator: parallel Jacobian, checkpoint) -> ``IdentifyResult``

Residuals: r = (measured - sensor(simulated)) / sigma per sample, over every record's fit window,
samples where the measurement is NaN left out.  sigma, per record and signal, is the noise level:
the one the config gives, or estimated from the record's high-frequency content, the fourth
differences of the measured samples (``records.noise_level``).  Coordinates: ln(value) for positive
parameters, value / (upper - lower) for the others, bounds mapped alike.  The fit's runs take
fixed steps (a smooth cost for the finite-difference Jacobian); ``discretization_check`` reruns the
fitted arm with tight adaptive steps and compares.

The start: the modal pre-fit (``prefit``).  Statistics (``statistics``):
Cov(z) = s^2 (J^T J)^-1 with J the Jacobian of r at the optimum and s^2 = |r|^2 / (m - p) the
residual variance; log coordinates give relative standard errors directly; an identifiability
verdict per parameter.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from flexarm_pin.errors import ConfigError
from flexarm_pin.identify.prefit import modal_prefit, prefit_start
from flexarm_pin.identify.problem import IdentifyProblem, IdentifyResult
from flexarm_pin.identify.records import window_slice
from flexarm_pin.preshape.optimize import Evaluator, IterationLog, Tracker, resume, trust_region
from flexarm_pin.simulation.integrate import SimulationDiverged
from flexarm_pin.simulation.results import RunResult
from flexarm_pin.simulation.stepping import Adaptive

CHECK_TOL = 1e-8  # m, local tip error of the discretization check's adaptive runs
SHIFT_LIMIT = 0.5  # a parameter moved by more than this many standard errors by the fit's fixed steps: a warning


def fit(
    problem: IdentifyProblem,
    *,
    checkpoint=None,
    progress: Callable[[IterationLog], None] | None = None,
    z0: np.ndarray | None = None,
) -> IdentifyResult:
    """Least squares of r(z) from the pre-fit start (or z0), within the bounds; resumes from ``checkpoint``.

    Ctrl-C (a ``KeyboardInterrupt``, ``SimulationInterrupted`` from a run among them) propagates,
    the best point so far kept in ``checkpoint``.
    """
    spec = problem.spec
    prefit = modal_prefit(problem) if spec.prefit == "modal" and z0 is None else {"applied": False, "reason": "off"}
    start = prefit_start(problem, prefit) if z0 is None else np.asarray(z0, dtype=float)
    lower, upper = problem.bounds
    tracker = Tracker(problem, "identify", checkpoint, progress, start)
    resume(tracker)
    tracker.start = time.perf_counter()
    evaluator = Evaluator(problem, spec.workers)
    try:
        try:
            evaluator.residuals(np.clip(tracker.x_best, lower, upper))
        except SimulationDiverged as e:
            raise ConfigError(diverged_message(e)) from e
        res = trust_region(
            problem, evaluator, tracker, np.clip(tracker.x_best, lower, upper), spec.max_evaluations, spec.tolerance,
            bounds=(lower, upper),
        )  # fmt: skip
    finally:
        evaluator.close()
    status = "converged" if res.success else "max_evaluations"
    message, z, jac = str(res.message), res.x, res.jac
    return IdentifyResult(
        keys=tuple(problem.keys),
        start=problem.values(start),
        nominal=np.array([p.start for p in spec.parameters]),
        values=problem.values(z),
        z=np.array(z),
        jacobian=np.asarray(jac),
        cost=float(2.0 * res.cost),
        cost_start=tracker.cost_start,
        status=status,
        message=message,
        nfev=tracker.nfev,
        n_iterations=len(tracker.log),
        wall_time_s=time.perf_counter() - tracker.start,
        prefit=prefit,
        log=tuple(tracker.log),
    )


def discretization_check(problem: IdentifyProblem, result: IdentifyResult, runs: list[RunResult]) -> dict:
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
