"""How accurate a run is where its motors stick and slip: the warning a run's stick-slip count gives.

``integrate.simulate`` counts each motor's repeated rate sign changes (``watch.StickSlipCount``)
into the run's meta (``stick_slip``).  ``stick_slip_warning`` turns that count into one line for the
user when the run was stepped as loosely as the default, with the error such runs had and the setting
that removes it, from the stick-slip family measured in docs/integrator.md ("The elbow's stick-slip
cycle on 2 x 99").
"""

from __future__ import annotations

import dataclasses
from dataclasses import asdict

import numpy as np

from flexarm_pin.simulation.results import RunResult
from flexarm_pin.simulation.stepping import DEFAULT_TOL, Adaptive, Fixed, Stepping

STICK_DT = 1e-4  # s: the largest step for stick-slip studies, ``[simulation] dt = 1e-4``
CHECK_TIGHTER = 100.0  # the a posteriori check repeats a run at a tolerance this many times smaller
CHECK_FIXED_DT = 10.0  # ... or, on fixed steps, at steps this many times shorter (BDF2: an error 100 times smaller)
# The stick-slip family on the paper's arm (docs/integrator.md, "The stick-slip family in one run"; 1.5 s
# each, friction and cogging on, against Radau): at the default settings the motions that count repeated
# sign changes were 9.0e-6 to 1.5e-2 m off on 2 x 99 rods (ten of them) and 3.1e-6 to 3.8e-3 m on 2 x 20
# (seven); with steps of at most 0.1 ms every motion of the family was within 4.3e-5 m on both.
FAMILY_DEFAULT_ERROR = (3.1e-6, 1.5e-2)  # m
FAMILY_STICK_DT_ERROR = 4.3e-5  # m


def check_stepping_of(stepping: Stepping, *, changed_sign: bool) -> Stepping:
    """The stepping of a run's a posteriori check (``simulate(check=True)``): the tolerance / 100 (fixed steps:
    the step / 10), and, where a motor's rate ``changed_sign`` in the run, steps of at most ``STICK_DT``
    throughout (globally: simpler than a cap where the signs changed, and what the family measured)."""
    if isinstance(stepping, Fixed):
        return dataclasses.replace(stepping, dt=stepping.dt / CHECK_FIXED_DT)
    assert isinstance(stepping, Adaptive)
    max_dt = min(stepping.max_dt, STICK_DT) if changed_sign else stepping.max_dt
    return dataclasses.replace(stepping, tol=stepping.tol / CHECK_TIGHTER, max_dt=max_dt)


def with_estimate(result: RunResult, check: RunResult, stepping: Stepping) -> RunResult:
    """``result`` with ``meta["accuracy_estimate_m"]``, the largest link-end distance to its ``check`` (the same run
    at ``stepping``), m, and ``meta["accuracy_check"]``, that stepping with the check's steps and rejections."""
    estimate = float(np.max(np.linalg.norm(result.ends - check.ends, axis=-1)))
    how = {"stepping": type(stepping).__name__, **asdict(stepping), "n_steps": check.n_steps}
    how["rejected"] = int(check.meta.get("rejected", 0))
    return result.replace(meta={**result.meta, "accuracy_estimate_m": estimate, "accuracy_check": how})


def loose(meta: dict) -> bool:
    """The run was stepped adaptively at the default tolerance or looser, with steps over ``STICK_DT``."""
    if meta.get("stepping") != "Adaptive":
        return False
    return float(meta["tol"]) >= DEFAULT_TOL and float(meta["max_dt"]) > STICK_DT


def stick_dt_cost(result: RunResult) -> float:
    """About how many times this run's steps (accepted and rejected) ``[simulation] dt = 1e-4`` takes.

    Steps of at most 0.1 ms take duration / 0.1 ms steps, and few rejections (under 20 on each
    motion of the family, docs/integrator.md).
    """
    calls = result.n_steps + int(result.meta.get("rejected", 0))
    span = float(result.t[-1] - result.t[0])
    return max(1.0, span / STICK_DT / max(calls, 1))


def stick_slip_warning(result: RunResult) -> str | None:
    """One line on a run's stick-slip, None if it counted none or was stepped finer than the default.

    Says which motors broke away how often over what time, the error such runs had at these
    settings, and the setting that brings it within 1e-4 m at about how many times the cost.
    """
    stick = result.meta.get("stick_slip")
    if not stick or not loose(result.meta):
        return None
    parts = [
        f"motor {m['motor']} {m['count']} times between {m['span_s'][0]:.3g} and {m['span_s'][1]:.3g} s"
        for m in stick["motors"]
        if m["count"]
    ]
    low, high = FAMILY_DEFAULT_ERROR
    return (
        f"stick-slip: {'; '.join(parts)} (rate sign changes, {stick['changes']} or more within "
        f"{1e3 * stick['window_s']:g} ms, or without position feedback each within {1e3 * stick['open_loop_gap_s']:g} ms "
        "of the last); at these settings such runs of the paper's arm (2 x 20 and 2 x 99 rods) were "
        f"{low:.1e} to {high:.1e} m off (docs/integrator.md, stick-slip); set [simulation] dt = 1e-4 for "
        f"{FAMILY_STICK_DT_ERROR:.1e} m or better, at about {stick_dt_cost(result):.1f} times the cost"
    )
