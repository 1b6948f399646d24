"""Watching a run for a stall, and naming its likeliest cause (the driver's "watch", ``integrate.simulate``).

A stall is a run that crawls: adaptive steps far below what the arm needs, a step below
``stepping.MIN_STEP``, or seconds of wall time without progress.  ``StallWatch`` raises
``SimulationStalled`` saying what happened; ``stall_cause`` reads the state at the stall for
the likeliest cause and its fix, which ``simulate`` adds to the message.
"""

from __future__ import annotations

import time

import numpy as np

from flexarm_pin.errors import SimulationStalled
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.simulation.stepper import Controller
from flexarm_pin.simulation.stepping import DEFAULT_DT, MIN_STEP

STALL_STEPS = 2000  # accepted steps over which the mean step is watched
# a mean step below STALL_FRACTION of the largest step, and below STALL_MEAN_STEP, is a stall:
# absolute, so that a large dt does not make ordinary steps a stall, and relative, so that a
# small dt asked for is not one
STALL_FRACTION = 1e-3
STALL_MEAN_STEP = 1e-6  # s
STALL_WALL_S = 10.0  # s of wall time in which the run must advance by at least STALL_ADVANCE
STALL_ADVANCE = 1e-3  # s, or the largest step if smaller
# What the state at a stall shows (``stall_cause``): a rate or an acceleration beyond these is a runaway
RUNAWAY_RATE = 1.0e3  # rad/s: ten times the motor rates of the paper's fastest task, 100 times its pseudo-joints'
RUNAWAY_ACCELERATION = 1.0e7  # rad/s^2 of a motor (a hub): RUNAWAY_RATE within 0.1 ms
JUMP_WINDOW = 1.0e-6  # s: an input that changes within it by a tenth of its change over DEFAULT_DT jumps
SLOW_CALL_S = 1.0e-2  # s of wall per controller call beyond which a run that stops advancing is the controller's
STALL_FIX = "smooth the input, or lower its gains or its size"  # when the state shows no likelier cause
# Stick-slip (``StickSlipCount``): a motor's rate sign change is "repeated" when it is at least the
# STICK_CHANGES-th within STICK_WINDOW, or, on a motor without position feedback, when it is in a train
# of at least STICK_CHANGES, each within STICK_GAP of the one before (three stick-slip cycles or more at
# 20 Hz or faster; the family's inputs reverse 140 ms apart or more).  Measured on the family at the
# default (docs/integrator.md, "Stick-slip studies"): on 2 x 99 the large-deflection case has 6 changes
# in 50 ms and a train of 6, the stick-slip motions 9 to 22 and 14 to 187; on 2 x 20, where the cycle is
# slower, the open-loop motions 2e-4 to 2.3e-3 m off have at most 6 in 50 ms but trains of 11 and 12,
# the large case a train of 2.  Under position feedback the drift a flipped breakaway leaves is pulled
# back: the paper's pre-shaped closed loop has a train of 31 on 2 x 99 and is 1.4e-5 m off.
STICK_CHANGES = 7
STICK_WINDOW = 0.05  # s
STICK_GAP = 0.025  # s


class StallWatch:
    """Raises SimulationStalled when the accepted steps shrink far below ``dt`` or the run stops advancing.

    Its messages say what happened; ``simulate`` adds the likeliest cause (``stall_cause``).
    """

    def __init__(self, dt: float):
        self.dt = dt
        self.mean_limit = min(STALL_FRACTION * dt, STALL_MEAN_STEP)  # s
        self.advance = min(STALL_ADVANCE, dt)  # s
        self.steps = np.zeros(STALL_STEPS)  # the last accepted steps, s (a ring)
        self.count = 0
        self.wall, self.t = time.perf_counter(), 0.0  # start of the wall-time window
        self.slow = False  # the last stall was a window of wall time without progress

    def accepted(self, t1: float, h: float) -> None:
        """After an accepted step of ``h`` (s) to ``t1`` (s)."""
        self.steps[self.count % STALL_STEPS] = h
        self.count += 1
        if self.count >= STALL_STEPS and self.count % 100 == 0:
            mean = float(np.mean(self.steps))
            if mean < self.mean_limit:
                what = f"the last {STALL_STEPS} steps averaged {mean:.2g} s, far below the largest step {self.dt:g} s"
                raise SimulationStalled(t1, what)
        self.check(t1)

    def rejected(self, t: float, h: float) -> None:
        """After a rejected step at ``t`` (s) whose next try is ``h`` (s)."""
        if h < MIN_STEP:
            raise SimulationStalled(t, f"the step fell below {MIN_STEP:g} s (the largest step is {self.dt:g} s)")
        self.check(t)

    def check(self, t: float) -> None:
        now = time.perf_counter()
        if now - self.wall > STALL_WALL_S:
            if t - self.t < self.advance:
                self.slow = True
                raise SimulationStalled(t, f"{t - self.t:.2g} s simulated in the last {now - self.wall:.1f} s of wall time")
            self.wall, self.t = now, t


def _explicit_feedback(arm: ArmModel, u_at, t: float, q: np.ndarray, v: np.ndarray, u: np.ndarray, names) -> str:
    """The strongest feedback of ``u_at(t, q, v)`` (forward differences at the state) that the step treats
    explicitly, with its fix, in words; "" if none.

    Each motor's own negative slopes are implicit (declared, or estimated by
    ``control.FiniteDifferenceGains``); a slope on a pseudo-joint, on another motor, or a
    positive own slope is explicit.  Slopes are ranked by the torque they give over one default
    step (an angle's slope times DEFAULT_DT^2, a rate's times DEFAULT_DT): how hard each kicks it.
    """
    worst, what = 0.0, ""
    for x, weight, unit in ((q, DEFAULT_DT**2, "N m/rad"), (v, DEFAULT_DT, "N m s/rad")):
        for col in range(arm.nv):
            x0 = x[col]
            step = 1e-6 * (1.0 + abs(x0))
            x[col] = x0 + step
            slope = (u_at(t, q, v) - u) / step  # (N,), du/dx_col
            x[col] = x0
            for row in range(arm.n_motors):
                own = col == arm.motor_v[row]
                explicit = slope[row] if not own else max(slope[row], 0.0)
                score = abs(explicit) * weight
                if score > worst and abs(explicit) > 1e-8 * (1.0 + abs(u[row])) / step:  # above rounding
                    worst = score
                    rate, sym = ("rate", "v") if x is v else ("angle", "q")
                    if own:
                        what = (
                            f"positive feedback on motor {row + 1} (du_{row + 1}/d{sym} = {explicit:+.3g} {unit}), which the "
                            "integrator cannot treat implicitly: lower its gains or flip its sign"
                        )
                    elif col in arm.motor_v:
                        what = (
                            f"motor {row + 1} feeds back the {rate} of {names[col]} "
                            f"(du_{row + 1}/d{sym} = {explicit:+.3g} {unit}): "
                            "feedback coupled between motors is explicit; feed each motor back on its own angle and rate"
                        )
                    else:
                        what = (
                            f"motor {row + 1} feeds back the {rate} of the pseudo-joint {names[col]} (du_{row + 1}/d{sym} = "
                            f"{explicit:+.3g} {unit}), which the integrator treats explicitly: feed back on motor angles and "
                            "rates only (declare them through feedback_gains(), see control.JointPD), or lower its gains"
                        )
    return what


def stall_cause(arm: ArmModel, controller: Controller, t: float, y: np.ndarray, a: np.ndarray, *, slow: bool = False) -> str:
    """The likeliest cause of a stall at time ``t`` (s), state ``y`` (2 nv + N,) and joint accelerations
    ``a`` (nv,), with its fix, in words; from what the state shows, first that holds:

    * ``slow``, and one controller call takes over ``SLOW_CALL_S``: the controller's cost;
    * the input depends on a pseudo-joint, on another motor, or grows with a motor's own angle or
      rate (finite differences at the state): feedback the integrator treats explicitly, whose
      instability makes the state run away;
    * a joint rate over ``RUNAWAY_RATE`` or a motor's acceleration over ``RUNAWAY_ACCELERATION``: a
      runaway (a torque far too large);
    * the input changes within ``JUMP_WINDOW`` by a tenth of its change over ``DEFAULT_DT``, or
      starts away from zero at t = 0: a jump;
    * else ``STALL_FIX``.
    """
    nv = arm.nv
    q, v = np.array(y[:nv]), np.array(y[nv : 2 * nv])
    names = list(arm.model.names)[1:]  # one revolute joint per velocity coordinate, in order

    def u_at(tk: float, qk: np.ndarray, vk: np.ndarray) -> np.ndarray:
        return np.asarray(controller(tk, qk, vk), dtype=float)

    wall = time.perf_counter()
    u = u_at(t, q, v)
    call = time.perf_counter() - wall
    if slow and call > SLOW_CALL_S:
        return (
            f"the controller takes {call:.3g} s of wall a call: make it faster, or declare its feedback "
            "(feedback_gains()) so that no finite differences multiply its calls"
        )
    what = _explicit_feedback(arm, u_at, t, q, v, u, names)
    if what:
        return what
    j = int(np.argmax(np.abs(v)))
    k = arm.motor_v[int(np.argmax(np.abs(a[arm.motor_v])))]  # a hub's, not a light rod's transient
    if abs(v[j]) > RUNAWAY_RATE or abs(a[k]) > RUNAWAY_ACCELERATION:
        shows = f"{names[j]} at {v[j]:.3g} rad/s" if abs(v[j]) > RUNAWAY_RATE else f"{names[k]} at {a[k]:.3g} rad/s^2"
        return (
            f"the arm runs away ({shows}): a torque far too large or feedback of the wrong sign; "
            "check the input's size and its feedback's sign, or lower its gains"
        )
    jump = np.abs(u_at(t + JUMP_WINDOW, q, v) - u)
    wide = np.abs(u_at(t + DEFAULT_DT, q, v) - u)
    i = int(np.argmax(jump))
    if jump[i] > 1e-9 * (1.0 + abs(u[i])) and jump[i] > 0.1 * wide[i]:
        return (
            f"the input of motor {i + 1} jumps by {jump[i]:.3g} N m within {JUMP_WINDOW:g} s of t = {t:.6g} s: "
            "smooth it (a ramp of a few ms)"
        )
    i = int(np.argmax(np.abs(u)))
    if t < JUMP_WINDOW and abs(u[i]) > 0.0:  # from rest, a torque on at once is a jump too
        return (
            f"the input of motor {i + 1} starts at {u[i]:.3g} N m at t = 0, a jump from rest that sets off "
            "microsecond transients at the light rods: ramp it up over a few ms, or loosen tol"
        )
    return f"the state shows no explicit feedback, jump or runaway: {STALL_FIX}"


class StickSlipCount:
    """Counts each motor's repeated rate sign changes (stick-slip breakaways) at the accepted steps' ends.

    A sign change is counted when it and at least ``STICK_CHANGES - 1`` earlier ones of the same motor
    fall within ``STICK_WINDOW``, or, where the motor has no position feedback (kp = 0), when its train
    (changes each within ``STICK_GAP`` of the one before) reaches ``STICK_CHANGES``; the earlier ones of
    the burst or train are counted with it, once.  A rate of exactly zero keeps the last sign.
    ``rates`` are the motors' rates' indices in the state y (nv + motor_v), ``motors`` their motor
    numbers (0-based; prescribed motors left out: their rate is the motion's).  Without ``friction``
    nothing sticks: the sign changes are kept (``changed``), none is counted.
    """

    def __init__(self, rates: np.ndarray, motors: list[int], *, friction: bool = True):
        self.rates = [int(i) for i in rates]
        self.motors = list(motors)
        self.friction = friction
        self.sign = [0.0] * len(self.rates)  # last non-zero sign of each rate
        self.changes: list[list[float]] = [[] for _ in self.rates]  # times of each motor's sign changes, s
        self.train = [0] * len(self.rates)  # changes in each motor's current train (each within STICK_GAP)
        self.counted = [0] * len(self.rates)  # how many of them are counted as repeated
        self.count = [0] * len(self.rates)
        self.span: list[list[float] | None] = [None] * len(self.rates)  # first and last repeated change, s

    def accepted(self, t1: float, y: np.ndarray, kp: np.ndarray) -> None:
        """After an accepted step to ``t1`` (s), state ``y``, the motors' position gains ``kp`` (N,), N m/rad."""
        for j, i in enumerate(self.rates):
            w = y[i]
            if w == 0.0:
                continue
            s = 1.0 if w > 0.0 else -1.0
            if s != self.sign[j] and self.sign[j] != 0.0:
                self._changed(j, t1, held=bool(kp[self.motors[j]] > 0.0))
            self.sign[j] = s

    @property
    def changed(self) -> bool:
        """Some motor's rate changed sign (repeatedly or not)."""
        return any(self.changes)

    def _changed(self, j: int, t: float, *, held: bool) -> None:
        times = self.changes[j]
        self.train[j] = self.train[j] + 1 if times and t - times[-1] <= STICK_GAP else 1
        times.append(t)
        n = len(times)
        if not self.friction:
            return
        burst = n >= STICK_CHANGES and times[n - STICK_CHANGES] >= t - STICK_WINDOW
        train = not held and self.train[j] >= STICK_CHANGES
        if burst or train:
            start = min(n - STICK_CHANGES if burst else n, n - self.train[j] if train else n)
            first = max(start, self.counted[j])
            self.count[j] += n - first
            self.counted[j] = n
            span = self.span[j]
            self.span[j] = [times[first], t] if span is None else [span[0], t]

    def meta(self) -> dict:
        """``{"stick_slip": ...}`` for the run's meta if any motor counted repeated sign changes, else {}:
        the rule, and per motor (``motor``, 1-based) its ``count`` and ``span_s`` (first and last, s; None if none)."""
        if not any(self.count):
            return {}
        rows = zip(self.motors, self.count, self.span, strict=True)
        motors = [{"motor": j + 1, "count": c, "span_s": span} for j, c, span in rows]
        rule = {"changes": STICK_CHANGES, "window_s": STICK_WINDOW, "open_loop_gap_s": STICK_GAP}
        return {"stick_slip": {**rule, "motors": motors}}
