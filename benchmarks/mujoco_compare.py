"""The paper's arm in MuJoCo beside flexarm_pin: stability limit, wall time and tip error.

What it measures
----------------
The same motion of the same arm, integrated by each of MuJoCo's stock
integrators (Euler, implicit, implicitfast, RK4 and, from MuJoCo 3.13 on,
discrete) and, in the same process, by ``flexarm_pin.simulation.integrate.simulate`` at its
default tolerance.  For every MuJoCo integrator:

1. the largest stable step, by bisection on a geometric scale (stable: a finite
   state, joint rates below ``integrate.MAX_RATE``, no MuJoCo bad-qacc warning, a
   total energy, kinetic plus elastic, below twice the reference's largest, and
   the tip within ``--bound`` (0.2 m) of the reference: just below its limit RK4
   stays bounded while its undamped stiff modes drive the arm elsewhere).  A
   probe runs the whole motion or ``--probe-steps`` steps, whichever is shorter;
2. a full run at that step, then at smaller steps (halved, or the step that the
   last two runs' observed order predicts for the target, with a margin), until
   the tip is within ``--target`` (1e-4 m) of the reference at every output
   sample or the next run would take more than ``--max-run-seconds`` of wall time;
3. for each run, the wall time per simulated second of the ``mj_step`` calls
   alone ("engine") and of the whole Python loop around them ("loop": torque
   table, cogging, friction state, the spring correction below, sampling), the
   cost per step in ms, and the largest tip error against the reference, m;
4. the step needed for the target, interpolated (power law in the step) between
   the two runs that bracket it, or extrapolated from the two smallest steps run
   when the next one would have been too long (marked so), and the engine wall
   time per simulated second there: the median engine cost per step of all this
   integrator's runs divided by that step (a figure robust to the load of a
   shared machine; the run itself is in the table).

The reference is flexarm_pin's tight-tolerance path (``simulate_reference``,
scipy Radau, rtol = atol = 1e-9 by default), cached in ``--cache`` (default
``benchmarks/.cache/``) under a hash of the URDF, the torque table, the
disturbances and the tolerances: it takes half a minute at 10 rods per link and
20 minutes or more at 99 (over 75 CPU minutes with atol 1e-10).  The cache is
``common.radau_reference``'s, shared with ``benchmarks/simulate_paper_arm.py``: with
its 1 ms torque table and 10 ms samples (``--table-dt 1e-3 --output-dt 0.01``) the
reference it computed is reused.  Instead, ``--reference-ends`` takes the link
ends (.npy) of any other reference of the same motion.  Our
integrator's error is measured against the same reference, its cost per step as
a multiple of one ``pin.aba`` timed in the same run.

How the arm is built in MuJoCo
------------------------------
The URDF of ``flexarm_pin.model.urdf.arm_to_urdf`` is loaded by MuJoCo's own URDF
parser, with a ``<mujoco><compiler/></mujoco>`` element injected (radians, no
visual geoms, no static-body fusing, no inertia balancing).  Rods carrying a
single node mass have a zero rotary inertia, which MuJoCo rejects; 1e-14 kg m^2
is added to each principal inertia (the mass matrices then agree to ~1e-11
relative).  Joint limits, contacts and gravity are switched off (the plane is
horizontal).  Before timing, the script checks at random configurations that
MuJoCo's mass matrix equals Pinocchio's ``crba``, its bias forces ``nle`` and its
link ends ``ArmModel.ends``, and maps MuJoCo's dofs to Pinocchio's velocity
indices by joint name.

Springs and dampers (``--springs``):

* ``native`` (default): MuJoCo's joint stiffness kappa and damping c, so that
  every integrator treats them as implicitly as it can (Euler and implicit*
  integrate damping implicitly; discrete also the stiffness), plus the explicit
  correction kappa (q - sin q) in ``qfrc_applied`` once per step: the model is then
  exactly ours (-kappa sin q - c v), so the Radau reference is the reference of the
  same model.  The correction is O(q^3), tiny here (its largest value is printed).
* ``applied``: no MuJoCo stiffness or damping; -kappa sin q - c v added to
  ``qfrc_passive`` by a Python ``mjcb_passive`` callback, evaluated at every stage
  (RK4) and treated explicitly by every integrator.  The callback's own time is
  measured and left out of the engine time.

Motor torques: the rigid-robot torques of the paper's straight-line case
(``validation.paper_linear_torques``: ``rigid.rigid_torques`` along
``trajectories.linear_path``), linearly interpolated, evaluated at the midpoint of
each step and held over it.  Friction (eq. 14) and cogging (eq. 15) act on the
motor joints through ``qfrc_applied``: cogging at the start of the step, the
friction state tau_f advanced after each step, implicitly in tau_f with the new
motor rate (unconditionally stable for any friction stiffness).  Output samples
are cubic Hermite interpolations of (q, v) between steps, so any step can be
compared at the reference's sample times.

Usage
-----
    python benchmarks/mujoco_compare.py --segments 10     # quick, about a minute
    python benchmarks/mujoco_compare.py                   # the paper's 2 x 99 arm
    python benchmarks/mujoco_compare.py --table-dt 1e-3 --output-dt 0.01 --max-run-seconds 150
                                          # 99 rods on simulate_paper_arm.py's reference, ~20 min

It prints a table of every run and, last, one JSON line with the key figures.
MuJoCo is an optional dependency (``pip install 'flexarm-pin[bench]'``); without
it the script stops with a message and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
from common import CACHE, aba_seconds, log, paper_motion, radau_reference, tips, total_energy
from mujoco_model import INTEGRATORS, MJ_NAMES, MujocoArm, Run, import_mujoco

import flexarm_pin
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import paper_arm
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.simulation.integrate import simulate

MOTION = "rigid torques tau_0 of the paper's linear case (validation.paper_linear_torques)"


def stability_limit(runner, integrator, *, dt0, max_dt, min_dt, rel, probe_steps, probe_seconds, runs, **kw):
    """Largest stable step (s) by bracketing then geometric bisection, and the smallest unstable one.

    Probes run at most ``probe_steps`` steps, and at most about ``probe_seconds``
    of wall time once the cost of a step is known (the whole motion when shorter).
    """
    cache = {}

    def stable(dt):
        if dt not in cache:
            costs = [r.engine_s / r.steps for r in runs if r.integrator == integrator and r.steps > 10]
            steps = probe_steps if not costs else min(probe_steps, max(2000, int(probe_seconds / max(costs))))
            r = runner.run(integrator, dt, kind="probe", max_steps=steps, **kw)
            runs.append(r)
            log(f"  {integrator:12s} dt {dt:.4g} s over {r.sim_s:.4g} s: {'stable' if r.stable else 'unstable: ' + r.reason}")
            cache[dt] = r
        return cache[dt].stable

    lo = hi = None
    dt = dt0
    if stable(dt):
        lo = dt
        while lo < max_dt:
            dt = min(2 * lo, max_dt)
            if stable(dt):
                lo = dt
            else:
                hi = dt
                break
    else:
        hi = dt
        while hi > min_dt:
            dt = hi / 4
            if stable(dt):
                lo = dt
                break
            hi = dt
    if lo is None:
        return None, hi
    while hi is not None and hi / lo > 1 + rel:
        mid = math.sqrt(lo * hi)
        if stable(mid):
            lo = mid
        else:
            hi = mid
    return lo, hi


def needed_step(ladder: list[Run], target: float) -> tuple[float | None, str]:
    """Step (s) for a largest tip error of ``target``, from the error of the runs at several steps.

    Interpolated (power law) between the two runs that bracket the target, or
    extrapolated from the two smallest steps when none reached it, or the largest
    step run when all of them did.
    """
    good = sorted((r for r in ladder if r.stable and r.err > 0), key=lambda r: r.dt)
    ok = [r for r in good if r.err <= target]
    above = [r for r in good if r.err > target]
    if ok and not above:
        return max(r.dt for r in ok), "measured"
    if ok:
        a = max(ok, key=lambda r: r.dt)
        b = min((r for r in above if r.dt > a.dt), key=lambda r: r.dt, default=None)
        if b is None:
            return a.dt, "measured"
        how = "interpolated"
    else:
        if len(good) < 2:
            return None, "unknown"
        a, b = good[:2]  # the two smallest steps
        how = "extrapolated"
    if not (a.err < b.err):
        return (a.dt, "measured") if ok else (None, "not converging")
    p = math.log(b.err / a.err) / math.log(b.dt / a.dt)
    if ok:
        dt = a.dt * (target / a.err) ** (1.0 / p)
        return min(max(dt, a.dt), b.dt), f"{how} (order {p:.2f})"
    # Beyond the runs, assume an order between 1 and 2: every MuJoCo integrator here is at least
    # first order (RK4 too, with inputs held over the step), and a pair of runs that includes one
    # at the edge of stability can show any apparent order.  Order 2 would favour MuJoCo.
    used = min(max(p, 1.0), 2.0)
    dt = a.dt * (target / a.err) ** (1.0 / used)
    return dt, f"{how} (order {p:.2f}" + (f", used {used:g})" if used != p else ")")


def fmt(x, spec=".3g"):
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--segments", type=int, default=99, help="rods per link (default 99, the paper's arm)")
    p.add_argument("--integrators", default=None, help=f"comma-separated subset of {','.join(INTEGRATORS)}")
    p.add_argument("--springs", choices=("native", "applied"), default="native", help="see the module docstring")
    p.add_argument("--cache", type=Path, default=CACHE, help="reference cache folder")
    p.add_argument("--rtol", type=float, default=1e-9, help="reference Radau rtol")
    p.add_argument("--atol", type=float, default=1e-9, help="reference Radau atol")
    p.add_argument("--output-dt", type=float, default=1e-3, help="sampling of the comparison, s")
    p.add_argument("--table-dt", type=float, default=1e-4, help="sampling of the torque table, s")
    p.add_argument(
        "--reference-ends",
        type=Path,
        default=None,
        help="a .npy of link ends (K, N, 2) at --output-dt samples from a tight reference of the same "
        "motion, "
        "instead of computing the Radau reference",
    )
    p.add_argument("--target", type=float, default=1e-4, help="tip accuracy asked for, m")
    p.add_argument("--max-dt", type=float, default=1e-2, help="largest step tried, s")
    p.add_argument("--min-dt", type=float, default=1e-8, help="smallest step tried in the stability search, s")
    p.add_argument("--bisect-rel", type=float, default=0.05, help="relative width of the final stability bracket")
    p.add_argument("--probe-steps", type=int, default=20000, help="most steps of one stability probe")
    p.add_argument("--probe-seconds", type=float, default=60.0, help="about the longest wall time of one probe, s")
    p.add_argument("--max-run-seconds", type=float, default=120.0, help="longest predicted wall time of one full run")
    p.add_argument("--ladder", type=int, default=8, help="most full runs per integrator below the stable step")
    p.add_argument(
        "--bound",
        type=float,
        default=0.2,
        help="a run whose tip strays farther than this from the reference (m) counts as unstable",
    )
    p.add_argument("--no-ours", action="store_true", help="skip flexarm_pin.simulation.integrate.simulate")
    args = p.parse_args(argv)

    mujoco = import_mujoco()
    if mujoco is None:
        return 2
    available = [i for i in INTEGRATORS if hasattr(mujoco.mjtIntegrator, MJ_NAMES[i])]
    if args.integrators:
        chosen = [s.strip() for s in args.integrators.split(",") if s.strip()]
        unknown = [s for s in chosen if s not in INTEGRATORS]
        if unknown:
            p.error(f"unknown integrators {unknown}; choose from {INTEGRATORS}")
        missing = [s for s in chosen if s not in available]
        if missing:
            p.error(f"MuJoCo {mujoco.__version__} has no integrator {missing}")
    else:
        chosen = available

    arm = ArmModel.from_params(paper_arm(segments=args.segments))
    table, duration = paper_motion(arm, table_dt=args.table_dt)
    dist = Disturbances.paper()
    print(f"flexarm_pin {flexarm_pin.__version__}, MuJoCo {mujoco.__version__}, pinocchio {pin.__version__}")
    print(
        f"arm: {arm.n_motors} x {args.segments} rods ({arm.nv} joints); motion: {MOTION}, {duration:g} s; "
        f"friction and cogging on; springs {args.springs}"
    )

    if args.reference_ends is None:
        ref = radau_reference(
            arm, table, dist, duration=duration, output_dt=args.output_dt, rtol=args.rtol, atol=args.atol, cache=args.cache
        )
        ref_q = ref["q"]
        ref["tip"], ref["energy"] = tips(arm, ref_q), total_energy(arm, ref_q, ref["v"])
        print(f"reference: Radau rtol {args.rtol:g}, atol {args.atol:g}, {float(ref['wall_s']):.1f} s wall when computed")
    else:
        ends = np.load(args.reference_ends)
        ref = {"t": np.arange(len(ends)) * args.output_dt, "tip": ends[:, -1, :], "wall_s": np.array(math.nan)}
        if abs(ref["t"][-1] - duration) > 1e-9:
            p.error(f"{args.reference_ends}: {len(ends)} samples every {args.output_dt:g} s do not span {duration:g} s")
        log("reference ends given: a default-tolerance simulate run for the energy bound ...")
        pre = simulate(arm, duration=duration, controller=table, disturbances=dist, output_dt=args.output_dt)
        ref["energy"] = total_energy(arm, pre.q, pre.v)
        ref_q = pre.q
        print(f"reference: link ends from {args.reference_ends} (energy bound from a simulate run)")
    times, ref_tip = ref["t"], ref["tip"]
    energy_bound = 2.0 * float(ref["energy"].max())
    qmax = np.abs(ref_q[:, arm.spring_v]).max()
    kmax = float(np.max(arm.stiffness))
    print(f"largest pseudo-joint angle {qmax:.3g} rad, so |kappa (q - sin q)| <= {kmax * (qmax - math.sin(qmax)):.2g} N m")

    runner = MujocoArm(mujoco, arm, springs=args.springs)
    chk = runner.check()
    print(
        f"MuJoCo vs Pinocchio at 3 random states (relative): M {chk['M']:.1e}, bias forces {chk['nle']:.1e}, "
        f"passive {chk['passive']:.1e}; link ends {chk['ends_m']:.1e} m; dof order "
        f"{'identical' if np.all(runner.perm == np.arange(arm.nv)) else 'permuted (mapped by name)'}"
    )
    if chk["M"] > 1e-9 or chk["nle"] > 1e-9 or chk["passive"] > 1e-9 or chk["ends_m"] > 1e-9:
        print("MuJoCo's model differs from Pinocchio's: stopping", file=sys.stderr)
        return 1

    ours = None
    if not args.no_ours:
        log("flexarm_pin.simulation.integrate.simulate, default tolerance ...")
        traj = simulate(arm, duration=duration, controller=table, disturbances=dist, output_dt=args.output_dt)
        aba = aba_seconds(arm)
        err = float(np.linalg.norm(tips(arm, traj.q) - ref_tip, axis=1).max())
        ours = {
            "wall_per_sim_s": traj.wall_time_s / duration,
            "max_tip_err_m": err,
            "steps": traj.n_steps,
            "ms_per_step": 1e3 * traj.wall_time_s / traj.n_steps,
            "aba_ms": 1e3 * aba,
            "step_in_aba": traj.wall_time_s / traj.n_steps / aba,
            "method": traj.meta.get("method"),
            "tol": traj.meta.get("tol"),
        }

    kw = dict(table=table, dist=dist, times=times, ref_tip=ref_tip, energy_bound=energy_bound, tip_bound=args.bound)
    runs: list[Run] = []
    summary = {}
    for integ in chosen:
        log(f"{integ}: stability search")
        lo, hi = stability_limit(
            runner,
            integ,
            dt0=args.output_dt,
            max_dt=args.max_dt,
            min_dt=args.min_dt,
            rel=args.bisect_rel,
            probe_steps=args.probe_steps,
            probe_seconds=args.probe_seconds,
            runs=runs,
            **kw,
        )
        cost = [r.engine_s / r.steps for r in runs if r.integrator == integ and r.steps > 10]
        step_s = float(np.median(cost)) if cost else math.nan
        entry = {"dt_stable": lo, "dt_unstable": hi, "ms_per_step": 1e3 * step_s}
        ladder: list[Run] = []
        if lo is not None:
            dt = lo
            for _ in range(args.ladder):
                predicted = math.ceil(duration / dt) * step_s * (1.6 if args.springs == "applied" else 1.15)
                if predicted > args.max_run_seconds:
                    log(f"  {integ:12s} dt {dt:.4g} s: skipped, predicted {predicted:.0f} s > --max-run-seconds")
                    entry.setdefault("skipped_dt", dt)
                    entry["skipped_predicted_s"] = predicted
                    break
                prev = next((r for r in runs if r.integrator == integ and r.dt == dt and r.sim_s >= duration - 1e-9), None)
                r = prev if prev is not None else runner.run(integ, dt, kind="full", **kw)
                if prev is None:
                    runs.append(r)
                r.kind = "full"
                ladder.append(r)
                log(
                    f"  {integ:12s} dt {dt:.4g} s: {'err ' + format(r.err, '.3g') + ' m' if r.stable else r.reason}, "
                    f"{r.engine_per_sim_s:.3g} s/sim-s"
                )
                if not r.stable or r.err <= args.target:
                    break
                # halve, or jump to the step the last two runs predict for the target (with a margin)
                guess, how = needed_step(ladder, args.target)
                dt = dt / 2 if guess is None or not how.startswith("extrapolated") else max(min(dt / 2, 0.9 * guess), dt / 64)
        best = ladder[0] if ladder and ladder[0].stable else None
        if best is not None:
            entry.update(
                at_stable={
                    "dt": best.dt,
                    "engine_per_sim_s": best.engine_per_sim_s,
                    "loop_per_sim_s": best.loop_per_sim_s,
                    "max_tip_err_m": best.err,
                }
            )
        elif lo is not None:
            entry.update(
                at_stable={
                    "dt": lo,
                    "engine_per_sim_s": step_s / lo,
                    "loop_per_sim_s": None,
                    "max_tip_err_m": None,
                    "note": "full run skipped (too long); predicted cost",
                }
            )
        dt_need, how = needed_step(ladder, args.target)
        if dt_need is not None and lo is not None and dt_need > lo:
            dt_need = lo
        entry["target"] = {"dt": dt_need, "how": how, "engine_per_sim_s": step_s / dt_need if dt_need else None}
        if dt_need is None and lo is not None and not ladder:
            entry["target"] = {
                "dt": None,
                "how": "no full run; at least the cost at the stable step",
                "engine_per_sim_s": step_s / lo,
                "lower_bound": True,
            }
        hit = [r for r in ladder if r.stable and r.err <= args.target]
        if hit:
            r = max(hit, key=lambda r: r.dt)
            entry["target"]["run"] = {
                "dt": r.dt,
                "max_tip_err_m": r.err,
                "engine_per_sim_s": r.engine_per_sim_s,
                "loop_per_sim_s": r.loop_per_sim_s,
            }
        if ours is not None and ours["max_tip_err_m"] < args.target:
            dt_eq, how_eq = needed_step(ladder, ours["max_tip_err_m"])
            if dt_eq is not None and lo is not None:
                dt_eq = min(dt_eq, lo)
            entry["ours_accuracy"] = {"dt": dt_eq, "how": how_eq, "engine_per_sim_s": step_s / dt_eq if dt_eq else None}
        summary[integ] = entry

    # ------------------------------------------------------------------ report
    print()
    print(
        f"{'integrator':12s} {'dt s':>10s} {'run':>6s} {'stable':>7s} {'sim s':>7s} {'engine s/sim-s':>15s} "
        f"{'loop s/sim-s':>13s} {'max tip err m':>14s} {'ms/step':>8s}"
    )
    for r in runs:
        print(
            f"{r.integrator:12s} {r.dt:10.4g} {r.kind:>6s} {'yes' if r.stable else 'NO':>7s} {r.sim_s:7.3g} "
            f"{fmt(r.engine_per_sim_s):>15s} {fmt(r.loop_per_sim_s):>13s} {fmt(r.err):>14s} {fmt(r.ms_per_step, '.4f'):>8s}"
        )
    if args.springs == "applied":
        cb = sum(r.callback_s for r in runs)
        print(f"(passive callback: {cb:.1f} s in total, left out of the engine times)")
    print()
    print(
        f"{'integrator':12s} {'stable dt s':>12s} {'ms/step':>8s} {'s/sim-s there':>14s} {'err there m':>12s} "
        f"{'dt for ' + format(args.target, 'g') + ' m':>16s} {'s/sim-s':>9s}  how"
    )
    for integ, e in summary.items():
        at = e.get("at_stable", {})
        tg = e["target"]
        print(
            f"{integ:12s} {fmt(e['dt_stable'], '.4g'):>12s} {fmt(e['ms_per_step'], '.4f'):>8s} "
            f"{fmt(at.get('engine_per_sim_s')):>14s} {fmt(at.get('max_tip_err_m')):>12s} {fmt(tg['dt'], '.4g'):>16s} "
            f"{fmt(tg['engine_per_sim_s']):>9s}  {tg['how']}"
        )
    if ours is not None:
        print(
            f"{'ours':12s} {ours['method']}, tol {ours['tol']:g} m: {ours['steps']} steps, {ours['wall_per_sim_s']:.3g} "
            f"s/sim-s, max tip err {ours['max_tip_err_m']:.3g} m, {ours['ms_per_step']:.3f} ms/step = "
            f"{ours['step_in_aba']:.2f} pin.aba ({ours['aba_ms']:.3f} ms)"
        )

    stable_at = {k: e["at_stable"] for k, e in summary.items() if "at_stable" in e}
    best_name = min(stable_at, key=lambda k: stable_at[k]["engine_per_sim_s"]) if stable_at else None
    reach = {k: e["target"] for k, e in summary.items() if e["target"]["engine_per_sim_s"]}
    reach_name = min(reach, key=lambda k: reach[k]["engine_per_sim_s"]) if reach else None
    out = {
        "segments": args.segments,
        "joints": arm.nv,
        "mujoco": mujoco.__version__,
        "springs": args.springs,
        "duration_s": duration,
        "target_m": args.target,
        "reference": (
            {"method": "radau", "rtol": args.rtol, "atol": args.atol, "wall_s": float(ref["wall_s"])}
            if args.reference_ends is None
            else {"ends": str(args.reference_ends)}
        ),
        "output_dt_s": args.output_dt,
        "table_dt_s": args.table_dt,
        "mujoco_best_stable": None if best_name is None else {"integrator": best_name, **stable_at[best_name]},
        "mujoco_for_target": None if reach_name is None else {"integrator": reach_name, **reach[reach_name]},
        "mujoco_integrators": summary,
        "ours": ours,
    }
    if ours is not None:
        if reach_name is not None:
            out["speedup_vs_mujoco_for_target"] = reach[reach_name]["engine_per_sim_s"] / ours["wall_per_sim_s"]
        eq = {k: e["ours_accuracy"] for k, e in summary.items() if e.get("ours_accuracy", {}).get("engine_per_sim_s")}
        if eq:
            eq_name = min(eq, key=lambda k: eq[k]["engine_per_sim_s"])
            out["mujoco_at_our_accuracy"] = {"integrator": eq_name, **eq[eq_name]}
            out["speedup_at_equal_accuracy"] = eq[eq_name]["engine_per_sim_s"] / ours["wall_per_sim_s"]
    print()
    print(json.dumps(out, default=lambda o: float(o) if isinstance(o, np.floating) else str(o)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
