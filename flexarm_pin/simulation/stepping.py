"""How the integrator steps: fixed steps or steps adapted to a tip tolerance (integrator options).

parameters -> URDF -> Pinocchio model -> torques -> integrator (``simulate(stepping=...)``) -> results

``Fixed`` and ``Adaptive`` are the one way to choose the stepping of
``integrate.simulate``; ``config.stepping_from_options`` maps the TOML keys of
``[simulation]`` (``tol``, ``dt``, ``order``; ``tol = 0`` meaning fixed steps) onto
them.  docs/integrator.md gives the measurements behind the defaults.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass

from flexarm_pin.errors import ConfigError
from flexarm_pin.model.params import check_real

DEFAULT_TOL = 5.0e-6  # m, local tip error per step; see docs/integrator.md
DEFAULT_DT = 1.0e-3  # s, largest adaptive step (friction transitions need it; see docs/integrator.md)
ORDERS = (1, 2, 3)  # BDF orders of the stepper
# a time within this many sampling intervals of a sample counts as on it: a duration that is a
# multiple of output_dt within rounding, a fixed step that divides output_dt within rounding, a
# fixed step ending within rounding of a sample (float64 rounds a time to 2.2e-16 of itself)
GRID_ROUNDING = 1e-9
# s, the smallest step: a step the error control must make shorter stalls the run, and a step
# asked for (dt) may not be shorter.  Absolute, not a fraction of dt (1e-6 of a dt of 1e300 s was
# 1e294 s).  Five decades below the arm's own time scales (the paper's arm takes accepted steps
# of 1e-5 to 1e-3 s at the default tolerance), yet below what the tightest reference the
# benchmarks compute needs (tol 3e-11 m passes the PD motion's start with steps of 1e-10 to
# 1e-9 s; 1e-9 s stalled it); and 45 times the time resolution of float64 at the longest run
# MAX_SAMPLES allows (eps * t = 2.2e-16 * 1e4 s = 2.2e-12 s): below that, time stops advancing.
MIN_STEP = 1.0e-10
# output samples of one run: its grid alone is 80 MB, its q, v and accelerations (K, nv) already
# 2.4 GB on the smallest flexible arm (nv = 10), and ten thousand seconds at the default 1 ms
MAX_SAMPLES = 10_000_000
# bytes of a run's samples (q, v, a, friction and motor torques, ``integrate.sample_bytes``): the
# result's link ends, signals and the saved file's buffer take about as much again, within a
# 16 GB machine; the paper's 2 x 99 arm holds 4.8 kB a sample, 900 s at 1 ms
MAX_SAMPLE_BYTES = 4 * 2**30


def check_order(owner: str, order, *, optional: bool) -> None:
    """A ConfigError naming ``owner.order`` unless ``order`` is a BDF order of ``ORDERS`` (or None, if ``optional``)."""
    if optional and order is None:
        return
    if isinstance(order, bool) or not isinstance(order, numbers.Integral) or order not in ORDERS:
        raise ConfigError(f"{owner}.order must be 1, 2 or 3, got {order!r}")


def check_step(name: str, dt: float) -> None:
    """A ConfigError naming ``name`` if the step ``dt`` (s) is below ``MIN_STEP``."""
    if dt < MIN_STEP:
        raise ConfigError(f"{name} = {dt:g} s is below the smallest step the integrator takes, {MIN_STEP:g} s")


@dataclass(frozen=True)
class Fixed:
    """Fixed steps of ``dt`` (shrunk so that a whole number of them fills each output interval).

    ``order`` is the BDF order; the default 2 is L-stable.
    """

    dt: float = DEFAULT_DT  # s
    order: int = 2

    def __post_init__(self) -> None:
        check_real("Fixed", "dt", self.dt, positive=True)
        check_step("Fixed.dt", self.dt)
        check_order("Fixed", self.order, optional=False)


@dataclass(frozen=True)
class Adaptive:
    """Steps adapted to a local tip error ``tol`` (m), at most ``max_dt`` (s) long.

    ``order`` None picks ``integrate.default_order`` (3 when every spring has a damper, else 2).
    """

    tol: float = DEFAULT_TOL  # m
    max_dt: float = DEFAULT_DT  # s
    order: int | None = None

    def __post_init__(self) -> None:
        check_real("Adaptive", "tol", self.tol, positive=True)
        check_real("Adaptive", "max_dt", self.max_dt, positive=True)
        check_step("Adaptive.max_dt", self.max_dt)
        check_order("Adaptive", self.order, optional=True)


Stepping = Fixed | Adaptive


def check_stepping(stepping) -> Stepping:
    """``stepping``, ``Adaptive()`` if None, or a ValueError unless it is a ``Fixed`` or an ``Adaptive``."""
    if stepping is None:
        return Adaptive()
    if not isinstance(stepping, (Fixed, Adaptive)):
        raise ConfigError(f"stepping must be stepping.Fixed or stepping.Adaptive, got {stepping!r}")
    return stepping


def check_times(
    duration,
    output_dt,
    stepping: Stepping,
    *,
    keys: Mapping[str, str] | None = None,
    output_at_least_dt: bool = False,
    reach: float | None = None,
    sample_bytes: int | None = None,
) -> None:
    """Raise a ValueError, one line naming both keys involved, unless the settings of a run fit together.

    ``duration`` and ``output_dt`` (s) finite and positive; the step (``Fixed.dt`` or
    ``Adaptive.max_dt``) at least ``MIN_STEP`` and at most the duration (or ``DEFAULT_DT``,
    which bounds the steps of a shorter run harmlessly); ``output_dt`` at most the duration
    and, with ``output_at_least_dt`` and fixed steps, at least the step; at most
    ``MAX_SAMPLES`` samples, and with ``sample_bytes`` (bytes a sample takes) at most
    ``MAX_SAMPLE_BYTES`` of them; with ``reach`` (m, the arm's), an adaptive ``tol`` at most
    the reach.  ``keys`` names ``duration``, ``output_dt``, ``dt`` and ``tol`` in the
    messages (a scenario's ``simulation.dt``); by default the Python names.
    """
    fixed = isinstance(stepping, Fixed)
    names = {"duration": "duration", "output_dt": "output_dt", "dt": "Fixed.dt" if fixed else "Adaptive.max_dt"}
    names.update({"tol": "Adaptive.tol"}, **(keys or {}))
    for key, x in (("duration", duration), ("output_dt", output_dt)):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) or x <= 0:
            raise ConfigError(f"{names[key]} must be a positive finite number of seconds, got {x!r}")
    dt = stepping.dt if isinstance(stepping, Fixed) else stepping.max_dt
    duration_s = f"{names['duration']} = {duration:g} s"
    check_step(names["dt"], dt)
    if dt > max(duration, DEFAULT_DT):
        raise ConfigError(f"{names['dt']} = {dt:g} s exceeds {duration_s}")
    if output_dt > duration:
        raise ConfigError(
            f"{names['output_dt']} = {output_dt:g} s exceeds {duration_s}: the run would hold its first sample only"
        )
    if fixed and output_at_least_dt and output_dt < dt * (1 - GRID_ROUNDING):
        raise ConfigError(
            f"{names['output_dt']} = {output_dt:g} s is below {names['dt']} = {dt:g} s: fixed steps "
            f"({names['tol']} = 0) would shrink to the sampling; lower {names['dt']} or raise {names['output_dt']}"
        )
    ratio = duration / output_dt  # a float: inf for 1e300 / 1e-300, which math.floor cannot take
    grid = f"{duration_s} at {names['output_dt']} = {output_dt:g} s gives {ratio + 1:.3g} samples"
    fix = f"raise {names['output_dt']} or shorten the run"
    if ratio >= MAX_SAMPLES:
        raise ConfigError(f"{grid}, more than the {MAX_SAMPLES:.0e} a run holds: {fix}")
    samples = math.floor(ratio + GRID_ROUNDING) + 1
    if sample_bytes is not None and samples * sample_bytes > MAX_SAMPLE_BYTES:
        size = f"{samples * sample_bytes / 2**30:.3g} GiB, more than the {MAX_SAMPLE_BYTES / 2**30:g} GiB"
        raise ConfigError(f"{grid} of {sample_bytes} bytes, {size} a run's samples may take: {fix}")
    if isinstance(stepping, Adaptive) and reach is not None and stepping.tol > reach:
        raise ConfigError(
            f"{names['tol']} = {stepping.tol:g} m exceeds the arm's reach {reach:g} m: a local tip error per step "
            "larger than the arm itself bounds nothing"
        )
