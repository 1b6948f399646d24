"""Classical input shapers (flexarm_pin.design.shapers) against a damped oscillator simulated by
scipy.signal, Singhose's published curve fit of the damped EI shaper, and the rest-to-rest
move of one link on the nonlinear model (flexarm_pin.studies.rest_to_rest)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from flexarm_pin.design.shapers import Shaper, ei, make_shaper, zv, zvd
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams, LinkParams, PayloadParams
from flexarm_pin.studies.rest_to_rest import rest_to_rest_study


def oscillator_residual(shaper: Shaper | None, f: float, zeta: float) -> float:
    """Residual vibration amplitude of x'' + 2 zeta w x' + w^2 x = w^2 r after a shaped unit step r.

    Simulated with scipy.signal.lsim on a fine grid.  The amplitude is fitted after the
    last impulse t_n and referred to t_n, i.e. to a unit step applied at t_n (the
    definition of V in Singer and Seering, which the EI shaper is designed to).
    """
    w = 2 * np.pi * f
    system = scipy.signal.lti([w**2], [1.0, 2 * zeta * w, w**2])
    impulses = Shaper((1.0,), (0.0,)) if shaper is None else shaper
    t_end = impulses.duration + 2.0 / f
    t = np.linspace(0.0, t_end, 40001)
    r = sum(a * (t >= ti) for a, ti in zip(impulses.amplitudes, impulses.times, strict=True))
    _, x, _ = scipy.signal.lsim(system, r, t)
    after = t >= impulses.duration + 1e-9
    wd = w * np.sqrt(1 - zeta**2)
    # x - 1 = e^{-zeta w t} (a cos wd t + b sin wd t): fit a, b by least squares
    basis = np.exp(-zeta * w * t[after])[:, None] * np.column_stack([np.cos(wd * t[after]), np.sin(wd * t[after])])
    coef = np.linalg.lstsq(basis, x[after] - 1.0, rcond=None)[0]
    return float(np.hypot(*coef) * np.exp(-zeta * w * impulses.duration))


@pytest.mark.parametrize("zeta", [0.0, 0.05, 0.2])
def test_residual_vibration_matches_a_simulated_oscillator(zeta):
    f = 2.3
    for shaper, expected in ((zv(f, zeta), 0.0), (zvd(f, zeta), 0.0), (ei(f, zeta), 0.05)):
        ratio = oscillator_residual(shaper, f, zeta) / oscillator_residual(None, f, zeta)
        assert ratio == pytest.approx(expected, abs=2e-4), shaper.name
        assert shaper.residual_vibration(f, zeta) == pytest.approx(expected, abs=1e-9)
    # off the design frequency the formula still gives what the oscillator does
    for shaper in (zv(f, zeta), zvd(f, zeta), ei(f, zeta)):
        simulated = oscillator_residual(shaper, 1.15 * f, zeta) / oscillator_residual(None, 1.15 * f, zeta)
        assert simulated == pytest.approx(shaper.residual_vibration(1.15 * f, zeta), abs=2e-4)


@pytest.mark.parametrize("zeta", [0.0, 0.05, 0.1, 0.2])
def test_ei_amplitudes_follow_singhose_curve_fit(zeta):
    """Singhose, Seering and Singer (1994), damped EI for V_tol = 5 %: A1 and A3 fits."""
    v = 0.05
    a1 = 0.24968 + 0.24961 * v + 0.80008 * zeta + 1.23328 * v * zeta + 0.49599 * zeta**2 + 3.17316 * v * zeta**2
    a3 = 0.25149 + 0.21474 * v - 0.83249 * zeta + 1.41498 * v * zeta + 0.85181 * zeta**2 - 4.90094 * v * zeta**2
    s = ei(1.0, zeta)
    assert s.amplitudes[0] == pytest.approx(a1, abs=2e-3)
    assert s.amplitudes[2] == pytest.approx(a3, abs=2e-3)


def test_robustness_order_zv_zvd_ei():
    """At +-15 % frequency error: EI and ZVD stay near or under 5 %, ZV does not."""
    f, zeta = 1.0, 0.02
    off = np.array([0.85, 1.15])
    assert np.all(zv(f, zeta).residual_vibration(off, zeta) > 0.2)
    assert np.all(zvd(f, zeta).residual_vibration(off, zeta) < 0.06)
    assert np.all(ei(f, zeta).residual_vibration(off, zeta) < 0.05)
    assert ei(f, zeta).duration == pytest.approx(zvd(f, zeta).duration, rel=0.01)


def test_convolved_shapers_cancel_both_modes():
    both = zvd(1.0, 0.01).convolve(zv(3.7, 0.05))
    assert sum(both.amplitudes) == pytest.approx(1.0)
    assert both.residual_vibration(1.0, 0.01) < 1e-12 and both.residual_vibration(3.7, 0.05) < 1e-12
    assert both.duration == pytest.approx(zvd(1.0, 0.01).duration + zv(3.7, 0.05).duration)


def test_apply_is_the_impulse_train_convolution():
    t = np.linspace(0.0, 3.0, 3001)
    x = np.clip(t / 0.5, 0, 1)  # a ramp to 1 in 0.5 s
    s = zvd(1.0, 0.1)
    y = s.apply(t, np.column_stack([x, 2 * x]))
    expected = sum(a * np.clip((t - ti) / 0.5, 0, 1) for a, ti in zip(s.amplitudes, s.times, strict=True))
    np.testing.assert_allclose(y[:, 0], expected, atol=1e-12)
    np.testing.assert_allclose(y[:, 1], 2 * expected, atol=1e-12)
    assert y[-1, 0] == pytest.approx(1.0)


def test_bad_shapers_are_named():
    with pytest.raises(ValueError, match="frequency must be positive"):
        zv(0.0)
    with pytest.raises(ValueError, match=r"damping ratio must be in \[0, 1\)"):
        zvd(1.0, 1.0)
    with pytest.raises(ValueError, match="must be one of"):
        make_shaper("zvdd", 1.0)
    with pytest.raises(ValueError, match="sum to 1"):
        Shaper((0.5, 0.4), (0.0, 1.0))
    with pytest.raises(ValueError, match="EI tolerance"):
        ei(1.0, tolerance=0.0)


def test_zvd_cuts_the_residual_tip_vibration_of_one_link_twentyfold():
    """1 x 20 rods with the paper's payload, 0.5 rad in 0.2 s under PD, on the nonlinear model."""
    arm = ArmModel.from_params(ArmParams(links=(LinkParams(segments=20),), payload=PayloadParams()))
    (f, zeta), moves = rest_to_rest_study(arm, shapers=("zv", "zvd"))
    unshaped, shaped_zv, shaped_zvd = moves
    assert 3.0 < f < 7.0 and zeta > 0
    assert unshaped.residual_m / shaped_zvd.residual_m >= 20.0
    assert shaped_zvd.residual_m < shaped_zv.residual_m < unshaped.residual_m
    assert shaped_zvd.delay_s == pytest.approx(1.0 / (f * np.sqrt(1 - zeta**2)))


@pytest.mark.slow
def test_zvd_on_the_paper_link():
    """1 x 99 rods (scripts/rest_to_rest.py's case): at least 20 x."""
    arm = ArmModel.from_params(ArmParams(links=(LinkParams(),), payload=PayloadParams()))
    _, (unshaped, shaped) = rest_to_rest_study(arm, shapers=("zvd",))
    assert unshaped.residual_m / shaped.residual_m >= 20.0
