"""The fit's evaluator: residuals and their forward-difference Jacobian, with the runs shared where they can be.

IdentifyProblem -> (this module) r(z) and dr/dz -> scipy ``least_squares`` (``fitting.fit``)

A parameter of a sensor model (``sensors.<signal>.gain`` / ``bias`` / ``cutoff_hz`` / ``delay``)
changes what the sensor makes of a run, never the run: its Jacobian column comes from the sensor
models applied to the base point's runs, with no simulation.  The columns of the arm's parameters
each simulate the records at their perturbed arm (in the evaluator's worker processes if any).  The
columns are the very numbers the plain forward differences give (the same runs, the same sensor
models): only the simulations they would repeat are left out.
"""

from __future__ import annotations

import numpy as np

from flexarm_pin.errors import SimulationDiverged
from flexarm_pin.identify.problem import IdentifyProblem
from flexarm_pin.preshape.common import Evaluator
from flexarm_pin.simulation.results import RunResult


class IdentifyEvaluator(Evaluator):
    """``preshape.common.Evaluator`` for an ``IdentifyProblem``: keeps the last point's runs for the sensor columns."""

    def __init__(self, problem: IdentifyProblem, workers: int):
        super().__init__(problem, workers)
        self.identify = problem
        self.sensor_only = np.array([k.startswith("sensors.") for k in problem.keys], dtype=bool)
        self._runs: tuple[bytes, list[RunResult | None]] | None = None
        self.jacobians = 0  # Jacobians computed

    def residuals(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        key = x.tobytes()
        if self._last is None or self._last[0] != key:
            values = self.identify.values(x)
            runs = self.identify.runs(values)
            self._runs = (key, runs)
            self._last = (key, self.identify.residuals_of(values, runs))
        return self._last[1]

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """Forward differences dr/dz, (n_residuals, p): sensor columns from the base runs, arm columns simulated."""
        x = np.asarray(x, dtype=float)
        r0 = self.residuals(x)
        if not np.all(np.isfinite(r0)):
            raise SimulationDiverged(float("nan"), "the Jacobian's base point diverges")
        assert self._runs is not None and self._runs[0] == x.tobytes()  # residuals(x) kept them
        runs = self._runs[1]
        points = [x + h * e for h, e in zip(self.steps, np.eye(len(x)), strict=True)]
        arm = [j for j in range(len(x)) if not self.sensor_only[j]]
        columns: list[np.ndarray | None] = [None] * len(x)
        for j, r in zip(arm, self.evaluate_points([points[j] for j in arm]), strict=True):
            columns[j] = r
        self.jacobian_simulations = len(arm)
        self.jacobians += 1
        for j in (int(k) for k in np.flatnonzero(self.sensor_only)):
            columns[j] = self.identify.residuals_of(self.identify.values(points[j]), runs)
        return np.stack([(c - r0) / h for c, h in zip(columns, self.steps, strict=True)], axis=1)
