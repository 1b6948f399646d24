"""Compliant drives: accuracy against the two-inertia (Spong) model, the limit of a stiff drive, and the cost.

Prints, in one run (ratios within the run are what counts on a shared machine):

1. the two-inertia rig (a rotor J_m = 0.05 kg m^2 coupled by k = 200 N m/rad, c = 0.05 N m s/rad
   to a rigid 0.5 m link with a tip payload, J_l = 0.0633 kg m^2): the relative errors of the
   drive frequency from ``natural_modes`` (motor free: sqrt(k (1/J_m + 1/J_l)); locked:
   sqrt(k / J_l)) and of the damped eigenvalues from ``linearize``; the largest error of a
   0.1 N m torque step's twist (0.5 s) against the closed form, relative to the twist's size,
   from ``simulate`` (adaptive, tol 1e-10) and from ``simulate_reference`` (Radau);
2. the paper's two-link arm with both drives compliant, locked-motor frequencies and a torque
   pulse's tip path against the rigid drive, k = 1e3 .. 1e6 N m/rad;
3. the cost of one more joint per drive: one ``pin.aba`` on the paper arm (``--segments`` rods per
   link) with and without compliant drives, and a run of the paper's rigid torques (straight-line
   case) with k = ``--stiffness`` (damping ratio 0.05 of the rotor on its spring), steps and wall
   per simulated second against the rigid drive.

    python benchmarks/drive_compliance.py [--segments 99] [--stiffness 1e4]
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import replace

import numpy as np
from common import aba_seconds, paper_motion

from flexarm_pin.control.controllers import TorqueTable
from flexarm_pin.design.linear import linearize
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.modes import natural_modes
from flexarm_pin.model.params import ArmParams, LinkParams, PayloadParams, paper_arm
from flexarm_pin.simulation.integrate import simulate
from flexarm_pin.simulation.reference import simulate_reference
from flexarm_pin.simulation.stepping import Adaptive

L, M_LINK, J_M, M_P, J_P = 0.5, 0.4, 0.05, 0.1, 0.005
K, C = 200.0, 0.05
J_L = M_LINK * L**2 / 3 + M_P * L**2 + J_P


def spong_twist(t: np.ndarray, u: float) -> np.ndarray:
    """theta_m - theta_l after a torque step u from rest (two-inertia model, underdamped)."""
    mu = J_M * J_L / (J_M + J_L)
    omega = math.sqrt(K / mu)
    zeta = C / (2 * mu * omega)
    wd = omega * math.sqrt(1 - zeta**2)
    return u * mu / (J_M * K) * (1 - np.exp(-zeta * omega * t) * (np.cos(wd * t) + zeta * omega / wd * np.sin(wd * t)))


def spong_section() -> None:
    link = LinkParams(rigid=True, length=L, mass=M_LINK, hub_inertia=J_M, drive_stiffness=K, drive_damping=C)
    arm = ArmModel.from_params(ArmParams(links=(link,), payload=PayloadParams(mass=M_P, inertia=J_P)))
    free = natural_modes(arm, motors="free").omega[0]
    locked = natural_modes(arm, motors="locked").omega[0]
    w_free, w_locked = math.sqrt(K * (1 / J_M + 1 / J_L)), math.sqrt(K / J_L)
    eig = np.linalg.eigvals(linearize(arm).A)
    moving = np.sort_complex(eig[np.abs(eig) > 1e-6])
    expected = np.sort_complex(np.roots([J_M * J_L / (J_M + J_L), C, K]))
    print("two-inertia rig:")
    print(f"  drive frequency, motor free:   {free:.10f} rad/s, Spong {w_free:.10f}, rel. error {abs(free / w_free - 1):.1e}")
    error = abs(locked / w_locked - 1)
    print(f"  drive frequency, motor locked: {locked:.10f} rad/s, Spong {w_locked:.10f}, rel. error {error:.1e}")
    print(f"  linearize, damped eigenvalues: rel. error {np.max(np.abs(moving - expected) / np.abs(expected)):.1e}")
    u, duration = 0.1, 0.5
    table = TorqueTable(np.array([0.0, duration]), np.array([[u], [u]]))
    fast = simulate(arm, table, duration=duration, stepping=Adaptive(tol=1e-10, max_dt=1e-3))
    ref = simulate_reference(arm, table, duration=duration, rtol=1e-11, atol=1e-12)
    twist = spong_twist(fast.t, u)
    scale = np.max(np.abs(twist))
    for name, run in (("simulate (tol 1e-10)", fast), ("simulate_reference (Radau)", ref)):
        error = np.max(np.abs(-run.q[:, 1] - twist)) / scale
        print(f"  torque step, twist error / twist ({scale:.3g} rad): {error:.1e}  {name}, {run.n_steps} steps")


def stiff_limit_section() -> None:
    base = LinkParams(segments=4)
    rigid_arm = ArmParams(links=(base, base))
    rigid = natural_modes(ArmModel.from_params(rigid_arm), motors="locked").omega[:3]
    duration = 0.4
    t = np.linspace(0.0, duration, 41)
    pulse = np.where(t < 0.2, np.sin(np.pi * t / 0.2) ** 2, 0.0)
    table = TorqueTable(t, np.column_stack([2.0 * pulse, 0.5 * pulse]))
    stepping = Adaptive(tol=1e-9, max_dt=1e-3)
    rigid_tip = simulate(ArmModel.from_params(rigid_arm), table, duration=duration, stepping=stepping).tip
    print("stiff drives against the rigid drive (2 x 4 rods, both drives compliant):")
    print("  k (N m/rad)   locked frequencies (3 lowest), max rel. diff   tip path (torque pulse), max diff (m)")
    for k in (1e3, 1e4, 1e5, 1e6):
        link = replace(base, drive_stiffness=k, drive_damping=0.5)
        arm = ArmModel.from_params(ArmParams(links=(link, link)))
        omega = natural_modes(arm, motors="locked").omega[:3]
        tip = simulate(arm, table, duration=duration, stepping=stepping).tip
        frequencies = np.max(np.abs(omega - rigid) / rigid)
        path = np.max(np.linalg.norm(tip - rigid_tip, axis=1))
        print(f"  {k:9.0e}     {frequencies:.2e}{'':32s}{path:.2e}")


def cost_section(segments: int, stiffness: float) -> None:
    rigid_params = paper_arm(segments=segments)
    jh = rigid_params.links[0].hub_inertia
    # damping ratio 0.05 of the rotor on its spring against a held link, omega = sqrt(k / J_h): c = 2 zeta sqrt(k J_h)
    damping = 2 * 0.05 * math.sqrt(stiffness * jh)
    compliant_params = replace(
        rigid_params, links=tuple(replace(x, drive_stiffness=stiffness, drive_damping=damping) for x in rigid_params.links)
    )
    rigid, compliant = ArmModel.from_params(rigid_params), ArmModel.from_params(compliant_params)
    # interleaved, so that the load of the shared machine falls on both alike; the median of the rounds
    rounds = [(aba_seconds(rigid, repeats=100), aba_seconds(compliant, repeats=100)) for _ in range(7)]
    aba_rigid, aba_compliant = (float(np.median(x)) for x in zip(*rounds, strict=True))
    print(f"cost (paper arm, 2 x {segments} rods, J_h = {jh} kg m^2):")
    print(
        f"  one pin.aba: rigid drives {aba_rigid * 1e6:.1f} us (nv = {rigid.nv}), compliant drives {aba_compliant * 1e6:.1f} us "
        f"(nv = {compliant.nv}): ratio {aba_compliant / aba_rigid:.3f}, joints {compliant.nv / rigid.nv:.3f}"
    )
    table, duration = paper_motion(rigid)
    print(
        f"  paper torques, {duration:g} s: drives k = {stiffness:g} N m/rad, c = {damping:.3g} N m s/rad "
        f"(rotor on its spring {math.sqrt(stiffness / jh) / (2 * math.pi):.1f} Hz, damping ratio 0.05)"
    )
    walls = {}
    for name, arm in (("rigid drives", rigid), ("compliant drives", compliant)):
        t0 = time.perf_counter()
        run = simulate(arm, table, duration=duration)
        walls[name] = time.perf_counter() - t0
        print(f"  {name:17s} {run.n_steps:6d} steps, {walls[name] / duration:.2f} s wall per simulated s, status {run.status}")
    print(f"  wall ratio compliant / rigid: {walls['compliant drives'] / walls['rigid drives']:.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--segments", type=int, default=99, help="rods per link of the cost section's arm (default 99)")
    parser.add_argument("--stiffness", type=float, default=1e4, help="drive stiffness of the cost section, N m/rad (default 1e4)")
    args = parser.parse_args()
    spong_section()
    stiff_limit_section()
    cost_section(args.segments, args.stiffness)


if __name__ == "__main__":
    main()
