"""The result of a paper case (``paper.run_case``): a typed record whose fields are the keys of ``summary.json``.

    runs of a case (studies.paper) -> [this module] -> summary.json, report.md (paper_report), sweep metrics

docs/formats.md describes ``summary.json``; ``CaseResult.to_summary`` writes its keys in that
order, and leaves out the keys a task infeasible under its torque bound has none of.
"""

from __future__ import annotations

import dataclasses
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # for the annotations only: reading a result (sweep.plots) needs no simulator
    from flexarm_pin.control.trajectories import TipPath
    from flexarm_pin.model.params import ArmParams
    from flexarm_pin.model.torques import Disturbances
    from flexarm_pin.preshape.optimize import ShapingProblem, ShapingResult
    from flexarm_pin.simulation.results import RunResult

RUNS = ("preshaped_pd", "pd", "open_loop", "zvd_pd", "rigid_open_loop")  # the runs of a case, as their files are named
SWEPT_RUNS = ("preshaped_pd", "pd", "open_loop", "rigid_open_loop")  # whose errors a paper sweep point reports
CLOSED_LOOPS = ("preshaped_pd", "pd", "zvd_pd")  # the final closed-loop runs, which ``run_case(check=True)`` checks
RUN_LABELS = {
    "preshaped_pd": "pre-shaped + PD",
    "pd": "plain PD",
    "open_loop": "open loop",
    "zvd_pd": "ZVD + PD",
    "rigid_open_loop": "tau_0 alone, open loop",
}
# Pre-shaping counts as effective when its open-loop tip error is at most this fraction of tau_0's alone.
CLEARLY_BELOW = 0.5
# Accuracy the task-time study asks of pre-shaped + PD; a task whose best correction within a torque bound
# misses it is reported as not done under that bound.
TASK_TIP_ERROR = 0.05


def error_key(run: str) -> str:
    """The summary key (and sweep metric) of a run's maximum relative tip error."""
    return f"max_rel_tip_error_{run}"


def max_rel_tip_error(run: RunResult) -> float:
    """max_t |tip - tip_desired| / (l1 + l2) of a run (dimensionless)."""
    return float(np.max(run.relative_tip_error()))


@dataclass(frozen=True, kw_only=True)
class CaseResult:
    """One paper case: tip errors, coefficients, cost, verdict, settings and provenance (``summary.json``).

    Errors are max_t |tip - tip_d| / (l1 + l2); None (with ``coefficients`` and ``cost``) for a
    task infeasible under its torque bound, which has no closed-loop runs.  The fields left
    None in that case are absent from its summary (``OMITTED_WHEN_NONE``).
    """

    case: str  # "linear" or "parabolic"
    max_rel_tip_error_preshaped_pd: float | None  # eq. 19, friction and cogging on
    max_rel_tip_error_pd: float | None  # the plain-PD baseline
    max_rel_tip_error_open_loop: float | None  # the pre-shaped torques alone, no disturbances
    max_rel_tip_error_zvd_pd: float | None  # ZVD-shaped rigid reference + PD
    max_rel_tip_error_rigid_open_loop: float  # tau_0 alone
    # with run_case(check=True): per closed loop (CLOSED_LOOPS), its meta["accuracy_estimate_m"], m
    accuracy_estimate_m: dict | None = None
    coefficients: list | None  # per motor, lowest first: of t^h (polynomial bases) or of the basis
    coefficients_form: str | None = None
    basis_coefficients: list | None = None  # in the optimizer's basis
    cost: float | None  # J of the open-loop run (eq. 16)
    cost_rigid: float  # J of tau_0 alone
    zvd: dict | None = None  # the shaper's design mode, delay_s, duration_s
    converged: bool
    effective: bool  # open-loop error at most CLEARLY_BELOW of tau_0's
    feasible: bool  # False: no correction within max_torque, or pre-shaped + PD above TASK_TIP_ERROR
    max_torque: tuple[float, ...] | None  # N m
    warnings: list[str]
    peak_torque_preshaped: list | None = None  # N m per motor
    peak_torque_rigid: list | None = None  # N m per motor, of tau_0 (infeasible tasks)
    wall_time_s: float
    basis: str
    degree: int
    optimizer: str
    optimization: dict  # status, message, iterations, simulations, jacobians, wall_time_s, log
    t_f: float  # s
    extension: float  # s
    elbow: int
    weights: list  # R diagonal, 1/(m^2 s)
    segments: list  # rods per link
    output_dt: float  # s
    kp: list | None = None  # N m/rad
    kd: list | None = None  # N m s/rad, eq. 19
    kd_pd: list | None = None  # N m s/rad, the baseline
    disturbances: dict | None = None
    paper: dict | None = None  # the paper's numbers beside ours
    continuation: list  # one record per search (continuation.rung_record)
    stepping: dict | None = None  # the resolved stepping of every run
    provenance: dict | None = None

    def max_rel_tip_error(self, run: str) -> float | None:
        """The maximum relative tip error of one of ``RUNS``."""
        return getattr(self, error_key(run))

    def to_summary(self) -> dict[str, Any]:
        """The keys of ``summary.json``, in its order (docs/formats.md)."""
        return {
            f.name: getattr(self, f.name)
            for f in dataclasses.fields(self)
            if not (f.name in OMITTED_WHEN_NONE and getattr(self, f.name) is None)
        }

    @classmethod
    def from_summary(cls, summary: dict) -> CaseResult:
        """The result a ``summary.json`` (as read by ``json.load``) holds."""
        return cls(**summary)


OMITTED_WHEN_NONE = frozenset(
    {"accuracy_estimate_m", "coefficients_form", "basis_coefficients", "zvd", "peak_torque_preshaped", "peak_torque_rigid"}
    | {"kp", "kd", "kd_pd", "disturbances", "paper"}
)


def case_result(
    case: str, path: TipPath, problem: ShapingProblem, result: ShapingResult, runs: dict[str, RunResult], *,
    gains: dict, disturbances: Disturbances, params: ArmParams, paper: dict, rungs: list[dict], wall: float,
) -> CaseResult:  # fmt: skip
    """The result of a case with its runs (``RUNS``); ``paper``: the paper's numbers to report beside ours."""
    basis = problem.basis
    coefficients = basis.power_coefficients(result.coefficients) if basis.polynomial else result.coefficients
    errors = {error_key(name): max_rel_tip_error(runs[name]) for name in RUNS}
    zvd = runs["zvd_pd"]
    return CaseResult(
        case=case,
        max_rel_tip_error_preshaped_pd=errors[error_key("preshaped_pd")],
        max_rel_tip_error_pd=errors[error_key("pd")],
        max_rel_tip_error_open_loop=errors[error_key("open_loop")],
        max_rel_tip_error_zvd_pd=errors[error_key("zvd_pd")],
        max_rel_tip_error_rigid_open_loop=errors[error_key("rigid_open_loop")],
        accuracy_estimate_m=_estimates(runs),
        coefficients=coefficients.tolist(),
        coefficients_form="monomial t^h, t in s" if basis.polynomial else f"{basis.name} basis",
        basis_coefficients=result.coefficients.tolist(),
        cost=problem.cost_of(runs["open_loop"].ends),
        cost_rigid=problem.cost_of(runs["rigid_open_loop"].ends),
        zvd={**zvd.meta["design_mode"], "delay_s": float(zvd.meta["shaper"]["times_s"][-1]), "duration_s": float(zvd.t[-1])},
        **_with_stick_slip(_verdict(problem, result, errors), runs),
        peak_torque_preshaped=np.max(np.abs(problem.torques(result.x)), axis=0).tolist(),
        wall_time_s=wall,
        **_settings(path, problem, result, params),
        kp=gains["kp"].tolist(),
        kd=gains["kd"].tolist(),
        kd_pd=gains["kd_pd"].tolist(),
        disturbances=asdict(disturbances),
        paper=paper,
        continuation=rungs,
    )


def infeasible_result(
    case: str, path: TipPath, problem: ShapingProblem, result: ShapingResult, rigid: RunResult, *,
    params: ArmParams, rungs: list[dict], wall: float,
) -> CaseResult:  # fmt: skip
    """The result of a task whose torques cannot stay within max_torque: no correction, no closed-loop runs."""
    errors: dict[str, float | None] = {error_key(name): None for name in RUNS[:-1]}
    errors[error_key("rigid_open_loop")] = rigid_error = max_rel_tip_error(rigid)
    return CaseResult(
        case=case,
        max_rel_tip_error_preshaped_pd=None,
        max_rel_tip_error_pd=None,
        max_rel_tip_error_open_loop=None,
        max_rel_tip_error_zvd_pd=None,
        max_rel_tip_error_rigid_open_loop=rigid_error,
        coefficients=None,
        cost=None,
        cost_rigid=problem.cost_of(rigid.ends),
        **_verdict(problem, result, errors),
        peak_torque_rigid=np.max(np.abs(problem.tau_rigid), axis=0).tolist(),
        wall_time_s=wall,
        **_settings(path, problem, result, params),
        continuation=rungs,
    )


def _estimates(runs: dict[str, RunResult]) -> dict[str, float] | None:
    """Each checked closed loop's ``meta["accuracy_estimate_m"]`` (m), by run; None if none was checked."""
    found = {
        name: float(runs[name].meta["accuracy_estimate_m"]) for name in CLOSED_LOOPS if "accuracy_estimate_m" in runs[name].meta
    }
    return found or None


def _with_stick_slip(verdict: dict, runs: dict[str, RunResult]) -> dict:
    """``verdict`` with a warning for each run whose motors broke away repeatedly (``accuracy.stick_slip_warning``)."""
    from flexarm_pin.simulation.accuracy import stick_slip_warning  # only where the runs are made: no reader needs it

    found = [(name, stick_slip_warning(runs[name])) for name in RUNS]
    return {**verdict, "warnings": verdict["warnings"] + [f"the {name} run: {w}" for name, w in found if w is not None]}


def _verdict(problem: ShapingProblem, result: ShapingResult, errors: dict) -> dict:
    """converged, effective, feasible and the warnings of a result."""
    bound = None if problem.max_torque is None else tuple(float(x) for x in problem.max_torque)
    converged = result.status == "converged"
    warnings = []
    if result.status == "infeasible":
        feasible, effective = False, False
        warnings.append(f"infeasible under the torque limit {bound} N m: no correction keeps the torques within it")
    else:
        open_loop, rigid = errors[error_key("open_loop")], errors[error_key("rigid_open_loop")]
        effective = open_loop <= CLEARLY_BELOW * rigid
        feasible = bound is None or errors[error_key("preshaped_pd")] <= TASK_TIP_ERROR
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
                f"pre-shaped + PD {100 * errors[error_key('preshaped_pd')]:.2f} % off (above {100 * TASK_TIP_ERROR:g} %)"
            )
    return {"converged": converged, "effective": effective, "feasible": feasible, "max_torque": bound, "warnings": warnings}


def _settings(path: TipPath, problem: ShapingProblem, result: ShapingResult, params: ArmParams) -> dict:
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
