"""The integrator driver gives the same runs before and after a change to its structure: step counts and
every output sample, bit for bit.

Runs a representative set of cases through ``simulate`` (the paper's arm with friction and cogging
under the rigid-robot torques, adaptive and fixed steps; a short run of the full 2 x 99 arm; PD tracking
with declared gains; a plain-callable PD whose gains are estimated; the stick-slip motions; prescribed
motor motion, adaptive and fixed; a gravity arm released off its equilibrium over a duration that is no
multiple of the sampling; a diverged, a stalled and an interrupted run, whose partial samples count too)
and records, per case, the accepted and rejected steps, the step ends and every output array of the run.

    python benchmarks/driver_identity.py --save /tmp/driver_baseline.npz     # record (e.g. on the old code)
    python benchmarks/driver_identity.py --against /tmp/driver_baseline.npz  # compare with a record

Prints one line per case: steps and rejections now and in the record, the largest absolute
difference over all its arrays (0.0 means bit-identical; NaN entries compare equal), and the wall
time of ``simulate`` now and in the record (noisy on a shared machine: the identity is the point).
Exits 1 if any step count or sample differs.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from common import paper_motion

import flexarm_pin.simulation.integrate as integrate
from flexarm_pin.control.controllers import JointPD, TorqueTable
from flexarm_pin.control.rigid import RigidFeedforward
from flexarm_pin.control.trajectories import linear_path
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams, LinkParams, PayloadParams, paper_arm
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.simulation.prescribed import AngleTable, PrescribedMotion
from flexarm_pin.simulation.stepping import Adaptive, Fixed

ARRAYS = ("t", "q", "v", "z", "u", "a", "ends", "ends_desired", "step_times", "drive_torque", "root_moment")
ARRAYS += ("deflection", "tip_acceleration")


def _arms() -> dict[str, ArmModel]:
    link = LinkParams(length=0.4, segments=5, EI=1.2, damping=0.02)
    gravity = ArmParams(links=(link, link), payload=PayloadParams(mass=0.05, inertia=2e-5), gravity=(0.0, -9.81))
    return {
        "2x20": ArmModel.from_params(paper_arm(segments=20)),
        "2x10": ArmModel.from_params(paper_arm(segments=10)),
        "2x99": ArmModel.from_params(paper_arm(segments=99)),
        "gravity": ArmModel.from_params(gravity),
    }


def _sines(amplitude, frequency, off: float = np.inf) -> Callable:
    a, w = np.asarray(amplitude), 2 * np.pi * np.asarray(frequency)

    def u(t, q, v):
        return a * np.sin(w * t) if t < off else np.zeros(2)

    return u


def _plain_pd(arm: ArmModel, target, kp=(8.0, 6.0), kd=(0.8, 0.5)) -> Callable:
    m, target, kp, kd = arm.motor_v, np.asarray(target), np.asarray(kp), np.asarray(kd)
    return lambda t, q, v: kp * (target - q[m]) - kd * v[m]


def cases() -> dict[str, Callable[[], dict]]:
    """Case name -> a function running it: the keyword arguments of ``simulate``, ``arm`` among them."""
    arms = _arms()
    paper = Disturbances.paper()
    big, small = arms["2x20"], arms["2x10"]
    table, t_end = paper_motion(big)
    path = linear_path.for_arm(small)
    tracking = RigidFeedforward(small, path) + JointPD.tracking(small, path, kp=(25, 22), kd=(4.2, 2.2))
    t = np.linspace(0.0, 0.6, 601)
    angle = AngleTable(t, (0.3 * (1 - np.cos(np.pi * t / 0.6)))[:, None])
    huge = TorqueTable(np.array([0.0, 1.0]), np.array([[1e12, 0.0], [1e12, 0.0]]))
    grav = arms["gravity"]
    q_off = grav.neutral()
    q_off[grav.motor_v] = (0.4, -0.3)
    return {
        "paper 2x20, tau_0 table, friction+cogging, adaptive": dict(
            arm=big, controller=table, duration=t_end, disturbances=paper, output_dt=0.01
        ),
        "paper 2x20, tau_0 table, friction+cogging, fixed BDF2 1 ms": dict(
            arm=big, controller=table, duration=t_end, disturbances=paper, stepping=Fixed(1e-3, order=2), output_dt=0.01
        ),
        "paper 2x20, tau_0 table, fixed BDF3 0.77 ms": dict(
            arm=big, controller=table, duration=t_end, stepping=Fixed(0.01 / 13, order=3), output_dt=0.01
        ),
        "paper 2x20, tau_0 table, adaptive BDF2 tol 1e-6": dict(
            arm=big, controller=table, duration=t_end, disturbances=paper, stepping=Adaptive(tol=1e-6, order=2), output_dt=0.005
        ),
        "paper 2x99, tau_0 table 0.2 s, friction+cogging, 1 ms samples": dict(
            arm=arms["2x99"], controller=paper_motion(arms["2x99"])[0], duration=0.2, disturbances=paper, output_dt=1e-3
        ),
        "2x10 PD tracking (declared gains) + rigid feedforward": dict(
            arm=small, controller=tracking, duration=path.duration + 0.3, disturbances=paper, desired=path, output_dt=0.01
        ),
        "2x10 plain-callable PD to a point (estimated gains)": dict(
            arm=small, controller=_plain_pd(small, (0.2, 0.3)), duration=1.0, disturbances=paper, output_dt=0.01
        ),
        "2x10 stick-slip 0.8 sin 3 pi t, 0.3 sin(2 pi t), off at 1.2 s": dict(
            arm=small, controller=_sines((0.8, 0.3), (1.5, 1.0), 1.2), duration=1.5, disturbances=paper, output_dt=0.01
        ),
        "2x10 stick-slip 0.4 sin 2 pi t, 0.15 sin 2 pi t, steps <= 0.1 ms": dict(
            arm=small,
            controller=_sines((0.4, 0.15), (1.0, 1.0)),
            duration=1.0,
            disturbances=paper,
            stepping=Adaptive(max_dt=1e-4),
            output_dt=0.01,
        ),
        "2x10 prescribed motor 1, torque on motor 2, adaptive": dict(
            arm=small,
            controller=_sines((0.0, 0.2), (0.0, 2.0)),
            duration=0.6,
            disturbances=paper,
            output_dt=0.005,
            prescribed=PrescribedMotion((0,), angle),
        ),
        "2x10 prescribed motor 1, fixed BDF2 0.5 ms": dict(
            arm=small, duration=0.6, stepping=Fixed(5e-4), output_dt=0.01, prescribed=PrescribedMotion((0,), angle)
        ),
        "gravity 2x5 released off equilibrium, duration 0.2555 s (no multiple of 10 ms)": dict(
            arm=grav, duration=0.2555, q0=q_off, output_dt=0.01
        ),
        "gravity 2x5 fixed BDF2 0.3 ms, duration 0.2555 s": dict(
            arm=grav, duration=0.2555, q0=q_off, stepping=Fixed(3e-4), output_dt=0.01
        ),
        "2x10 diverged (1e12 N m, fixed steps)": dict(
            arm=small, controller=huge, duration=0.5, stepping=Fixed(1e-3), output_dt=0.01
        ),
        "2x10 stalled (1e12 N m, adaptive)": dict(arm=small, controller=huge, duration=0.5, output_dt=0.01),
        "2x10 interrupted at 0.3 s": dict(arm=small, controller=_interrupting(_sines((1.0, 0.4), (1.0, 1.0))), duration=1.0),
    }


def _interrupting(controller: Callable) -> Callable:
    def c(t, q, v):
        if t > 0.3:
            raise KeyboardInterrupt
        return controller(t, q, v)

    return c


def run_case(kw: dict) -> tuple[dict, float]:
    """The run's arrays and counts, and the wall time of ``simulate``, s."""
    kw = dict(kw)
    arm = kw.pop("arm")
    # a run that stops early is the error's result (an interrupted one was returned before SimulationInterrupted)
    failures = (integrate.SimulationDiverged, getattr(integrate, "SimulationInterrupted", integrate.SimulationDiverged))
    wall = time.perf_counter()
    try:
        run = integrate.simulate(arm, **kw)
    except failures as e:
        run = e.result
    wall = time.perf_counter() - wall
    out = {"n_steps": np.array(run.n_steps), "rejected": np.array(run.meta["rejected"]), "status": np.array(run.status)}
    for name in ARRAYS:
        x = getattr(run, name)
        if x is not None:
            out[name] = np.asarray(x)
    return out, wall


def largest_difference(a: dict, b: dict) -> float:
    """Largest |difference| over the arrays of two runs (NaN where both are NaN counts as equal); inf if their
    names, shapes or texts differ."""
    if set(a) != set(b):
        return np.inf
    worst = 0.0
    for name in a:
        x, y = a[name], b[name]
        if x.shape != y.shape:
            return np.inf
        if x.dtype.kind in "US":
            if not np.array_equal(x, y):
                return np.inf
            continue
        both_nan = np.isnan(x) & np.isnan(y)
        d = np.where(both_nan, 0.0, np.abs(x.astype(float) - y.astype(float)))
        worst = max(worst, float(np.nanmax(d, initial=0.0)) if not np.any(np.isnan(d)) else np.inf)
    return worst


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--save", type=Path, help="write the runs to this npz (a record to compare with later)")
    p.add_argument("--against", type=Path, help="compare with the runs of this npz")
    p.add_argument("-k", dest="only", help="only the cases whose name contains this text")
    args = p.parse_args(argv)
    record = None
    if args.against is not None:
        with np.load(args.against) as f:
            record = {k: f[k] for k in f.files}
    saved: dict[str, np.ndarray] = {}
    print(f"flexarm_pin from {Path(integrate.__file__).parents[1]}")
    head = f"{'steps':>7s} {'record':>7s} {'rej':>5s} {'record':>6s} {'max |diff|':>10s} {'wall s':>7s} {'record':>7s}"
    print(f"{'case':82s} {head}")
    same = True
    for i, (name, kw) in enumerate(cases().items()):
        if args.only and args.only not in name:
            continue
        out, wall = run_case(kw)
        key = f"case{i:02d}"
        saved.update({f"{key}/{k}": v for k, v in out.items()})
        saved[f"{key}/name"], saved[f"{key}/wall"] = np.array(name), np.array(wall)
        line = f"{name:82s} {int(out['n_steps']):7d}"
        if record is None:
            print(f"{line} {'':7s} {int(out['rejected']):5d} {'':6s} {'':10s} {wall:7.2f}")
            continue
        if f"{key}/name" not in record or str(record[f"{key}/name"]) != name:
            print(f"{line}  (not in the record)")
            same = False
            continue
        rec = {k.split("/", 1)[1]: v for k, v in record.items() if k.startswith(f"{key}/") and k.split("/", 1)[1] in out}
        diff = largest_difference(out, rec)
        same = same and diff == 0.0
        print(
            f"{line} {int(rec['n_steps']):7d} {int(out['rejected']):5d} {int(rec['rejected']):6d} {diff:10.3g} "
            f"{wall:7.2f} {float(record[f'{key}/wall']):7.2f}"
        )
    if args.save is not None:
        np.savez(args.save, **saved)
        print(f"wrote {args.save}")
    if record is not None:
        print("identical: every step count and every sample" if same else "DIFFERENT: see the lines above")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
