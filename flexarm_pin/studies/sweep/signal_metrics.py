"""Metrics of a study over any run signal: a metric string -> ``SignalMetric`` -> its value on a ``RunResult``.

    "peak(sensor_root_strain)"                       max |S|
    "rms(root_moment_1)"                             sqrt(mean(S^2)) over the samples
    "final(deflection_2)"                            the last sample
    "residual_peak_to_peak(tip_y, after=1.2)"        max S - min S over t >= after (s)
    "settling_time(tip_x, band=0.002)"               the first sample time after which |S - final(S)| <= band

Signals (one column of the run's arrays): ``drive_torque_<i>``, ``root_moment_<i>``,
``deflection_<i>``, ``drive_deflection_<i>`` (a compliant drive's twist; link or motor i,
1-based), ``tip_acceleration_x`` / ``_y``,
``tip_x`` / ``tip_y`` (the last link's end), ``sensor_<name>`` or ``sensor_<name>_<axis>``
(the arm's instruments, ``RunResult.sensors``).  A string is parsed by ``ast`` (never
evaluated); the function, the signal's kind and the arguments are checked by ``parse_metric``,
what needs the run (a link index, a sensor's name) by ``SignalMetric.value``.
"""

from __future__ import annotations

import ast
import math
import re
from dataclasses import dataclass

import numpy as np

from flexarm_pin.errors import ConfigError

ARGUMENTS = {  # function -> its keyword arguments (all numbers), required
    "peak": (),
    "rms": (),
    "final": (),
    "residual_peak_to_peak": ("after",),
    "settling_time": ("band",),
}
_INDEXED = ("drive_torque", "root_moment", "deflection", "drive_deflection")  # (K, N) arrays: name_<i>
_SIGNAL = re.compile(
    r"^(?:(?:drive_torque|root_moment|deflection|drive_deflection)_\d+|tip_acceleration_[xy]|tip_[xy]|sensor_\w+)$"
)


class MetricError(ConfigError):
    """A metric string that is malformed or names what the run does not have."""


@dataclass(frozen=True)
class SignalMetric:
    """One parsed metric: ``function(signal, **arguments)``; ``text`` is its string (the table's column)."""

    text: str
    function: str
    signal: str
    arguments: tuple[tuple[str, float], ...] = ()

    def samples(self, run) -> np.ndarray:
        """The signal's samples (K,) in ``run`` (a ``RunResult``), or a MetricError naming the metric."""
        name = self.signal
        if name in ("tip_x", "tip_y"):
            return np.asarray(run.ends[:, -1, "xy".index(name[-1])], dtype=float)
        if name.startswith("tip_acceleration_"):
            return self._column(run.tip_acceleration, "xy".index(name[-1]), "tip_acceleration")
        for stem in _INDEXED:
            if name.startswith(stem + "_"):
                x = getattr(run, stem)
                if x is None:
                    raise MetricError(f"metric {self.text!r}: the run has no {stem} (an arm without compliant drives)")
                i = int(name[len(stem) + 1 :])
                n = 0 if x is None else x.shape[1]
                if not 1 <= i <= n:
                    raise MetricError(f"metric {self.text!r}: the run has {stem}_1 to {stem}_{n}")
                return self._column(x, i - 1, name)
        sensor = name.removeprefix("sensor_")
        if sensor in run.sensors:
            x = run.sensors[sensor]
            if x.ndim == 1:
                return self._column(x, None, name)
            raise MetricError(f"metric {self.text!r}: {name} has axes; name one, e.g. {name}_{self._axes(run, name)[0]}")
        base, _, axis = sensor.rpartition("_")
        if base in run.sensors and run.sensors[base].ndim == 2:
            axes = self._axes(run, f"sensor_{base}")
            if axis in axes:
                return self._column(run.sensors[base], axes.index(axis), name)
            raise MetricError(f"metric {self.text!r}: sensor_{base} has axes {', '.join(axes)}")
        known = ", ".join(f"sensor_{s}" for s in run.sensors) or "none"
        raise MetricError(f"metric {self.text!r}: the run has no sensor {sensor!r} (sensors: {known})")

    def value(self, run) -> float:
        """The metric of ``run`` (a ``RunResult``), in the signal's unit (s for settling_time)."""
        s = self.samples(run)
        t = np.asarray(run.t, dtype=float)
        a = dict(self.arguments)
        if self.function == "peak":
            return float(np.max(np.abs(s)))
        if self.function == "rms":
            return float(np.sqrt(np.mean(s**2)))
        if self.function == "final":
            return float(s[-1])
        if self.function == "residual_peak_to_peak":
            tail = s[t >= a["after"]]
            if tail.size == 0:
                raise MetricError(f"metric {self.text!r}: no sample at t >= {a['after']:g} s (the run ends at {t[-1]:g} s)")
            return float(np.max(tail) - np.min(tail))
        outside = np.flatnonzero(np.abs(s - s[-1]) > a["band"])  # settling_time
        return float(t[0] if outside.size == 0 else t[outside[-1] + 1])

    def _column(self, x: np.ndarray | None, j: int | None, name: str) -> np.ndarray:
        if x is None:
            raise MetricError(f"metric {self.text!r}: the run has no {name}")
        col = np.asarray(x if j is None else x[:, j], dtype=float)
        if not np.all(np.isfinite(col)):
            raise MetricError(f"metric {self.text!r}: {name} is not finite (a rigid link has no root moment)")
        return col

    @staticmethod
    def _axes(run, name: str) -> list[str]:
        n_axes = run.sensors[name.removeprefix("sensor_")].shape[1]
        return list(run.meta.get("sensor_axes", {}).get(name, ["x", "y", "z"][:n_axes]))


def parse_metric(text: str) -> SignalMetric:
    """A metric string -> SignalMetric, or a one-line MetricError naming it."""
    if not isinstance(text, str):
        raise MetricError(f"study.metrics: each metric is a string, got {text!r}")
    try:
        node = ast.parse(text.strip(), mode="eval").body
    except SyntaxError:
        raise MetricError(f"metric {text!r}: malformed (expected e.g. peak(root_moment_1))") from None
    if not isinstance(node, ast.Call) or not isinstance(node.func, ast.Name):
        raise MetricError(f"metric {text!r}: malformed (expected e.g. peak(root_moment_1))")
    function = node.func.id
    if function not in ARGUMENTS:
        raise MetricError(f"metric {text!r}: unknown function {function!r} (known: {', '.join(ARGUMENTS)})")
    if len(node.args) != 1 or not isinstance(node.args[0], ast.Name):
        raise MetricError(f"metric {text!r}: give one signal name, e.g. {function}(root_moment_1)")
    signal = node.args[0].id
    if not _SIGNAL.match(signal):
        raise MetricError(
            f"metric {text!r}: unknown signal {signal!r} (known: drive_torque_<i>, root_moment_<i>, deflection_<i>, "
            "drive_deflection_<i>, tip_acceleration_x, tip_acceleration_y, tip_x, tip_y, sensor_<name>, sensor_<name>_<axis>)"
        )
    arguments = {}
    for kw in node.keywords:
        if kw.arg not in ARGUMENTS[function]:
            allowed = ", ".join(ARGUMENTS[function]) or "none"
            raise MetricError(f"metric {text!r}: unknown argument {kw.arg!r} of {function} (allowed: {allowed})")
        value = kw.value
        negative = isinstance(value, ast.UnaryOp) and isinstance(value.op, ast.USub)
        number = value.operand if negative and isinstance(value, ast.UnaryOp) else value
        if not isinstance(number, ast.Constant) or isinstance(number.value, bool) or not isinstance(number.value, (int, float)):
            raise MetricError(f"metric {text!r}: {kw.arg} must be a number")
        x = -float(number.value) if negative else float(number.value)
        if not math.isfinite(x) or (kw.arg == "band" and x <= 0):
            raise MetricError(f"metric {text!r}: {kw.arg} must be a {'positive' if kw.arg == 'band' else 'finite'} number")
        arguments[kw.arg] = x
    missing = [a for a in ARGUMENTS[function] if a not in arguments]
    if missing:
        raise MetricError(f"metric {text!r}: {function} needs {missing[0]}=...")
    return SignalMetric(text, function, signal, tuple(arguments.items()))


def parse_metrics(texts) -> tuple[SignalMetric, ...]:
    """``study.metrics`` (a list of strings) -> parsed metrics; a MetricError names the first bad one."""
    if not isinstance(texts, list):
        raise MetricError("study.metrics must be a list of strings, e.g. ['peak(root_moment_1)']")
    metrics = tuple(parse_metric(t) for t in texts)
    seen = [m.text for m in metrics]
    for m in metrics:
        if seen.count(m.text) > 1:
            raise MetricError(f"metric {m.text!r}: given twice")
    return metrics


def metric_values(texts: tuple[str, ...], run) -> dict[str, float]:
    """Each metric string -> its value on ``run`` (a ``RunResult``)."""
    return {m.text: m.value(run) for m in (parse_metric(t) for t in texts)}
