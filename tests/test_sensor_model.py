"""The sensor model's low-pass filters against the closed-form step and ramp responses of the
first- and second-order systems (hand-derived below), their DC gain and their steady start."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from flexarm_pin.identify.sensor_model import SensorModel

DT = 1e-3
T = np.arange(2001) * DT  # 0 .. 2 s
FC = 2.0  # Hz
WC = 2.0 * math.pi * FC


def first_order_ramp(t):
    """Response of wc/(s + wc) at rest to u = t: t - (1 - exp(-wc t)) / wc (partial fractions of wc / (s^2 (s + wc)))."""
    return t - (1.0 - np.exp(-WC * t)) / WC


def first_order_step(t):
    return 1.0 - np.exp(-WC * t)


def second_order_step(t, zeta):
    """Underdamped step response 1 - exp(-zeta wc t) (cos wd t + zeta / sqrt(1 - zeta^2) sin wd t), wd = wc sqrt(1 - zeta^2)."""
    wd = WC * math.sqrt(1.0 - zeta**2)
    return 1.0 - np.exp(-zeta * WC * t) * (np.cos(wd * t) + zeta / math.sqrt(1.0 - zeta**2) * np.sin(wd * t))


def second_order_ramp(t, zeta):
    """The step response's integral (zero with zero slope at t = 0):
    t - 2 zeta / wc + exp(-zeta wc t) / wd ((2 zeta^2 - 1) sin wd t + 2 zeta sqrt(1 - zeta^2) cos wd t)."""
    wd = WC * math.sqrt(1.0 - zeta**2)
    s = math.sqrt(1.0 - zeta**2)
    return t - 2 * zeta / WC + np.exp(-zeta * WC * t) / wd * ((2 * zeta**2 - 1) * np.sin(wd * t) + 2 * zeta * s * np.cos(wd * t))


def hold_step(ramp, t):
    """Response to the sampled unit step as the filter sees it (0 at t = 0, 1 from t = DT, linear between):
    (R(t) - R(t - DT)) / DT, R the ramp response (zero before 0)."""
    return (ramp(t) - np.where(t >= DT, ramp(np.maximum(t - DT, 0.0)), 0.0)) / DT


ZETA = 0.3
CASES = {
    "first order": (SensorModel(filter_order=1, cutoff_hz=FC), first_order_ramp, first_order_step),
    "second order": (
        SensorModel(filter_order=2, cutoff_hz=FC, damping_ratio=ZETA),
        lambda t: second_order_ramp(t, ZETA),
        lambda t: second_order_step(t, ZETA),
    ),
}


@pytest.mark.parametrize("case", CASES)
def test_ramp_response_is_exact_for_a_piecewise_linear_input(case):
    model, ramp, _ = CASES[case]
    np.testing.assert_allclose(model.apply(T, T), ramp(T), rtol=0, atol=1e-10)


@pytest.mark.parametrize("case", CASES)
def test_step_response_matches_the_closed_form(case):
    model, ramp, step = CASES[case]
    u = np.where(T > 0, 1.0, 0.0)
    y = model.apply(T, u)
    np.testing.assert_allclose(y, hold_step(ramp, T), rtol=0, atol=1e-9)
    # the sampled step is the ideal one delayed by DT / 2, up to O(DT^2 wc^2)
    np.testing.assert_allclose(y[1:], step(T[1:] - DT / 2), rtol=0, atol=(DT * WC) ** 2)


def test_second_order_overshoot_is_the_textbook_one():
    model, _, _ = CASES["second order"]
    y = model.apply(T, np.where(T > 0, 1.0, 0.0))
    assert np.max(y) - 1.0 == pytest.approx(math.exp(-ZETA * math.pi / math.sqrt(1 - ZETA**2)), abs=1e-4)


@pytest.mark.parametrize("case", CASES)
def test_dc_gain_one_and_steady_start(case):
    model, _, _ = CASES[case]
    np.testing.assert_array_equal(model.apply(T, np.full_like(T, 3.7)), 3.7)
    # started at rest at y[0]: a step from 2 to 5 reads 2 at t0 and settles on 5 (10 s: exp(-zeta wc 10) ~ 1e-17)
    t = np.arange(10001) * DT
    y = model.apply(t, np.where(t > 0, 5.0, 2.0))
    assert y[0] == 2.0
    assert y[-1] == pytest.approx(5.0, abs=1e-10)


def test_gain_and_bias_act_after_the_filter():
    base = SensorModel(filter_order=1, cutoff_hz=FC)
    scaled = dataclasses.replace(base, gain=-2.0, bias=0.5)
    np.testing.assert_allclose(scaled.apply(T, T), -2.0 * first_order_ramp(T) + 0.5, rtol=0, atol=1e-10)
    np.testing.assert_array_equal(SensorModel(gain=3.0, bias=1.0).apply(T, T), 3.0 * T + 1.0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"filter_order": 3, "cutoff_hz": 1.0}, "filter_order must be 0, 1 or 2"),
        ({"filter_order": 1}, "cutoff_hz must be a positive number"),
        ({"filter_order": 2, "cutoff_hz": -1.0}, "cutoff_hz must be a positive number"),
        ({"cutoff_hz": 5.0}, "cutoff_hz needs a filter"),
        ({"gain": math.nan}, "gain must be a finite number"),
        ({"gain": 0.0}, "gain must be non-zero"),
        ({"bias": math.inf}, "bias must be a finite number"),
        ({"filter_order": 2, "cutoff_hz": 1.0, "damping_ratio": 0.0}, "damping_ratio must be positive"),
    ],
)
def test_bad_values_are_one_line_errors(kwargs, message):
    with pytest.raises(ValueError, match=message) as e:
        SensorModel(**kwargs)
    assert "\n" not in str(e.value)


def test_non_uniform_grid_is_an_error():
    t = np.array([0.0, 0.001, 0.003])
    with pytest.raises(ValueError, match="uniform"):
        SensorModel(filter_order=1, cutoff_hz=1.0).apply(t, t)
