"""The optimization of a paper case: directly, or by continuation in the task time t_f.

    case's problem and its tau_0 run (studies.paper) -> [this module] -> optimize_shaping per rung
    -> the case's result and one record per search

A task whose rigid torques alone (tau_0) track within CONTINUATION_ERROR of the reach is
solved directly; if that leaves J above CONTINUATION_RETRY of tau_0's, by continuation as
well (the better result is kept).  The continuation starts on the slowest rung, the first
of t_f / CONTINUATION_FACTOR^k whose tau_0 alone tracks within CONTINUATION_ERROR; from
there each rung steps down by CONTINUATION_FACTOR, or less (halving the step, at least
CONTINUATION_MIN_STEP) until the previous rung's rescaled correction tracks within
CONTINUATION_ERROR at the faster t_f.  A rung (the final search included) whose search
leaves the tip more than CONTINUATION_ON_TRACK off and J above CONTINUATION_GROWTH times
the last kept rung's is dropped ("dropped" in its record) and the step from the last rung
kept halved, at most CONTINUATION_RETRIES times and down to CONTINUATION_MIN_REFINE; each
rung kept lets the step double again.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from flexarm_pin.control.trajectories import TipPath, make_path
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams
from flexarm_pin.preshape.common import IterationLog
from flexarm_pin.preshape.gauss_newton import Linearization
from flexarm_pin.preshape.optimize import ShapingProblem, ShapingResult, optimize_shaping
from flexarm_pin.preshape.shaping import make_basis
from flexarm_pin.simulation.results import RunResult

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

Say = Callable[[str], None]


def preshape_case(
    model: ArmModel,
    params: ArmParams,
    path: TipPath,
    problem: ShapingProblem,
    rigid_open_loop: RunResult,
    *,
    optimizer: str,
    max_evaluations: int | None,
    tolerance: float,
    workers: int,
    checkpoint: Path | None,
    say: Say,
    data,
) -> tuple[ShapingResult, list[dict]]:
    """The optimization of a case (``problem`` on ``path``); through slower rungs of t_f first when tau_0 alone tracks badly.

    ``rigid_open_loop`` is the problem's run under tau_0 alone.  Returns the best final
    result (never worse than tau_0 alone, x = 0, when that is within the torque bound)
    and one record per search (``rung_record``).
    """
    search = CaseSearch(
        model, params, path, problem, rigid_open_loop, data, say, optimizer, max_evaluations, tolerance, workers, checkpoint
    )  # fmt: skip
    rungs: list[dict] = []
    direct = None
    if search.solves_directly():
        direct = search.final(None)
        rungs.append(rung_record(problem, direct))
        if not search.retries_by_continuation(direct):
            return direct, rungs
        say(f"the direct search left J above {CONTINUATION_RETRY:g} of tau_0's: continuing down from slower task times")
        if checkpoint is not None:
            checkpoint.unlink(missing_ok=True)  # the continuation's final search starts afresh from its own start
    continued = _continue_down(search, rungs)
    return _better(search, direct, continued), rungs


@dataclass(frozen=True, eq=False)
class CaseSearch:
    """What every search of one case shares: the arm, the case's path, problem and tau_0 run, the optimizer's settings."""

    model: ArmModel
    params: ArmParams
    path: TipPath
    problem: ShapingProblem
    rigid_open_loop: RunResult  # the problem's run under tau_0 alone
    data: object  # scratch Data of ``model``
    say: Say
    optimizer: str
    max_evaluations: int | None
    tolerance: float  # of the final search
    workers: int
    checkpoint: Path | None  # of the final search; the rungs' beside it (``rung_checkpoint``)
    resumed: bool = field(init=False)  # the final search's checkpoint existed before the first search
    linearization: Linearization | None = field(init=False)  # Gauss-Newton's Jacobian source

    def __post_init__(self) -> None:
        object.__setattr__(self, "resumed", self.checkpoint is not None and self.checkpoint.exists())
        gauss_newton = self.optimizer == "gauss_newton"
        linearization = Linearization.of_arm(self.params, model=self.model) if gauss_newton else None
        object.__setattr__(self, "linearization", linearization)

    @property
    def cost_rigid(self) -> float:
        """J of tau_0 alone."""
        return self.problem.cost_of(self.rigid_open_loop.ends)

    def solves_directly(self) -> bool:
        """Only Gauss-Newton continues, and not from a checkpoint; it does when tau_0 alone tracks badly."""
        if self.optimizer != "gauss_newton" or self.resumed:
            return True
        return rel_tip_error(self.problem, self.rigid_open_loop, self.params.reach) <= CONTINUATION_ERROR

    def retries_by_continuation(self, direct: ShapingResult) -> bool:
        """Whether a direct Gauss-Newton search (not resumed) left J above CONTINUATION_RETRY of tau_0's."""
        gauss_newton = self.optimizer == "gauss_newton"
        return gauss_newton and not self.resumed and direct.cost > CONTINUATION_RETRY * self.cost_rigid

    def rung(self, t_f: float) -> ShapingProblem:
        """The case's problem at task time ``t_f`` (the case's own at its t_f)."""
        if t_f == self.path.t_f:
            return self.problem
        faster = make_path(self.path.kind, self.params, t_f=t_f, extension=self.path.extension)
        return problem_for(self.problem, faster, self.model)

    def tracks(self, rung: ShapingProblem, x) -> bool:
        """Whether the open loop of ``rung`` under x keeps the tip within CONTINUATION_ERROR of the reach."""
        run = rung.simulate(self.model, x, data=self.data, signals=False)
        return rel_tip_error(rung, run, self.params.reach) <= CONTINUATION_ERROR

    def on_track(self, rung: ShapingProblem, res: ShapingResult, cost_kept: float) -> bool:
        """Whether a rung's search stayed in the good basin (J within CONTINUATION_GROWTH of the last kept, or on track)."""
        if res.cost <= CONTINUATION_GROWTH * cost_kept:
            return True
        if not np.isfinite(res.cost):
            return False
        run = res.get("trajectory")
        run = rung.simulate(self.model, res.x, data=self.data, signals=False) if run is None else run
        return rel_tip_error(rung, run, self.params.reach) <= CONTINUATION_ON_TRACK

    def search(self, rung: ShapingProblem, x0, *, tolerance: float, checkpoint: Path | None, start_run=None) -> ShapingResult:
        """``optimize_shaping`` on ``rung`` from x0 with the case's settings (SimulationInterrupted on Ctrl-C)."""
        res = optimize_shaping(
            rung, method=self.optimizer, arm=self.model, linearization=self.linearization, x0=x0,
            max_evaluations=self.max_evaluations, tolerance=tolerance, workers=self.workers, progress=self._report,
            checkpoint=checkpoint, data=self.data, start_run=start_run,
        )  # fmt: skip
        return res

    def final(self, x0) -> ShapingResult:
        """The search of the case's own problem (tau_0's run reused by Gauss-Newton from a zero start)."""
        start_run = self.rigid_open_loop if x0 is None and self.optimizer == "gauss_newton" else None
        res = self.search(self.problem, x0, tolerance=self.tolerance, checkpoint=self.checkpoint, start_run=start_run)
        self.say(f"  {res.status}: J = {res.cost:.6g} after {res.nit} iterations, {res.wall_time_s:.1f} s")
        return res

    def first_rung(self) -> ShapingProblem:
        """The slowest rung tried: the first of t_f / CONTINUATION_FACTOR^k that tau_0 alone tracks (at most k = RUNGS)."""
        t_f = self.path.t_f
        for _ in range(CONTINUATION_RUNGS):
            t_f /= CONTINUATION_FACTOR
            if self.tracks(self.rung(t_f), np.zeros(self.problem.n_parameters)):
                break
        return self.rung(t_f)

    def _report(self, entry: IterationLog) -> None:
        self.say(f"  iteration {entry.iteration:3d}: J = {entry.cost:.6g}, {entry.nfev} simulations, {entry.elapsed_s:.1f} s")


@dataclass
class _Ladder:
    """A continuation under way: the last rung kept, its correction and J, the rung searched next, the step between."""

    kept: ShapingProblem
    faster: ShapingProblem
    x: np.ndarray | None = None  # the kept rung's correction (None: tau_0 alone)
    cost_kept: float = np.inf
    step: float = 0.0  # s, from the kept rung's t_f to the next one's
    ceiling: float = np.inf  # s, the largest step allowed (halved by a dropped rung, doubled by a kept one)
    retries: int = 0
    best: ShapingResult | None = None  # the best search of the case's own problem


def _continue_down(search: CaseSearch, rungs: list[dict]) -> ShapingResult:
    """Rungs from the slowest down to the case's t_f; the best search of the case's own problem."""
    first = search.first_rung()
    ladder = _Ladder(kept=first, faster=first)
    while True:
        is_final = ladder.faster is search.problem
        res = _search_rung(search, ladder, rungs, is_final=is_final)
        if is_final and (ladder.best is None or res.cost < ladder.best.cost):
            ladder.best = res
        if _left_the_basin(search, ladder, res):
            ladder.retries, ladder.ceiling = ladder.retries + 1, ladder.step / 2.0
            rungs[-1]["dropped"] = True
            faster, kept = ladder.faster.basis.t_f, ladder.kept.basis.t_f
            search.say(f"  the search at t_f = {faster:.4g} s left the good basin: back to {kept:.4g} s")
            if is_final and search.checkpoint is not None:
                search.checkpoint.unlink(missing_ok=True)
        elif is_final:
            break
        else:
            ladder.kept, ladder.x, ladder.cost_kept, ladder.ceiling = ladder.faster, res.x, res.cost, 2.0 * ladder.ceiling
        _next_rung(search, ladder)
    assert ladder.best is not None  # the loop ends on the final search
    return ladder.best


def _search_rung(search: CaseSearch, ladder: _Ladder, rungs: list[dict], *, is_final: bool) -> ShapingResult:
    """The search of ``ladder.faster`` from the kept rung's rescaled correction, recorded in ``rungs``."""
    x0 = None if ladder.x is None else rescaled(ladder.kept, ladder.x, ladder.faster)
    search.say(f"continuation: t_f = {ladder.faster.basis.t_f:.4g} s")
    if is_final:
        res = search.final(x0)
    else:
        saved = None if search.checkpoint is None else rung_checkpoint(search.checkpoint, len(rungs) + 1)
        res = search.search(ladder.faster, x0, tolerance=RUNG_TOLERANCE, checkpoint=saved)
    rungs.append(rung_record(ladder.faster, res))
    return res


def _left_the_basin(search: CaseSearch, ladder: _Ladder, res: ShapingResult) -> bool:
    """Whether the rung just searched is dropped: off track, with retries and room to refine left."""
    return (
        ladder.x is not None
        and ladder.retries < CONTINUATION_RETRIES
        and ladder.step > CONTINUATION_MIN_REFINE
        and not search.on_track(ladder.faster, res, ladder.cost_kept)
    )


def _next_rung(search: CaseSearch, ladder: _Ladder) -> None:
    """The next rung below the kept one: a step of CONTINUATION_FACTOR (capped), halved until its start tracks."""
    t_kept = ladder.kept.basis.t_f
    ladder.step = min(ladder.ceiling, t_kept * (1.0 - CONTINUATION_FACTOR))
    while True:
        ladder.faster = search.rung(max(search.path.t_f, t_kept - ladder.step))
        if ladder.step <= CONTINUATION_MIN_STEP or search.tracks(ladder.faster, rescaled(ladder.kept, ladder.x, ladder.faster)):
            break
        ladder.step /= 2.0


def _better(search: CaseSearch, direct: ShapingResult | None, continued: ShapingResult) -> ShapingResult:
    """The direct search's result if no worse, else the continuation's; tau_0 alone if that is better still."""
    if direct is not None and direct.cost <= continued.cost:
        return direct  # the direct search's, better after all
    problem = search.problem
    if continued.cost > search.cost_rigid and problem.torque_excess(np.zeros(problem.n_parameters)) <= 0:
        search.say("  the continuation ended above tau_0 alone: keeping tau_0")
        zero = np.zeros(problem.n_parameters)
        continued.update(
            x=zero, coefficients=problem.coefficients(zero), cost=search.cost_rigid, trajectory=search.rigid_open_loop
        )
    return continued


def rung_checkpoint(checkpoint: Path, i: int) -> Path:
    """The checkpoint of rung i (from 1, slowest first) of a continuation beside the case's own."""
    return checkpoint.with_name(f"{checkpoint.stem}_rung{i}{checkpoint.suffix}")


def problem_for(problem: ShapingProblem, path: TipPath, model) -> ShapingProblem:
    """The problem of ``path`` with the same basis kind and degree, weights, sampling, stepping and torque bound."""
    basis = make_basis(problem.basis.name, degree=problem.basis.degree, t_f=path.t_f)
    return ShapingProblem.from_path(
        model, path, basis, weights=problem.weights, output_dt=float(problem.t[1] - problem.t[0]),
        stepping=problem.stepping, max_torque=problem.max_torque,
    )  # fmt: skip


def rescaled(source: ShapingProblem, x, target: ShapingProblem) -> np.ndarray:
    """Coefficients of ``target`` whose correction is ``source``'s in normalized time t / t_f, scaled by (t_f,s / t_f,t)^2.

    The rigid torques scale as 1 / t_f^2 along the same normalized path; the correction is given the same scaling.
    """
    ratio = source.basis.t_f / target.basis.t_f
    inside = target.t <= target.basis.t_f
    goal = ratio**2 * source.basis.correction(target.t[inside] * ratio, source.coefficients(x))
    unit = target.basis.correction(target.t[inside], np.eye(target.basis.size))
    return np.linalg.lstsq(unit, goal, rcond=None)[0].T.ravel()


def rung_record(problem: ShapingProblem, result: ShapingResult) -> dict:
    """One entry of a case's ``continuation`` list: the rung's t_f and how its search went."""
    return {
        "t_f": float(problem.basis.t_f),
        "status": result.status,
        "cost": float(result.cost),
        "cost_start": float(result.cost_start),
        "iterations": int(result.nit),
        "simulations": int(result.nfev),
        "wall_time_s": float(result.wall_time_s),
    }


def rel_tip_error(problem: ShapingProblem, run: RunResult, reach: float) -> float:
    """max_t |tip - tip_d| / reach of an open-loop run of ``problem``."""
    ends = run.ends
    return float(np.max(np.linalg.norm(ends[:, -1] - problem.ends_desired[:, -1], axis=1)) / reach)
