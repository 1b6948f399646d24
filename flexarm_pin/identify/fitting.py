"""Identification: fit arm and sensor parameters to measured records (least squares over simulated runs).

identify config (``identify.config``) -> IdentifyProblem (``identify.problem``): coordinates z -> arm, sensors -> one run per
record (its measured motor angles prescribed, or its torques applied) -> sensor models -> residuals
-> scipy ``least_squares`` (``evaluation.IdentifyEvaluator``: a sensor parameter's Jacobian column from the same runs,
the arm's columns on the workers; checkpoint) -> ``IdentifyResult``

Residuals: r = (measured - sensor(simulated)) / sigma per sample, over every record's fit window,
samples where the measurement is NaN left out.  sigma, per record and signal, is the noise level
(``problem.record_noise``): the one the config gives, the spread over a bias window at rest, or, for an
unfiltered signal, the fourth differences of the fit window's samples (``records.noise_level``).
The fit's runs stop at each record's fit window's end; held-out records (role "validation") and
the validation windows are simulated after the fit (``runs(..., through="end")``).  Coordinates: ln(value) for positive
parameters, value / (upper - lower) for the others, bounds mapped alike.  The fit's runs take
fixed steps (a smooth cost for the finite-difference Jacobian); ``discretization_check`` reruns the
fitted arm with tight adaptive steps and compares.

The start: the modal pre-fit (``prefit``).  Statistics (``statistics``):
Cov(z) = s^2 (J^T J)^-1 with J the Jacobian of r at the optimum and s^2 = |r|^2 / (m - p) the
residual variance, and the HAC sandwich for correlated residuals; log coordinates give relative
standard errors directly; an identifiability verdict per parameter.  ``fit_starts``: the
multi-start ([fit] starts) over a Latin hypercube within the bounds, the starts on the workers.
"""

from __future__ import annotations

import multiprocessing
import signal
import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from flexarm_pin.errors import ConfigError
from flexarm_pin.identify.evaluation import IdentifyEvaluator
from flexarm_pin.identify.prefit import modal_prefit, prefit_start
from flexarm_pin.identify.problem import IdentifyProblem, IdentifyResult
from flexarm_pin.identify.records import window_slice
from flexarm_pin.preshape.common import START_METHOD
from flexarm_pin.preshape.optimize import IterationLog, Tracker, resume, trust_region
from flexarm_pin.simulation.integrate import SimulationDiverged
from flexarm_pin.simulation.results import RunResult
from flexarm_pin.simulation.stepping import Adaptive

CHECK_TOL = 1e-8  # m, local tip error of the discretization check's adaptive runs
TRIAL_POINTS = 10  # scipy's budget of trial points per allowed iteration (rejected steps included): iterations stop first
SHIFT_LIMIT = 0.5  # a parameter moved by more than this many standard errors by the fit's fixed steps: a warning


def fit(
    problem: IdentifyProblem,
    *,
    checkpoint=None,
    progress: Callable[[IterationLog], None] | None = None,
    z0: np.ndarray | None = None,
    workers: int | None = None,
) -> IdentifyResult:
    """Least squares of r(z) from the pre-fit start (or z0), within the bounds; resumes from ``checkpoint``.

    ``workers``: processes for the Jacobian's columns (``[fit] workers`` if omitted; the result does
    not depend on it).  Ctrl-C (a ``KeyboardInterrupt``, ``SimulationInterrupted`` from a run among
    them) propagates, the best point so far kept in ``checkpoint``.
    """
    spec = problem.spec
    prefit = modal_prefit(problem) if spec.prefit == "modal" and z0 is None else {"applied": False, "reason": "off"}
    start = prefit_start(problem, prefit) if z0 is None else np.asarray(z0, dtype=float)
    lower, upper = problem.bounds
    tracker = Tracker(problem, "identify", checkpoint, progress, start)
    resume(tracker)
    tracker.start = time.perf_counter()
    evaluator = IdentifyEvaluator(problem, spec.workers if workers is None else workers)
    try:
        try:
            evaluator.residuals(np.clip(tracker.x_best, lower, upper))
        except SimulationDiverged as e:
            raise ConfigError(diverged_message(e)) from e
        res = trust_region(
            problem, evaluator, tracker, np.clip(tracker.x_best, lower, upper), TRIAL_POINTS * spec.max_iterations,
            spec.tolerance, bounds=(lower, upper), max_iterations=spec.max_iterations,
        )  # fmt: skip
    finally:
        evaluator.close()
    status = "converged" if res.success else "max_iterations"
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
        n_jacobians=evaluator.jacobians,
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
    problem: IdentifyProblem,
    *,
    checkpoint=None,
    progress: Callable[[IterationLog], None] | None = None,
    on_start: Callable[[int, IdentifyResult | None], None] | None = None,
) -> tuple[IdentifyResult, dict | None]:
    """``fit`` from the pre-fit start and, with ``[fit] starts = N``, from N - 1 Latin-hypercube points.

    The first start runs here (its Jacobian's columns on ``[fit] workers`` processes, with
    ``progress`` and ``checkpoint``), the others on ``[fit] workers`` processes, one start each, each
    fit serial (``start_fits``): the same fits, to the last bit, whatever the number of workers.
    ``on_start(k, result)`` is called as start k (2 .. N, in order) ends (None: its run diverged).

    Returns the best fit (with its own counts) and, for N > 1, ``multistart``: each start's values,
    fitted values, cost, status and simulations (of each record; ``simulations``: of every start and
    record); the distinct minima (``distinct_minima`` in the best fit's white standard errors), best
    first, with their costs and parameters; and whether the best two are statistically
    indistinguishable: their cost difference, in residual variances, below the 95 % quantile of
    chi^2 with p degrees of freedom (a likelihood-ratio test).  The checkpoint serves the first start only;
    Ctrl-C propagates from any start, as from ``fit`` (the workers stopped).
    """
    from scipy.stats import chi2

    from flexarm_pin.identify.statistics import covariance

    spec = problem.spec
    first = fit(problem, checkpoint=checkpoint, progress=progress)
    if spec.starts == 1:
        return first, None
    fits = [first, *start_fits(problem, latin_hypercube(problem, spec.starts - 1, spec.seed), spec.workers, on_start)]
    numbered = [(k + 1, r) for k, r in enumerate(fits) if r is not None]  # a start whose run diverges: no fit from it
    results = [r for _, r in numbered]
    best = min(results, key=lambda r: r.cost)
    cov_z, s2 = covariance(best.jacobian, best.cost)
    groups = distinct_minima(np.array([r.z for r in results]), np.array([r.cost for r in results]), np.sqrt(np.diag(cov_z)))
    minima = [
        {"cost": results[g[0]].cost, "values": results[g[0]].values.tolist(), "starts": [numbered[k][0] for k in g]}
        for g in groups
    ]
    p = len(problem.keys)
    threshold = float(chi2.ppf(0.95, p))
    gap = (minima[1]["cost"] - minima[0]["cost"]) / s2 if len(minima) > 1 and s2 > 0 else None
    runs = [
        {
            "start": k, "start_values": r.start.tolist(), "values": r.values.tolist(), "cost": r.cost,
            "status": r.status, "simulations": r.nfev,
        }
        for k, r in numbered
    ]  # fmt: skip
    summary = {
        "starts": spec.starts, "seed": spec.seed, "workers": spec.workers, "keys": list(problem.keys), "runs": runs,
        "minima": minima, "simulations": sum(r.nfev for r in results) * sum(rec.role == "fit" for rec in spec.records),
        "cost_gap_over_variance": gap, "chi2_95": threshold,
        "best_two_indistinguishable": gap is not None and gap < threshold,
    }  # fmt: skip
    return replace(best, prefit=first.prefit), summary  # the pre-fit served the first start


def start_fits(
    problem: IdentifyProblem,
    points: np.ndarray,
    workers: int,
    on_start: Callable[[int, IdentifyResult | None], None] | None = None,
) -> list[IdentifyResult | None]:
    """A serial ``fit`` from each row of ``points`` (z, (n, p)), in order; None where its start's run diverges.

    With ``workers`` > 1 the fits run on that many processes (forked where the platform can), one
    fit each at a time (a single fit: here, its Jacobian's columns on the workers); ``on_start(k, result)``
    as fit k (from 2: the first start is ``fit_starts``'s own) ends.
    """
    if workers <= 1 or len(points) <= 1:
        out = []
        for k, z0 in enumerate(points, start=2):
            out.append(_fit_or_none(problem, z0, workers))
            if on_start is not None:
                on_start(k, out[-1])
        return out
    context = multiprocessing.get_context(START_METHOD)
    with context.Pool(min(workers, len(points)), initializer=_init_start_worker, initargs=(problem,)) as pool:
        out = []
        for k, r in enumerate(pool.imap(_start_worker_fit, list(points)), start=2):  # in order: deterministic
            out.append(r)
            if on_start is not None:
                on_start(k, r)
        return out  # leaving the block terminates the workers: at once after Ctrl-C


def _fit_or_none(problem: IdentifyProblem, z0: np.ndarray, workers: int = 0) -> IdentifyResult | None:
    try:
        return fit(problem, z0=z0, workers=workers)
    except ValueError:  # a start whose run diverges (ConfigError): no fit from it
        return None


_START_PROBLEM: IdentifyProblem | None = None  # a start worker's problem, set once by its initializer


def _init_start_worker(problem: IdentifyProblem) -> None:
    global _START_PROBLEM
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and stops the workers
    _START_PROBLEM = problem


def _start_worker_fit(z0: np.ndarray) -> IdentifyResult | None:
    assert _START_PROBLEM is not None, "_init_start_worker runs first in every worker"
    return _fit_or_none(_START_PROBLEM, z0)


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
