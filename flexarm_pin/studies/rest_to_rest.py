"""Rest-to-rest moves of one link under collocated PD, unshaped and with classical shapers.

linearize + shapers -> joint references -> JointPD -> integrator -> residual vibration

The motor follows a Peisekah move (eq. 21) of ``amplitude`` rad in ``move_time`` s
through the PD of eq. 19.  The shapers are designed on the lowest underdamped mode
of the *closed loop* (the linear model about the straight link at rest, closed by
the same PD: ``linearize.with_motor_pd``), and convolved with the reference angle and
rate.  Every move is then simulated on the full nonlinear model; the residual
vibration is the largest tip deflection across the motor's line (``deflection_1``)
once the shaped command has ended (t >= move_time + the shaper's delay).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexarm_pin.control.controllers import JointPD, JointReference
from flexarm_pin.control.trajectories import peisekah
from flexarm_pin.design.linear import linearize, output_map, with_motor_pd
from flexarm_pin.design.shapers import SHAPERS, Shaper, make_shaper
from flexarm_pin.errors import ConfigError
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.simulation.integrate import simulate
from flexarm_pin.simulation.stepping import Adaptive

AMPLITUDE = 0.5  # rad, the move of the motor
MOVE_TIME = 0.2  # s, shorter than the first closed-loop period: the move excites it
KP, KD = 25.0, 4.2  # N m/rad, N m s/rad: the paper's plain-PD gains of motor 1
SETTLE_PERIODS = 6.0  # periods of the design mode simulated after the shaped move
TOL = 1e-7  # m, integrator tip tolerance (the residuals go down to ~1e-4 m)


@dataclass(frozen=True)
class MoveResult:
    """One simulated move."""

    shaper: str  # "unshaped" or the shaper's name
    delay_s: float  # s, the shaper's duration
    residual_m: float  # m, max |tip deflection| after the shaped command ends
    peak_m: float  # m, max |tip deflection| over the run
    t: np.ndarray  # (K,), s
    deflection: np.ndarray  # (K,), m


def design_mode(arm: ArmModel, *, kp: float = KP, kd: float = KD) -> tuple[float, float]:
    """(f Hz, zeta) of the lowest underdamped mode of the PD-closed linear model of a one-link arm."""
    if arm.n_motors != 1:
        raise ConfigError(f"the rest-to-rest study moves one link, got an arm of {arm.n_motors} links")
    f, zeta = with_motor_pd(linearize(arm), arm, kp=np.array([kp]), kd=np.array([kd])).oscillatory_modes()
    return float(f[0]), float(zeta[0])


def simulate_move(
    arm: ArmModel,
    shaper: Shaper | None,
    *,
    amplitude: float = AMPLITUDE,
    move_time: float = MOVE_TIME,
    duration: float,
    kp: float = KP,
    kd: float = KD,
    output_dt: float = 1e-3,
) -> MoveResult:
    """Simulate one move (``shaper`` None: unshaped) and measure its residual vibration."""
    t = np.arange(round(duration / output_dt) + 1) * output_dt
    theta, dtheta, _, _ = peisekah(t, t_f=move_time, amplitude=amplitude)
    delay = 0.0 if shaper is None else shaper.duration
    if shaper is not None:
        theta, dtheta = shaper.apply(t, theta), shaper.apply(t, dtheta)
    pd = JointPD(JointReference(t, theta[:, None], dtheta[:, None]), arm.motor_v, kp=np.array([kp]), kd=np.array([kd]))
    data = arm.create_data()
    run = simulate(arm, pd, duration=t[-1], output_dt=output_dt, stepping=Adaptive(tol=TOL), data=data)
    if run.status != "ok":
        raise KeyboardInterrupt
    w = np.array([output_map(arm, ("deflections",), q, data=data)[1][0] for q in run.joint_states("the deflections")[0]])
    after = run.t >= move_time + delay - 1e-12
    name = "unshaped" if shaper is None else shaper.name
    return MoveResult(name, delay, float(np.abs(w[after]).max()), float(np.abs(w).max()), run.t, w)


def rest_to_rest_study(
    arm: ArmModel,
    *,
    shapers=SHAPERS,
    amplitude: float = AMPLITUDE,
    move_time: float = MOVE_TIME,
    kp: float = KP,
    kd: float = KD,
) -> tuple[tuple[float, float], list[MoveResult]]:
    """The design mode and the moves: unshaped first, then one per shaper name."""
    f, zeta = design_mode(arm, kp=kp, kd=kd)
    designed = [make_shaper(name, f, zeta) for name in shapers]
    duration = move_time + max([s.duration for s in designed], default=0.0) + SETTLE_PERIODS / f
    moves = [
        simulate_move(arm, s, amplitude=amplitude, move_time=move_time, duration=duration, kp=kp, kd=kd)
        for s in [None, *designed]
    ]
    return (f, zeta), moves
