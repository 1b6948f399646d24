"""Speed and accuracy of the fast integrator on the paper's arm, and its scaling with rods.

Prints, in one run (ratios within the run are what counts on a shared machine):

0. (the default run, about two minutes) the step loop's cost and memory beside an earlier commit
   (``--against``, d358669 by default: the last before the own-rig work), both trees measured by
   the same code in child processes of this run, alternating: for the large-deflection case below,
   one ``pin.aba`` call, the integration's (``wall_time_s``) and the whole ``simulate`` call's
   ABA-equivalents per simulated second and per step, without and with the lab signals
   (``simulate(signals=False)``; the earlier commit had none), the steps, and the wall and peak
   resident memory of a whole ``flexarm simulate`` process on that case; ratios new / old.
   The earlier commit is checked out with ``git worktree add`` in a temporary directory, removed after;
1. the cost of one ``pin.aba`` call on the arm;
2. for the paper's 2 x 99 arm driven 1.5 s by the rigid-robot torque of the straight-line
   case (a torque table; deflections as in the paper's open loop), friction and cogging on:
   wall time per simulated second, steps, cost per step as a multiple of one ABA, and the
   largest tip error at every 10 ms sample against scipy's Radau at rtol = atol = 1e-9
   (about 20 min to compute once; cached under ``--cache``), for several settings;
   and where the default's steps go (per 0.1 s, with and without friction and cogging),
   beside the largest step a fixed-step BDF3 is stable at on the arm's linearized modes;
3. the stick-slip family: low-torque motions (sines near the friction level, one motor at
   rest, a PD regulating to a point, and marginal ones just above breakaway, within 25 % of the
   static friction torque, on one motor and on both, switched off at different times) on which
   the motors stick and slip again and again, and the large-deflection case beside them; for
   each, the largest link-end error at every 10 ms sample against scipy's Radau (at rtol = atol
   1e-7 and 1e-8, ``STICK_RTOLS``, cached under ``--cache``; the tighter cached is the reference,
   and the two's distance is the motion's conditioning: over 1e-6 m, "sensitive"; with
   ``--stick-fast-reference``, where none is cached, the fast path at tol 3e-11 m) and the ABA
   calls (steps + rejected) at the default, at tol 1e-9 with steps of at most 0.1 ms and at
   steps of at most 0.1 ms; the default run's ``accuracy_estimate_m`` (``simulate(check=True)``)
   beside its error, and their ratio; then the first motion's convergence table (tolerances
   5e-6 to 1e-10 m, largest step 1 ms and 0.1 ms) and whether each row falls monotonically.
   A motion whose reference is not cached (``--quick``) says so;
4. the scaling of wall time and memory with rods per link (default settings), with the
   fitted exponent of wall time against rods.

MuJoCo, side by side, is ``benchmarks/mujoco_compare.py``.

    python benchmarks/simulate_paper_arm.py [--against COMMIT] [--repeats 5] [--all] [--cache DIR]
        [--no-reference] [--rods 10,25,...] [--stick-rods 99] [--stick-fast-reference]
        [--stick-only] [--quick] [--jobs N]

Without flags, part 0 alone; ``--all`` adds parts 1-4 (the Radau reference takes about 20 min
when not cached); ``--quick`` runs parts 0-3 but computes no stick-slip reference (motions
without a cached one are listed as such); ``--stick-only`` runs the stick-slip family alone.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass
from functools import lru_cache
from multiprocessing import get_context
from pathlib import Path

import numpy as np
import pinocchio as pin
from common import aba_seconds, fast_reference, paper_motion, radau_reference

from flexarm_pin.control.controllers import JointPD, JointReference, TorqueTable
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import paper_arm
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.simulation.accuracy import stick_slip_warning
from flexarm_pin.simulation.integrate import simulate
from flexarm_pin.simulation.stepping import Adaptive, Fixed

DURATION = 1.5  # s
OUTPUT_DT = 0.01  # s, samples compared with the reference
TABLE_DT = 1e-3  # s, sampling of the torque table
SETTINGS = (  # label, stepping
    ("default (BDF3, tol 5e-6 m)", Adaptive()),
    ("tol 2e-5 m", Adaptive(tol=2e-5)),
    ("tol 1e-6 m", Adaptive(tol=1e-6)),
    ("BDF2, tol 5e-6 m", Adaptive(order=2)),
    ("BDF2, fixed 1 ms", Fixed(1e-3, order=2)),
    ("BDF3, fixed 0.77 ms", Fixed(OUTPUT_DT / 13, order=3)),
)


def bdf3_stability_limit(arm: ArmModel) -> tuple[float, np.ndarray]:
    """Largest fixed BDF3 step stable on the arm's linearized modes at the straight configuration, s,
    and those modes' eigenvalues (motors free, no friction: Pinocchio's ABA derivatives)."""
    nv, q = arm.nv, arm.neutral()
    da_dq, da_dv, minv = pin.computeABADerivatives(arm.model, arm.model.createData(), q, np.zeros(nv), np.zeros(nv))
    minv = np.triu(minv) + np.triu(minv, 1).T
    jac = np.block([[np.zeros((nv, nv)), np.eye(nv)], [da_dq - minv * arm.stiffness, da_dv - minv * arm.damping]])
    lam = np.linalg.eigvals(jac)

    def stable(h: float) -> bool:  # roots of (11/6 - h lambda) z^3 - 3 z^2 + 3/2 z - 1/3 inside the unit circle
        return all(np.max(np.abs(np.roots([11 / 6 - h * x, -3.0, 1.5, -1 / 3]))) <= 1 + 1e-12 for x in lam)

    lo, hi = 1e-5, 1e-2
    for _ in range(40):  # bisection on a geometric scale
        mid = np.sqrt(lo * hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo, lam[lam.imag > 1e-9]


def reference_ends(arm: ArmModel, table: TorqueTable, dist: Disturbances, cache: Path | None) -> np.ndarray:
    """Link ends (K, N, 2) of the Radau reference (rtol = atol = 1e-9) at OUTPUT_DT samples."""
    ref = radau_reference(arm, table, dist, duration=DURATION, output_dt=OUTPUT_DT, cache=cache)
    print(f"  reference: {float(ref['wall_s']):.0f} s wall when computed, {int(ref['nfev'])} function evaluations")
    return arm.ends_trajectory(ref["q"])


def accuracy_table(cache: Path | None, with_reference: bool) -> dict:
    arm = ArmModel.from_params(paper_arm())
    table, _ = paper_motion(arm, table_dt=TABLE_DT)
    dist = Disturbances.paper()
    aba = aba_seconds(arm, 2000)
    print(f"paper arm: {arm.nv} joints; one pin.aba: {aba * 1e6:.1f} us")
    limit, modes = bdf3_stability_limit(arm)
    zeta = -modes.real / np.abs(modes)
    light = np.abs(modes)[zeta < 0.1]
    print(
        f"linearized modes with damping ratio < 0.1: {light.size}, {light.min():.1f} .. {light.max():.1f} rad/s; "
        f"fixed-step BDF3 is stable on all modes up to {limit * 1e3:.3f} ms"
    )
    ref = reference_ends(arm, table, dist, cache) if with_reference else None
    data = arm.create_data()
    simulate(arm, table, duration=0.05, disturbances=dist, data=data)  # compile the kernels
    print(f"{'setting':28s} {'wall/sim s':>10s} {'steps':>6s} {'rejected':>8s} {'step/ABA':>8s} {'max tip err m':>13s}")
    rows = {}
    for label, stepping in SETTINGS:
        run = simulate(arm, table, duration=DURATION, disturbances=dist, stepping=stepping, output_dt=OUTPUT_DT, data=data)
        per_step = run.wall_time_s / (run.n_steps + run.meta["rejected"])
        err = float(np.max(np.abs(run.ends - ref))) if ref is not None else float("nan")
        rows[label] = {
            "wall_per_sim_s": run.wall_time_s / DURATION,
            "steps": run.n_steps,
            "step_over_aba": per_step / aba,
            "max_tip_error_m": err,
        }
        print(
            f"{label:28s} {run.wall_time_s / DURATION:10.3f} {run.n_steps:6d} {run.meta['rejected']:8d} "
            f"{per_step / aba:8.2f} {err:13.2e}"
        )
    run = simulate(arm, table, duration=DURATION, disturbances=dist, output_dt=1e-4, data=data)
    q = run.ends[:: int(round(OUTPUT_DT / 1e-4))]
    print(
        f"tip excursion: x {q[:, -1, 0].min():.3f} .. {q[:, -1, 0].max():.3f} m, "
        f"y {q[:, -1, 1].min():.3f} .. {q[:, -1, 1].max():.3f} m"
    )
    w = run.v[:, arm.motor_v]
    print("motor rate sign changes (stick-slip):", [int(np.sum(np.diff(np.sign(w[:, i])) != 0)) for i in range(w.shape[1])])
    steps = {}
    for label, d in (("with friction and cogging", dist), ("without them", Disturbances())):
        times = simulate(arm, table, duration=DURATION, disturbances=d, output_dt=OUTPUT_DT, data=data).step_times
        counts = np.histogram(times, bins=np.arange(0.0, DURATION + 0.05, 0.1))[0]
        steps[label] = counts.tolist()
        print(f"default steps per 0.1 s, {label} ({len(times)} in all): {' '.join(str(c) for c in counts)}")
    return {"aba_us": aba * 1e6, "bdf3_stability_limit_s": limit, "steps_per_0.1s": steps, "settings": rows}


@dataclass(frozen=True)
class SineTorque:
    """Open-loop motor torques a_i sin(2 pi f_i t + phi_i) (N m) for t < off_after_s, zero after."""

    amplitude: tuple[float, float]  # N m
    frequency: tuple[float, float]  # Hz
    phase: tuple[float, float] = (0.0, 0.0)  # rad
    off_after_s: float = float("inf")

    def controller(self, arm: ArmModel):
        a, f, phi = (np.asarray(x, dtype=float) for x in (self.amplitude, self.frequency, self.phase))
        off = np.zeros(2)
        return lambda t, q=None, v=None: off if t >= self.off_after_s else a * np.sin(2.0 * np.pi * f * t + phi)


@dataclass(frozen=True)
class PointPD:
    """Collocated PD holding the motors at fixed angles (rad), gains of the paper's plain-PD baseline."""

    theta: tuple[float, float]  # rad
    kp: tuple[float, float] = (25.0, 22.0)  # N m/rad
    kd: tuple[float, float] = (4.2, 2.2)  # N m s/rad

    def controller(self, arm: ArmModel) -> JointPD:
        ref = JointReference(np.array([0.0, DURATION]), np.tile(self.theta, (2, 1)), np.zeros((2, 2)))
        return JointPD(ref, arm.motor_v, np.asarray(self.kp), np.asarray(self.kd))


STICK_SLIP = (  # label, motion; friction and cogging on, 1.5 s from rest, straight
    ("0.8 sin 3 pi t, 0.3 sin(2 pi t + 0.5), off at 1.2 s", SineTorque((0.8, 0.3), (1.5, 1.0), (0.0, 0.5), 1.2)),
    ("2 sin 2 pi t, 0.6 sin 2 pi t", SineTorque((2.0, 0.6), (1.0, 1.0))),
    ("lower: 0.4 sin 2 pi t, 0.15 sin 2 pi t", SineTorque((0.4, 0.15), (1.0, 1.0))),
    ("higher: 3 sin 2 pi t, 1 sin 2 pi t", SineTorque((3.0, 1.0), (1.0, 1.0))),
    ("faster: 1 sin 5 pi t, 0.4 sin 7 pi t", SineTorque((1.0, 0.4), (2.5, 3.5))),
    ("motor 2 at rest: 1 sin 2 pi t, 0", SineTorque((1.0, 0.0), (1.0, 1.0))),
    ("PD to (0.2, 0.3) rad", PointPD((0.2, 0.3))),
    # marginal: amplitudes within 25 % of the static friction torque tau_S = 0.2 N m, just above breakaway
    ("marginal: 0.22 sin 2 pi t, 0.22 sin(2 pi t + 0.5), off at 1.2 s", SineTorque((0.22, 0.22), (1.0, 1.0), (0.0, 0.5), 1.2)),
    ("marginal: 0.24 sin 3 pi t, 0.21 sin(2 pi t + 0.5), off at 1 s", SineTorque((0.24, 0.21), (1.5, 1.0), (0.0, 0.5), 1.0)),
    ("marginal, motor 1: 0.23 sin 2 pi t, 0, off at 1.3 s", SineTorque((0.23, 0.0), (1.0, 1.0), (0.0, 0.0), 1.3)),
    ("marginal, motor 2: 0, 0.22 sin 2 pi t, off at 0.8 s", SineTorque((0.0, 0.22), (1.0, 1.0), (0.0, 0.0), 0.8)),
)
STICK_SETTINGS = (  # label, stepping of simulate; the first is the default, run with check=True for its estimate
    ("default", Adaptive()),
    ("1e-9, <=0.1ms", Adaptive(tol=1e-9, max_dt=1e-4)),  # where Radau converges, within 1e-5 m
    ("<=0.1ms", Adaptive(max_dt=1e-4)),  # the stick-slip setting, [simulation] dt = 1e-4 (docs/integrator.md)
)
STICK_RTOLS = (1e-7, 1e-8)  # Radau's two tolerances (rtol = atol): their distance is a motion's conditioning
SENSITIVE = 1e-6  # m: Radau at the two tolerances farther apart than this makes a motion "sensitive"
CONVERGENCE_TOLS = (5e-6, 1e-6, 3e-7, 1e-7, 1e-8, 1e-9, 1e-10)  # m, the first motion's convergence table
FLAT = 0.01  # an error within 1 % of the last (looser) tolerance's is flat, not falling
CONVERGENCE_MAX_DT = (1e-3, 1e-4)  # s, its rows: the default largest step and the stick-slip setting's
# the fast path as a tight reference (--stick-fast-reference): steps of at most 0.1 ms, chosen when the smallest step
# was 1e-6 of the largest (the PD motion's start, whose steps go down to 1.9e-10 s, stalled at 1 ms below tol 1e-9)
FAST_REFERENCE = Adaptive(tol=3e-11, max_dt=1e-4)
FAST_CHECK = Adaptive(tol=1e-10, max_dt=1e-4)  # its distance to FAST_REFERENCE is the fast reference's level


def _distance(a: np.ndarray, b: np.ndarray) -> float:
    """Largest link-end distance between two (K, N, 2) samplings, m."""
    return float(np.max(np.linalg.norm(a - b, axis=-1)))


def _references(arm: ArmModel, control, dist: Disturbances, cache: Path, key: str | None, *, compute: bool) -> dict:
    """Link ends (K, N, 2) of Radau at each of STICK_RTOLS (None where not cached and not ``compute``); the
    reference is the tightest there is, its ``source`` named; ``self_m`` the two Radau runs' distance (or None)."""
    ends = {}
    for rtol in STICK_RTOLS:
        radau = radau_reference(arm, control, dist, duration=DURATION, output_dt=OUTPUT_DT, rtol=rtol, atol=rtol,
                                cache=cache, key=key, compute=compute)  # fmt: skip
        ends[rtol] = None if radau is None else arm.ends_trajectory(radau["q"])
    have = [r for r in STICK_RTOLS if ends[r] is not None]
    loose, tight = STICK_RTOLS[0], STICK_RTOLS[-1]
    both = ends[loose] is not None and ends[tight] is not None
    return {
        "ends": ends[have[-1]] if have else None,
        "source": f"radau {have[-1]:g}" if have else "none",
        "self_m": _distance(ends[loose], ends[tight]) if both else None,
    }


def _case_row(arm: ArmModel, control, dist: Disturbances, ref: dict, data) -> dict:
    """One motion: error against ``ref`` and ABA calls (steps + rejected) at each of STICK_SETTINGS, the default
    run's ``accuracy_estimate_m`` (``simulate(check=True)``), its stick-slip count and whether it warns."""
    row: dict = {"reference": ref["source"], "radau_self_m": ref["self_m"], "settings": {}}
    kw = dict(duration=DURATION, disturbances=dist, output_dt=OUTPUT_DT, data=data, signals=False)
    for i, (label, stepping) in enumerate(STICK_SETTINGS):
        run = simulate(arm, control, stepping=stepping, check=i == 0, **kw)
        error = None if ref["ends"] is None else _distance(run.ends, ref["ends"])
        row["settings"][label] = {"error_m": error, "calls": run.n_steps + run.meta["rejected"]}
        if i == 0:
            stick = run.meta.get("stick_slip")
            row["repeated_sign_changes"] = [0, 0] if stick is None else [m["count"] for m in stick["motors"]]
            row["warned"] = stick_slip_warning(run) is not None
            row["estimate_m"] = run.meta["accuracy_estimate_m"]
            check = run.meta["accuracy_check"]
            row["check_calls"] = check["n_steps"] + check["rejected"]
            row["estimate_ratio"] = None if not error else row["estimate_m"] / error
    row["sensitive"] = ref["self_m"] is not None and ref["self_m"] > SENSITIVE
    return row


@lru_cache(maxsize=1)
def _family(rods: int) -> tuple:
    """The arm of ``rods`` per link, the paper's disturbances, a data, and the cases (label, controller, cache key):
    the large-deflection case, then STICK_SLIP; built once per process (a job's worker builds its own)."""
    arm = ArmModel.from_params(paper_arm(segments=rods))
    dist = Disturbances.paper()
    table, _ = paper_motion(arm, table_dt=TABLE_DT)
    data = arm.create_data()
    simulate(arm, table, duration=0.05, disturbances=dist, data=data)  # compile the kernels
    cases = [("large deflection (tau_0 table)", table, None)]
    cases += [(label, motion.controller(arm), f"stick-slip {motion!r}") for label, motion in STICK_SLIP]
    return arm, dist, data, cases


def _case_job(rods: int, index: int, cache: Path, compute: bool, fast: bool) -> tuple[dict, np.ndarray | None]:
    """Case ``index`` of ``_family(rods)``: its row (``_case_row``) and its reference's link ends."""
    arm, dist, data, cases = _family(rods)
    label, control, key = cases[index]
    ref = _references(arm, control, dist, cache, key, compute=compute)
    if ref["ends"] is None and fast:
        tight = fast_reference(arm, control, dist, duration=DURATION, output_dt=OUTPUT_DT, stepping=FAST_REFERENCE,
                               cache=cache, key=key)  # fmt: skip
        ref["ends"], ref["source"] = arm.ends_trajectory(tight["q"]), "fast 3e-11"
    return {"motion": label, **_case_row(arm, control, dist, ref, data)}, ref["ends"]


def _convergence_job(rods: int, max_dt: float, tol: float, ends: np.ndarray | None) -> tuple[float, int]:
    """The first motion of STICK_SLIP at ``Adaptive(tol, max_dt)``: its error against ``ends`` and its ABA calls."""
    arm, dist, data, _ = _family(rods)
    control = STICK_SLIP[0][1].controller(arm)
    run = simulate(arm, control, duration=DURATION, disturbances=dist, stepping=Adaptive(tol=tol, max_dt=max_dt),
                   output_dt=OUTPUT_DT, data=data, signals=False)  # fmt: skip
    error = float("nan") if ends is None else _distance(run.ends, ends)
    return error, run.n_steps + run.meta["rejected"]


def _print_row(label: str, row: dict) -> None:
    def num(x: float | None, width: int = 9, fmt: str = ".2e") -> str:
        return f"{'-':>{width}s}" if x is None else f"{x:{width}{fmt}}"

    cells = "".join(f" {num(s['error_m'], 16)} {s['calls']:6d}" for s in row["settings"].values())
    self_m = "not cached" if row["radau_self_m"] is None else f"{row['radau_self_m']:.1e}"
    print(
        f"{label:64s} {row['reference']:>11s} {self_m:>10s} {'sensitive' if row['sensitive'] else '':9s} "
        f"{row['repeated_sign_changes']!s:>10s} {'yes' if row['warned'] else 'no':>6s}{cells} {num(row['estimate_m'])} "
        f"{num(row['estimate_ratio'], 6, '.2f')}",
        flush=True,
    )


def _trend(errors: list[float]) -> str:
    """How errors at ever tighter tolerances go: "falls" (each below the last), "flat at tol ..." (within
    FLAT of the last, never above it), "rises at tol ..." (above the last by more than FLAT)."""
    rises = [t for t, a, b in zip(CONVERGENCE_TOLS[1:], errors, errors[1:], strict=False) if b > a * (1 + FLAT)]
    flat = [t for t, a, b in zip(CONVERGENCE_TOLS[1:], errors, errors[1:], strict=False) if a <= b <= a * (1 + FLAT)]
    if rises:
        return "rises at tol " + ", ".join(f"{t:g}" for t in rises)
    return "falls" if not flat else "flat at tol " + ", ".join(f"{t:g}" for t in flat)


def convergence_jobs(rods: int, ends: np.ndarray | None, pool: Executor) -> dict:
    """The first motion's runs at each of CONVERGENCE_TOLS, for each largest step of CONVERGENCE_MAX_DT, submitted
    to ``pool``, its error against ``ends`` (its reference) to come: largest step -> futures."""
    return {dt: [pool.submit(_convergence_job, rods, dt, tol, ends) for tol in CONVERGENCE_TOLS] for dt in CONVERGENCE_MAX_DT}


def convergence_table(jobs: dict) -> dict:
    """The first motion's convergence table from ``convergence_jobs``; each row says whether it falls
    monotonically (``_trend``)."""
    print(f"\nconvergence of the first motion ({STICK_SLIP[0][0]}), link-end error against the reference, m (ABA calls)")
    print(f"{'largest step':>12s}" + "".join(f" {'tol ' + format(t, 'g'):>18s}" for t in CONVERGENCE_TOLS) + "  trend")
    out = {}
    for max_dt, row in jobs.items():
        errors, calls = (list(x) for x in zip(*(job.result() for job in row), strict=True))
        trend = "no reference" if np.isnan(errors).any() else _trend(errors)
        cells = "".join(f" {e:9.3e} ({c:6d})" for e, c in zip(errors, calls, strict=True))
        print(f"{max_dt * 1e3:10.1f}ms{cells}  {trend}", flush=True)
        out[max_dt] = {"errors_m": errors, "calls": calls, "trend": trend}
    return out


def stick_slip_table(rods: int, cache: Path, *, quick: bool, fast: bool = False, jobs: int = 1) -> dict:
    """Error, cost and the a posteriori estimate of ``simulate`` on the stick-slip family and the large case.

    A motion's reference is Radau at the tightest of STICK_RTOLS cached (computed unless ``quick`` or ``fast``);
    with ``fast``, where none is, the fast path at FAST_REFERENCE instead.  Radau's distance between
    STICK_RTOLS is the motion's conditioning: over SENSITIVE, the motion is sensitive.  The motions' runs
    spread over ``jobs`` processes (counts and errors do not depend on it); rows print in order.
    """
    cases = _family(rods)[3]
    rtols = " and ".join(f"{r:g}" for r in STICK_RTOLS)
    print(f"\nstick-slip family and the large-deflection case on the 2 x {rods} arm, {DURATION} s, friction and cogging")
    print(f"reference: Radau at rtol = atol = {rtols} (the tighter where cached); errors are link-end distances, m")
    print(f"{jobs} process(es); warned: the default run's stick-slip warning line (accuracy.stick_slip_warning)")
    head = "".join(f" {'err ' + label:>16s} {'calls':>6s}" for label, _ in STICK_SETTINGS)
    print(
        f"{'motion':64s} {'reference':>11s} {'Radau self':>10s} {'':9s} {'repeated':>10s} {'warned':>6s}{head} "
        f"{'estimate':>9s} {'ratio':>6s}"
    )
    t0 = time.perf_counter()
    with ProcessPoolExecutor(jobs, mp_context=get_context("fork")) as pool:
        submitted = [pool.submit(_case_job, rods, i, cache, not (quick or fast), fast) for i in range(len(cases))]
        rows, convergence = [], {}
        for i, job in enumerate(submitted):
            row, ends = job.result()
            _print_row(row["motion"], row)
            rows.append(row)
            if i == 1:  # the first motion of STICK_SLIP: its reference is the convergence table's
                convergence = convergence_jobs(rods, ends, pool)
        convergence = convergence_table(convergence)
    wall = time.perf_counter() - t0
    print(f"stick-slip part: {wall:.0f} s of wall on {jobs} process(es)")
    return {"rods": rods, "rtols": list(STICK_RTOLS), "jobs": jobs, "wall_s": wall, "cases": rows, "convergence": convergence}


_CHILD = """
import json, sys, time
import numpy as np
sys.path.insert(0, {bench!r})
from common import paper_motion, aba_seconds
from simulate_paper_arm import DURATION, TABLE_DT
from flexarm_pin.simulation.integrate import simulate
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import paper_arm
from flexarm_pin.model.torques import Disturbances
def rss():
    return int(open("/proc/self/statm").read().split()[1]) * 4096
arm = ArmModel.from_params(paper_arm(segments={n}))
r0 = rss()
data = arm.create_data()
data.M[:] = 0.0  # touch it
import pinocchio as pin
pin.computeABADerivatives(arm.model, data, arm.neutral(), arm.neutral(), arm.neutral())  # every buffer in use
mem = rss() - r0
table, _ = paper_motion(arm, table_dt=TABLE_DT)
simulate(arm, table, duration=0.05, disturbances=Disturbances.paper(), data=data)
run = simulate(arm, table, duration=DURATION, disturbances=Disturbances.paper(), output_dt=0.01, data=data)
print(json.dumps({{"rods": {n}, "nv": arm.nv, "wall_per_sim_s": run.wall_time_s / DURATION, "steps": run.n_steps,
                  "aba_us": aba_seconds(arm, 300) * 1e6, "model_and_data_bytes": mem}}))
"""


def scaling(rods: list[int]) -> dict:
    """Each size in a fresh process, so that its memory is its own."""
    print(
        f"\n{'rods/link':>9s} {'joints':>6s} {'wall/sim s':>10s} {'steps':>6s} {'ABA us':>7s} {'s per step per joint (us)':>24s}"
        f" {'Data GB (touched)':>18s} {'bytes / nv^3':>12s}"
    )
    out = []
    for n in rods:
        code = _CHILD.format(bench=str(Path(__file__).parent), n=n)
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
        if res.returncode != 0:
            print(f"{n:9d}  failed: {res.stderr.strip().splitlines()[-1] if res.stderr else res.returncode}")
            break
        row = json.loads(res.stdout.strip().splitlines()[-1])
        out.append(row)
        print(
            f"{n:9d} {row['nv']:6d} {row['wall_per_sim_s']:10.3f} {row['steps']:6d} {row['aba_us']:7.1f} "
            f"{row['wall_per_sim_s'] * DURATION / row['steps'] / row['nv'] * 1e6:24.3f} {row['model_and_data_bytes'] / 1e9:18.3f}"
            f" {row['model_and_data_bytes'] / row['nv'] ** 3:12.1f}"
        )
    fits = {}
    for label, rows in (("10..200", [r for r in out if 10 <= r["rods"] <= 200]), ("all sizes", out)):
        if len(rows) < 3:
            continue
        x = np.log([r["rods"] for r in rows])
        fit = np.polyfit(x, np.log([r["wall_per_sim_s"] for r in rows]), 1)[0]
        fit_step = np.polyfit(x, np.log([r["wall_per_sim_s"] * DURATION / r["steps"] for r in rows]), 1)[0]
        mem = np.polyfit(x, np.log([max(r["model_and_data_bytes"], 1) for r in rows]), 1)[0]
        print(f"fitted exponents against rods ({label}): wall time {fit:.2f}, cost per step {fit_step:.2f}, memory {mem:.2f}")
        fits[label] = {"wall_exponent": fit, "per_step_exponent": fit_step, "memory_exponent": mem}
    return {"rows": out, "fits": fits}


ROOT = Path(__file__).resolve().parents[1]
AGAINST = "d358669"  # the last commit before the own-rig work
# Child code, the same for both trees: it imports the tree on its PYTHONPATH, without the editable install's
# finder (which would map flexarm_pin.urdf_templates to this checkout's); the API differences of the earlier
# commit (simulate's keywords, a Trajectory with ``steps``, no signals) are told apart by inspection.
_SPEED_CHILD = """
import sys
sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in getattr(f, "__module__", "")]
import inspect, json, time
import numpy as np
import pinocchio as pin
import flexarm_pin
try:
    from flexarm_pin.control.controllers import TorqueTable
    from flexarm_pin.simulation.integrate import simulate
    from flexarm_pin.model.arm import ArmModel
    from flexarm_pin.model.params import paper_arm
    from flexarm_pin.model.torques import Disturbances
except ImportError:  # a commit before the subpackages
    from flexarm_pin.control import TorqueTable  # the flat layout
    from flexarm_pin.integrate import simulate  # the flat layout
    from flexarm_pin.model import ArmModel  # the flat layout
    from flexarm_pin.params import paper_arm  # the flat layout
    from flexarm_pin.torques import Disturbances  # the flat layout
assert flexarm_pin.__file__.startswith({tree!r}), flexarm_pin.__file__
arm = ArmModel.from_params(paper_arm())
table = TorqueTable.from_csv({table!r})
dist = Disturbances.paper()
data = arm.data if hasattr(arm, "data") else arm.create_data()
params = inspect.signature(simulate).parameters
has_signals = "signals" in params
def run(duration, signals):
    kw = dict(duration=duration, disturbances=dist, output_dt={output_dt!r})
    if has_signals:
        kw.update(data=data, signals=signals)
    wall, cpu = time.perf_counter(), time.process_time()
    out = simulate(arm, table, **kw) if has_signals else simulate(arm, controller=table, **kw)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    steps = out.n_steps if hasattr(out, "n_steps") else out.steps
    meta = out.meta if hasattr(out, "meta") else out.info
    return {{"call_s": wall, "call_cpu_s": cpu, "integration_s": out.wall_time_s, "steps": steps, "rejected": meta["rejected"]}}
def aba_seconds(repeats=300):
    rng = np.random.default_rng(1)
    q, v, tau = rng.normal(size=(3, arm.nv)) * 0.1
    walls, cpus = [], []
    for _ in range(5):
        wall, cpu = time.perf_counter(), time.process_time()
        for _ in range(repeats):
            pin.aba(arm.model, data, q, v, tau)
        walls.append((time.perf_counter() - wall) / repeats)
        cpus.append((time.process_time() - cpu) / repeats)
    return float(np.median(walls)), float(np.median(cpus))
run(0.05, True)  # compile and load the kernels
rows = []
for signals in ((False, True) if has_signals else (False,)):
    aba, aba_cpu = aba_seconds()  # beside each run: the load changes
    rows.append({{"signals": signals, "aba_s": aba, "aba_cpu_s": aba_cpu, **run({duration!r}, signals)}})
print(json.dumps({{"nv": arm.nv, "has_signals": has_signals, "rows": rows}}))
"""
_CLI_LAUNCHER = (
    "import sys; sys.meta_path[:] = [f for f in sys.meta_path if 'editable' not in getattr(f, '__module__', '')]; "
    "from flexarm_pin.cli import main; sys.exit(main(sys.argv[1:]))"
)
CASE_TOML = f"""[simulation]
duration = {DURATION}
output_dt = 0.001

[input]
torque_table = "tau.csv"

[disturbances]
friction = true
cogging = true
"""


def _tree_env(tree: Path) -> dict:
    return {**os.environ, "PYTHONPATH": str(tree), "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


def _in_process(tree: Path, case: Path) -> dict:
    """One child process of ``tree``: its runs of the case without and with signals, each beside an ABA timing."""
    code = _SPEED_CHILD.format(tree=str(tree), table=str(case / "tau.csv"), output_dt=1e-3, duration=DURATION)
    res = subprocess.run([sys.executable, "-c", code], cwd=tree, env=_tree_env(tree), capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"the measurement in {tree} failed:\n{res.stderr}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def _cli_process(tree: Path, case: Path) -> tuple[float, float]:
    """Wall (s) and peak resident memory (MiB) of one ``flexarm simulate`` process of ``tree`` on the case."""
    args = [sys.executable, "-c", _CLI_LAUNCHER, "simulate", str(case / "case.toml"), "-o", str(case / "out.npz"), "--quiet"]
    wall = time.perf_counter()
    child = subprocess.Popen(args, cwd=tree, env=_tree_env(tree), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(child.pid, 0)  # this child's own peak, not the largest of all children
    wall = time.perf_counter() - wall
    child.returncode = os.waitstatus_to_exitcode(status)
    if child.returncode != 0:
        raise RuntimeError(f"flexarm simulate of {tree} exited {child.returncode}: {child.stderr.read().decode()}")
    return wall, usage.ru_maxrss / 1024.0  # ru_maxrss is in KiB on Linux


def _speed_figures(measured: list[dict]) -> dict:
    """Medians of the in-process rows: ABA time, and ABA-equivalents per simulated second and per step
    (wall time over one ABA's wall; ``cpu``: the process's CPU time over one ABA's, steadier under load)."""
    out = {}
    for signals in (False, True):
        rows = [r for r in measured if r["signals"] == signals]
        if not rows:
            continue
        key = "with_signals" if signals else "without_signals"
        out[key] = {
            "aba_us": float(np.median([r["aba_s"] for r in rows])) * 1e6,
            "steps": rows[0]["steps"],
            "rejected": rows[0]["rejected"],
            "integration_aba_per_sim_s": float(np.median([r["integration_s"] / r["aba_s"] / DURATION for r in rows])),
            "integration_aba_per_step": float(np.median([r["integration_s"] / r["aba_s"] / r["steps"] for r in rows])),
            "call_aba_per_sim_s": float(np.median([r["call_s"] / r["aba_s"] / DURATION for r in rows])),
            "call_aba_per_step": float(np.median([r["call_s"] / r["aba_s"] / r["steps"] for r in rows])),
            "call_s": float(np.median([r["call_s"] for r in rows])),
            "call_cpu_aba_per_sim_s": float(np.median([r["call_cpu_s"] / r["aba_cpu_s"] / DURATION for r in rows])),
            "call_cpu_aba_per_step": float(np.median([r["call_cpu_s"] / r["aba_cpu_s"] / r["steps"] for r in rows])),
        }
    return out


def speed_against(commit: str, repeats: int) -> dict:
    """Part 0 of the module docstring: this tree against ``commit``, measured alternately in one run."""
    rev = subprocess.run(["git", "rev-parse", "--short", commit], cwd=ROOT, capture_output=True, text=True, check=True)
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True)
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT, capture_output=True, text=True)
    with tempfile.TemporaryDirectory(prefix="flexarm_speed_") as tmp:
        old_tree, case = Path(tmp) / f"flexarm_{rev.stdout.strip()}", Path(tmp) / "case"
        subprocess.run(["git", "worktree", "add", "--detach", str(old_tree), commit], cwd=ROOT, capture_output=True, check=True)
        try:
            case.mkdir()
            arm = ArmModel.from_params(paper_arm())
            table, _ = paper_motion(arm, table_dt=TABLE_DT)  # the same table for both: CSV round-trips exactly
            table.to_csv(case / "tau.csv")
            (case / "case.toml").write_text(CASE_TOML)
            trees = {"new": ROOT, "old": old_tree}
            rows: dict[str, list] = {"new": [], "old": []}
            cli: dict[str, list] = {"new": [], "old": []}
            load = os.getloadavg()[0]
            for _ in range(repeats):  # alternating, so that both see the same load
                for name, tree in trees.items():
                    rows[name] += _in_process(tree, case)["rows"]
                    cli[name].append(_cli_process(tree, case))
            load = (load, os.getloadavg()[0])
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(old_tree)], cwd=ROOT, capture_output=True)
            subprocess.run(["git", "worktree", "prune"], cwd=ROOT, capture_output=True)
    measured = {name: _speed_figures(rows[name]) for name in trees}
    for name in trees:
        walls, peaks = zip(*cli[name], strict=True)
        measured[name]["cli_wall_s"], measured[name]["cli_peak_mib"] = float(np.median(walls)), float(max(peaks))
    new, old = measured["new"], measured["old"]
    label = f"HEAD {head.stdout.strip()}" + (" + uncommitted changes" if dirty.stdout.strip() else "")
    print(
        f"large-deflection case (2 x 99 arm, {DURATION} s, friction and cogging, samples every 1 ms), medians of {repeats} "
        f"alternating child processes per tree; load average {load[0]:.1f} at the start, {load[1]:.1f} at the end:"
    )
    print(f"{'':44s} {'new (' + label + ')':>34s} {'old (' + rev.stdout.strip() + ')':>16s} {'new/old':>8s}")

    def row(text: str, a: float, b: float | None, fmt: str) -> None:
        ratio = f"{a / b:8.2f}" if b else f"{'':8s}"
        print(f"{text:44s} {format(a, fmt):>34s} {format(b, fmt) if b is not None else 'n/a':>16s} {ratio}")

    base = old["without_signals"]
    rows = (
        ("aba_us", "one pin.aba, us", ".1f"),
        ("steps", "accepted steps", "d"),
        ("rejected", "rejected steps", "d"),
        ("integration_aba_per_sim_s", "integration, ABA-eq. per simulated s", ".0f"),
        ("integration_aba_per_step", "integration, ABA-eq. per step", ".2f"),
        ("call_aba_per_sim_s", "simulate call, ABA-eq. per simulated s", ".0f"),
        ("call_aba_per_step", "simulate call, ABA-eq. per step", ".2f"),
        ("call_s", "simulate call, s", ".3f"),
        ("call_cpu_aba_per_sim_s", "simulate call, CPU ABA-eq. per simulated s", ".0f"),
        ("call_cpu_aba_per_step", "simulate call, CPU ABA-eq. per step", ".2f"),
    )
    for key, text in (("without_signals", "without signals"), ("with_signals", "with signals (old: none, its run above)")):
        print(f"  {text}:")
        for field, what, fmt in rows:
            row(f"    {what}", new[key][field], base[field], fmt)
    print(f"  whole flexarm simulate process (imports, arm, run, file; peak: the largest of {repeats}):")
    row("    wall, s", new["cli_wall_s"], old["cli_wall_s"], ".2f")
    row("    peak resident memory, MiB", new["cli_peak_mib"], old["cli_peak_mib"], ".0f")
    return {"against": rev.stdout.strip(), "head": label, "new": new, "old": old}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cache", type=Path, default=Path(__file__).parent / ".cache", help="where the reference is kept")
    p.add_argument("--no-reference", action="store_true", help="skip the accuracy column (no Radau run)")
    p.add_argument("--rods", default="10,25,50,99,150,200,250", help="rods per link for the scaling study")
    p.add_argument("--stick-rods", type=int, default=99, help="rods per link of the arm for the stick-slip family")
    p.add_argument("--quick", action="store_true", help="cached stick-slip references only, no scaling study")
    p.add_argument(
        "--stick-fast-reference",
        action="store_true",
        help=f"stick-slip motions without a cached Radau reference: the fast path at tol {FAST_REFERENCE.tol:g} instead",
    )
    p.add_argument("--stick-only", action="store_true", help="the stick-slip family only")
    p.add_argument("--jobs", type=int, default=1, help="processes the stick-slip family's runs spread over")
    p.add_argument("--against", default=AGAINST, help="the commit whose step loop part 0 measures beside this tree's")
    p.add_argument("--repeats", type=int, default=5, help="runs per tree and setting in part 0 (medians)")
    p.add_argument("--all", action="store_true", help="parts 1-4 too: settings, stick-slip family, scaling")
    args = p.parse_args()
    figures: dict = {}
    if not args.stick_only:
        figures["speed_against"] = speed_against(args.against, args.repeats)
    if (args.all or args.quick) and not args.stick_only:
        figures.update(accuracy_table(args.cache, not args.no_reference))
    if args.all or args.quick or args.stick_only:
        figures["stick_slip"] = stick_slip_table(
            args.stick_rods, args.cache, quick=args.quick, fast=args.stick_fast_reference, jobs=args.jobs
        )
    if args.all and not (args.quick or args.stick_only):
        figures["scaling"] = scaling([int(x) for x in args.rods.split(",") if x])
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
