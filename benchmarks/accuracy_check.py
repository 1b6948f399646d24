"""The a posteriori accuracy estimate (``simulate(check=True)``) against the true error, and the stick-slip
warning, on the stick-slip family and the large-deflection case of ``simulate_paper_arm.py``.

    python benchmarks/accuracy_check.py [--rods 99] [--duration 1.5]

For each motion (friction and cogging on, from rest, straight), at the default settings: the largest
link-end error against a tight reference (the fast path at tol 3e-11 m with steps of at most 0.1 ms,
``simulate_paper_arm.FAST_REFERENCE``; its distance to the same at tol 1e-10, ``FAST_CHECK``, is printed
as the reference's own level), ``meta["accuracy_estimate_m"]`` beside it and their ratio, the check's
steps + rejections over the run's (its cost), and the stick-slip count (repeated sign changes of motor 1,
motor 2) with whether ``flexarm simulate`` would warn.
"""

from __future__ import annotations

import argparse

import numpy as np
from common import paper_motion
from simulate_paper_arm import FAST_CHECK, FAST_REFERENCE, STICK_SLIP, TABLE_DT

from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import paper_arm
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.simulation.accuracy import stick_slip_warning
from flexarm_pin.simulation.integrate import simulate


def _distance(a, b) -> float:
    return float(np.max(np.linalg.norm(a.ends - b.ends, axis=-1)))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rods", type=int, default=99)
    p.add_argument("--duration", type=float, default=1.5)
    args = p.parse_args()
    arm = ArmModel.from_params(paper_arm(segments=args.rods))
    dist = Disturbances.paper()
    table, _ = paper_motion(arm, table_dt=TABLE_DT)
    cases = [("large deflection (tau_0 table)", table), *((label, m.controller(arm)) for label, m in STICK_SLIP)]
    print(f"2 x {args.rods} arm, {args.duration} s, friction and cogging, default settings, samples every 10 ms")
    print(f"{'motion':52s} {'error m':>9s} {'estimate':>9s} {'ratio':>6s} {'ref lvl':>8s} {'check x':>7s} {'counted':>9s} warned")
    for label, control in cases:
        kw = dict(duration=args.duration, disturbances=dist, output_dt=0.01, signals=False)
        run = simulate(arm, control, check=True, **kw)
        ref = simulate(arm, control, stepping=FAST_REFERENCE, **kw)
        level = _distance(ref, simulate(arm, control, stepping=FAST_CHECK, **kw))
        error = _distance(run, ref)
        estimate = run.meta["accuracy_estimate_m"]
        check = run.meta["accuracy_check"]
        cost = (check["n_steps"] + check["rejected"]) / (run.n_steps + run.meta["rejected"])
        stick = run.meta.get("stick_slip")
        counted = "0, 0" if stick is None else ", ".join(str(m["count"]) for m in stick["motors"])
        warned = "yes" if stick_slip_warning(run) else "no"
        print(
            f"{label:52s} {error:9.2e} {estimate:9.2e} {estimate / error:6.2f} {level:8.1e} {cost:7.1f} {counted:>9s} {warned}",
            flush=True,
        )


if __name__ == "__main__":
    main()
