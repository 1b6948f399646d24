"""The measurement map of one signal: what a rig's sensor makes of the model's signal.

results -> ``sensors`` (model signals) -> (this module) y_measured(t) = gain * F(y)(t - delay) + bias -> residuals

F is a continuous low-pass filter, as rigs log filtered strain: none (order 0), first order
wc / (s + wc) or second order wc^2 / (s^2 + 2 zeta wc s + wc^2), wc = 2 pi cutoff_hz.  It is
discretized exactly for piecewise-linear input (a first-order hold: scipy
``cont2discrete(..., method="foh")``, cached per filter and grid) and run as a difference
equation (``lfilter``, one C loop: about 0.1 ms for 1e4 samples) on the deviation from the
first sample, so that it starts at rest there.  ``lsim`` would redo the discretization and
a matrix recursion at every call.

``delay`` (s) shifts the reading in time: the electronics' latency, or a logger's clock offset
between the inputs and a gauge.  The filtered signal is read at t - delay through a cubic
spline of its samples (a cost smooth in the delay, for the fit's finite differences), held at
its first value before the first sample (the arm rests there) and at its last after the last.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from scipy import signal
from scipy.interpolate import CubicSpline

from flexarm_pin.config.arm_file import SENSOR_MODEL_KIND
from flexarm_pin.errors import ConfigError


@dataclass(frozen=True)
class SensorModel:
    """y_measured(t) = gain * F(y)(t - delay) + bias (module docstring); ``dataclasses.replace`` changes a value.

    Attributes
    ----------
    gain : float
        Sensor gain (measured unit per model unit), finite and non-zero.
    bias : float
        Offset, in the signal's unit, finite.
    filter_order : int
        0 (no filter), 1 or 2 (low-pass).
    cutoff_hz : float or None
        Hz, the filter's corner (order 1) or natural frequency (order 2); required with a filter.
    damping_ratio : float
        zeta of the second-order filter, positive (1/sqrt(2): Butterworth).
    delay : float
        s, how much later the reading shows the signal (negative: earlier), finite.
    """

    gain: float = 1.0
    bias: float = 0.0
    filter_order: int = 0
    cutoff_hz: float | None = None
    damping_ratio: float = 1.0 / math.sqrt(2.0)
    delay: float = 0.0  # s

    def __post_init__(self) -> None:
        for name in ("gain", "bias", "damping_ratio", "delay"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                raise ConfigError(f"sensor model {name} must be a finite number, got {value!r}")
        if self.gain == 0.0:
            raise ConfigError("sensor model gain must be non-zero")
        if self.damping_ratio <= 0.0:
            raise ConfigError(f"sensor model damping_ratio must be positive, got {self.damping_ratio!r}")
        if isinstance(self.filter_order, bool) or self.filter_order not in (0, 1, 2):
            raise ConfigError(f"sensor model filter_order must be 0, 1 or 2, got {self.filter_order!r}")
        c = self.cutoff_hz
        if self.filter_order == 0:
            if c is not None:
                raise ConfigError("sensor model cutoff_hz needs a filter (filter_order 1 or 2)")
        elif isinstance(c, bool) or not isinstance(c, int | float) or not math.isfinite(c) or c <= 0.0:
            raise ConfigError(
                f"sensor model cutoff_hz must be a positive number with filter_order {self.filter_order}, got {c!r}"
            )

    def apply(self, t: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The measured signal gain * F(y) + bias, (K,), of the model signal y (K,) on the uniform grid t (K,), s.

        y must be finite (NaN-free: leave out samples after filtering, not before); the filter
        starts at rest at y[0] (its output equals y[0] at t[0]).
        """
        y = np.asarray(y, dtype=float)
        if self.filter_order == 0 and self.delay == 0.0:
            return self.gain * y + self.bias
        t = np.asarray(t, dtype=float)
        if t.ndim != 1 or t.shape != y.shape or t.size < 2:
            raise ConfigError(f"sensor model needs t and y of one shape (K,), K >= 2, got {t.shape} and {y.shape}")
        dt = (t[-1] - t[0]) / (t.size - 1)
        if not dt > 0.0 or np.max(np.abs(np.diff(t) - dt)) > 1e-6 * dt:
            raise ConfigError("sensor model needs a uniform, increasing time grid")
        if self.filter_order > 0:
            assert self.cutoff_hz is not None  # __post_init__
            b, a = _discrete_filter(self.filter_order, float(self.cutoff_hz), float(self.damping_ratio), float(dt))
            # the deviation from y[0] through the filter at rest: a steady start, exactly
            y = signal.lfilter(b, a, y - y[0]) + y[0]
        if self.delay != 0.0:
            y = CubicSpline(t, y)(np.clip(t - self.delay, t[0], t[-1]))
        return self.gain * y + self.bias


@lru_cache(maxsize=256)
def _discrete_filter(order: int, cutoff_hz: float, zeta: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(b, a) of the low-pass discretized by first-order hold, its DC gain one to rounding."""
    wc = 2.0 * math.pi * cutoff_hz
    if order == 1:
        A, B = np.array([[-wc]]), np.array([[wc]])
        C, D = np.array([[1.0]]), np.array([[0.0]])
    else:
        A = np.array([[0.0, 1.0], [-(wc**2), -2.0 * zeta * wc]])
        B, C, D = np.array([[0.0], [wc**2]]), np.array([[1.0, 0.0]]), np.array([[0.0]])
    Ad, Bd, Cd, Dd, _ = signal.cont2discrete((A, B, C, D), dt, method="foh")
    b, a = signal.ss2tf(Ad, Bd, Cd, Dd)
    b, a = np.ravel(b), np.ravel(a)
    # sum(a) = (1 - p)^2 for poles p near 1 cancels: scale b so that sum(b) / sum(a) is 1 as computed
    return b * (np.sum(a) / np.sum(b)), a


SENSOR_MODEL_KEYS = ("gain", "bias", "filter_order", "cutoff_hz", "damping_ratio", "delay")


def sensor_models_toml(sensors: Mapping[str, SensorModel], units: Mapping[str, str]) -> str:
    """``[sensors.<signal>]`` tables (``kind = "sensor_model"``) of an identified arm file: every value written out.

    ``units``: signal -> the unit the sensor reads in.  The arm loader skips these tables
    (``config.arm_file.instrument_tables``); ``sensor_models_from_dict`` reads them back.
    """
    lines = []
    for name, m in sensors.items():
        lines += ["", f"[sensors.{name}]", f'kind = "{SENSOR_MODEL_KIND}"']
        for key in SENSOR_MODEL_KEYS:
            value = getattr(m, key)
            if value is not None:
                lines.append(f"{key} = {value!r}")
        if units.get(name):
            lines.append(f"unit = {json.dumps(units[name])}")
    return "\n".join(lines) + "\n"


def sensor_models_from_dict(sensors: Any, where: str) -> dict[str, dict[str, Any]]:
    """The ``kind = "sensor_model"`` tables of an arm file's ``[sensors]``: signal -> its keys (without kind)."""
    if not isinstance(sensors, dict):
        return {}
    return {
        name: {k: v for k, v in t.items() if k != "kind"}
        for name, t in sensors.items()
        if isinstance(t, dict) and t.get("kind") == SENSOR_MODEL_KIND
    }


def sensor_model_of(table: Mapping[str, Any], where: str) -> SensorModel:
    """A SensorModel from a ``sensor_model`` table (fixed values only); ConfigError naming a bad key."""
    unknown = sorted(set(table) - set(SENSOR_MODEL_KEYS) - {"unit"})
    if unknown:
        raise ConfigError(f"unknown key {where}.{unknown[0]} (a sensor model has {', '.join(SENSOR_MODEL_KEYS)}, unit)")
    try:
        return SensorModel(**{k: v for k, v in table.items() if k in SENSOR_MODEL_KEYS})
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{where}: {e}") from e
