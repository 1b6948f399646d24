"""Design studies: parameter sweeps and Monte Carlo samples of scenarios, run on Dask.

Sits on top of the whole data flow: a study expands one base scenario (or a paper
case) into points, each a fully resolved scenario; a point runs ``simulate`` or the
paper's pipeline (``paper.run_case``) on a Dask worker and yields figures of merit;
the points make one results table and its plots.

    study TOML -> Study -> points (resolved inputs, hash) -> Dask workers -> points/<hash>.json
               -> results.csv (.parquet) -> plots/*.png

A study file::

    [study]
    run = "simulate"              # or "paper" (the whole pre-shaping pipeline)
    scenario = "base.toml"        # base scenario, relative to the study file (optional)
    sample = "grid"               # or "random" (then: samples = 50, seed = 1)

    [base]                        # scenario tables merged over the base file (optional)
    trajectory = { kind = "linear" }

    [parameters]
    "arm.links.segments" = [10, 20, 50]                         # every link
    "trajectory.t_f" = { start = 0.6, stop = 2.0, num = 8 }      # linspace (log = true: geomspace)
    # random only: { distribution = "uniform", low = .., high = .. }, "normal" (mean, std),
    # "lognormal" (median, sigma of ln x), "choice" (values = [...])

Keys are dotted scenario keys: ``arm.links.X`` (all links), ``arm.links[i].X``
(1-based), ``arm.links[i].end_body.X``, ``arm.payload.X``, ``arm.gravity[j]``,
``arm.sensors.<name>.X``, ``arm.urdf`` (``arm_keys``), ``simulation.X``, ``input.torque_table``,
``input.motor_angles``, ``disturbances.X``, ``trajectory.X``, ``control.X`` / ``control.kp[i]``,
``initial.X`` / ``initial.theta[i]`` and, for ``run = "paper"``, ``paper.X``.  A key that does not exist is an error naming it; a
value that makes a point invalid (a negative mass) fails that point only.

What a point runs:

* ``simulate``: the scenario as ``flexarm simulate`` reads it (prescribed motors, ``[initial]``
  and ``study.controller = "FILE.py:FUNCTION"``, imported in the worker, included), plus a ``[control]``
  table: ``feedforward = "rigid"`` (the rigid torques tau_0 of the desired path) and
  ``kp``, ``kd`` (collocated PD on the path's rigid joint angles, its feedback
  implicit in the integrator), summed with the torque table if any.  With a
  ``[trajectory]`` and no ``simulation.duration`` the run lasts t_f + extension.
  Figures: ``max_rel_tip_error`` (with a trajectory), ``final_rel_tip_error``,
  ``peak_tau_<i>`` (max |commanded torque|, N m), ``steps``, one per string of
  ``study.metrics`` (``signal_metrics``: e.g. ``"rms(root_moment_1)"``, a column of that name),
  ``stick_slip_<i>`` (motor i's repeated rate sign changes) and ``warnings`` (the stick-slip
  warning, or "").
* ``paper``: ``paper.run_case`` on the scenario's two-link arm; its base is the
  paper's case (``study.case``, linear by default), friction and cogging on and
  the paper's gains (``control.kp``, ``kd``, ``kd_pd``); ``[paper]`` holds
  ``basis``, ``degree``, ``optimizer``, ``max_evaluations``, ``max_torque``.  Figures:
  the four ``max_rel_tip_error_*`` (None where the torque bound leaves no correction),
  ``cost``, ``peak_tau_<run>_<i>``, ``converged``, ``effective``, ``feasible``,
  ``warnings``, the optimizer's status.

With ``check = true`` in ``[study]`` each point is checked for its accuracy as ``flexarm simulate
--check`` (paper: ``--check``, the closed loops) checks it: ``accuracy_estimate_m`` (paper:
``accuracy_estimate_m_<run>``); the check is part of a checked point's key.

In both, ``simulation.dt``, ``tol`` (0: fixed steps) and ``order`` go to the
integrator when given (its defaults otherwise).

Each point is keyed by a hash of its resolved inputs (every parameter after the
defaults are filled in, the URDF and torque-table contents) and of the code
(``code_fingerprint``: the package's .py files and URDF templates), so a point is
never computed twice by the same code: ``run_study`` writes ``DIR/points/<hash>.json``
as soon as a point finishes, and a rerun (after an interruption, a crash or a change
of the study) computes only the points that have no file yet; after an edit of the
package every point is computed again.  Points run in Dask worker
processes (``dask.distributed``): a ``LocalCluster`` of one single-threaded worker
per core by default, fewer when the arm's Pinocchio ``Data`` (about 34 nv^3 bytes)
would not fit in memory, or any cluster given by its scheduler's address.  A worker
keeps the last ``ArmModel`` (and its ``Data``) it built and reuses it.

The package, by concern:

* ``study``: the study file, its parsing and the swept values of every point;
* ``arm_keys``: the arm keys a study varies (links, end bodies, payload, gravity, instruments);
* ``points``: resolution of a point's scenario (``PointSpec``) and its key;
* ``worker``: one point on a worker (``run_point``);
* ``signal_metrics``: the metric strings of ``study.metrics`` and their values on a run;
* ``execute``: running a study on Dask (``run_study``);
* ``storage``: the point records and the study's description in the output directory;
* ``table``: the results table; its figures are drawn by ``flexarm_pin.studies.sweep.plots``.
"""

from flexarm_pin.studies.sweep.execute import StudyReport, default_workers, estimate_worker_bytes, run_study
from flexarm_pin.studies.sweep.models import arm_model
from flexarm_pin.studies.sweep.points import FORMAT, PointSpec, code_fingerprint, resolve
from flexarm_pin.studies.sweep.storage import POINTS_DIR, read_points
from flexarm_pin.studies.sweep.study import (
    Parameter,
    Point,
    Study,
    apply_values,
    load_study,
    paper_base,
    study_from_dict,
)
from flexarm_pin.studies.sweep.table import flatten, table_rows, write_results
from flexarm_pin.studies.sweep.worker import run_point

__all__ = [
    "FORMAT",
    "POINTS_DIR",
    "Parameter",
    "Point",
    "PointSpec",
    "Study",
    "StudyReport",
    "apply_values",
    "arm_model",
    "code_fingerprint",
    "default_workers",
    "estimate_worker_bytes",
    "flatten",
    "load_study",
    "paper_base",
    "read_points",
    "resolve",
    "run_point",
    "run_study",
    "study_from_dict",
    "table_rows",
    "write_results",
]
