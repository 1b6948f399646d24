"""Tests of the continuum references in flexarm_pin.validation.beam_theory.

Each reference is checked against published values, against limits with a closed
form, and (the elastica) against a second, independent method.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from flexarm_pin.validation.beam_theory import (
    ELASTICA_METHODS,
    cantilever_frequencies,
    cantilever_modes,
    elastica_end_moment,
    elastica_tip_force,
)

# The paper's link (docs/model.md): physical units exercise the scaling.
L, MASS, EI = 0.5, 0.3925, 200e9 * 3.33e-11


def force_for(load: float) -> float:
    """Tip force, N, giving the non-dimensional load P L^2 / EI."""
    return load * EI / L**2


# --------------------------------------------------------------------------------------
# Cantilever vibration
# --------------------------------------------------------------------------------------


def test_beta_L_without_tip_body_matches_tables():
    modes = cantilever_modes(length=L, mass=MASS, EI=EI, count=3)
    tabulated = [1.8751040687, 4.6940911330, 7.8547574382]
    np.testing.assert_allclose(modes.beta_L, tabulated, rtol=0, atol=1e-9)
    expected_hz = modes.beta_L**2 * math.sqrt(EI / (MASS * L**3)) / (2 * math.pi)
    np.testing.assert_allclose(modes.frequencies_hz, expected_hz, rtol=1e-14)
    frequencies_hz = cantilever_frequencies(length=L, mass=MASS, EI=EI)
    np.testing.assert_array_equal(frequencies_hz, modes.frequencies_hz)


def test_higher_roots_none_skipped():
    # 1 + cosh b cos b = 0 gives cos b = -1/cosh b: b_n = (2n - 1) pi / 2 within 2 exp(-b_n).
    beta_L = cantilever_modes(length=1.0, mass=1.0, EI=1.0, count=12).beta_L
    asymptote = (2 * np.arange(1, 13) - 1) * np.pi / 2
    assert np.all(np.diff(beta_L) > 0)
    assert np.all(np.abs(beta_L[3:] - asymptote[3:]) < 2.1 * np.exp(-asymptote[3:]))


def test_tip_mass_equal_to_beam_mass_matches_tables():
    # Blevins, Formulas for Natural Frequency and Mode Shape: M_t / m = 1 -> beta_1 L = 1.2479.
    beta_L = cantilever_modes(length=L, mass=MASS, EI=EI, tip_mass=MASS).beta_L
    assert beta_L[0] == pytest.approx(1.2479, abs=5e-5)


def test_small_tip_body_is_continuous_with_bare_beam():
    # The shift is linear in a small tip body: 1000 times smaller body, 1000 times smaller shift.
    bare = cantilever_frequencies(length=L, mass=MASS, EI=EI)
    shifts = [
        cantilever_frequencies(length=L, mass=MASS, EI=EI, tip_mass=eps * MASS, tip_inertia=eps * MASS * L**2) - bare
        for eps in (1e-6, 1e-9)
    ]
    assert np.all(shifts[0] < 0) and np.all(shifts[1] < 0)
    np.testing.assert_allclose(shifts[1] / bare, 0.0, rtol=0, atol=1e-6)
    np.testing.assert_allclose(shifts[0] / shifts[1], 1e3, rtol=1e-3)


@pytest.mark.parametrize("which", ["tip_mass", "tip_inertia"])
def test_tip_body_lowers_every_frequency(which):
    scale = MASS if which == "tip_mass" else MASS * L**2
    frequencies = np.array(
        [cantilever_frequencies(length=L, mass=MASS, EI=EI, **{which: ratio * scale}) for ratio in (0.0, 0.1, 1.0, 10.0)]
    )
    assert np.all(np.diff(frequencies, axis=0) < 0)


def test_heavy_tip_mass_approaches_massless_beam():
    # Massless beam: omega^2 = 3 EI / (M_t L^3).  Rayleigh's quotient with the static shape
    # adds 33/140 of the beam mass, so f_1 / f_massless - 1 = -(33/280) / alpha + O(alpha^-2):
    # the massless limit is off by ~0.118 / alpha, Rayleigh's correction by O(alpha^-2).
    alpha = 1e3
    tip_mass = alpha * MASS
    f1 = cantilever_frequencies(length=L, mass=MASS, EI=EI, tip_mass=tip_mass, count=1)[0]
    massless = math.sqrt(3 * EI / (tip_mass * L**3)) / (2 * math.pi)
    rayleigh = math.sqrt(3 * EI / ((tip_mass + 33 / 140 * MASS) * L**3)) / (2 * math.pi)
    assert f1 < massless
    assert abs(f1 / massless - 1) < 0.15 / alpha
    assert abs(f1 / rayleigh - 1) < 1e-2 / alpha**2


def test_heavy_tip_inertia_approaches_massless_beam():
    # Massless beam, free tip translation: rotational stiffness EI / L, omega^2 = EI / (J_t L).
    # Rayleigh with w = x^2 / (2 L) adds m L^2 / 20: deviation ~ 1 / (40 j).
    j = 1e3
    tip_inertia = j * MASS * L**2
    f1 = cantilever_frequencies(length=L, mass=MASS, EI=EI, tip_inertia=tip_inertia, count=1)[0]
    massless = math.sqrt(EI / (tip_inertia * L)) / (2 * math.pi)
    assert f1 < massless
    assert abs(f1 / massless - 1) < 0.03 / j


@pytest.mark.parametrize("ratio", [0.1, 1 / 3, 1.0])
def test_heavy_tip_body_approaches_two_dof_massless_beam(ratio):
    # Tip stiffness of a massless cantilever on (w, w'): EI/L^3 [[12, -6L], [-6L, 4L^2]];
    # with J_t = r M_t L^2 and omega^2 = lam EI / (M_t L^3): r lam^2 - (12 r + 4) lam + 12 = 0.
    # Tests the alpha-j coupling of the frequency equation; beam-mass error O(1 / alpha).
    alpha = 1e4
    tip_mass = alpha * MASS
    f = cantilever_frequencies(length=L, mass=MASS, EI=EI, tip_mass=tip_mass, tip_inertia=ratio * tip_mass * L**2, count=2)
    lam = np.sort(np.roots([ratio, -(12 * ratio + 4), 12]).real)
    massless = np.sqrt(lam * EI / (tip_mass * L**3)) / (2 * np.pi)
    assert np.all(f < massless)
    np.testing.assert_allclose(f, massless, rtol=0.5 / alpha)


@pytest.mark.parametrize(
    ("tip_mass", "tip_inertia", "expected"),
    [
        (1e12, 0.0, [3.9266023120, 7.0685827500]),  # w(L) = 0: clamped-pinned
        (0.0, 1e12, [2.3650203705, 5.4978039160]),  # w'(L) = 0: clamped-sliding
        (1e12, 1e12, [4.7300407449, 7.8532046241]),  # both: clamped-clamped
    ],
)
def test_huge_tip_body_acts_as_a_support(tip_mass, tip_inertia, expected):
    # One near-zero root per inertial degree of freedom of the tip, then the supported beam.
    n_low = (tip_mass > 0) + (tip_inertia > 0)
    beta_L = cantilever_modes(length=1.0, mass=1.0, EI=1.0, tip_mass=tip_mass, tip_inertia=tip_inertia, count=n_low + 2).beta_L
    assert np.all(beta_L[:n_low] < 0.01)
    np.testing.assert_allclose(beta_L[n_low:], expected, rtol=0, atol=1e-6)


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("length", -1.0),
        ("length", float("nan")),
        ("mass", 0.0),
        ("EI", float("inf")),
        ("EI", "6.66"),
        ("tip_mass", -0.1),
        ("tip_inertia", float("nan")),
        ("count", 0),
        ("count", 2.0),
        ("count", True),
    ],
)
def test_cantilever_bad_input_names_argument(name, value):
    kwargs = {"length": L, "mass": MASS, "EI": EI, name: value}
    with pytest.raises(ValueError, match=name):
        cantilever_modes(**kwargs)


# --------------------------------------------------------------------------------------
# Elastica under a tip force
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("angle", [-math.pi / 2, -0.3, -2.5, 1.0])
@pytest.mark.parametrize("load", [0.5, 2.0, 10.0, 20.0])
def test_elliptic_and_shooting_agree(angle, load):
    elliptic, shooting = (
        elastica_tip_force(length=L, EI=EI, force=force_for(load), angle=angle, method=method, samples=21)
        for method in ELASTICA_METHODS
    )
    np.testing.assert_allclose(elliptic.xy, shooting.xy, rtol=0, atol=1e-9 * L)
    np.testing.assert_allclose(elliptic.theta, shooting.theta, rtol=0, atol=1e-9)


@pytest.mark.parametrize("method", ELASTICA_METHODS)
@pytest.mark.parametrize(
    ("load", "horizontal", "vertical"),
    [(1.0, 0.05643, 0.30172), (2.0, 0.16064, 0.49346)],  # Bisshopp & Drucker (1945), table 1
)
def test_tip_force_matches_bisshopp_drucker(method, load, horizontal, vertical):
    tip = elastica_tip_force(length=L, EI=EI, force=force_for(load), method=method).tip
    # Five-digit table: agreement to its rounding.
    assert (L - tip[0]) / L == pytest.approx(horizontal, abs=1e-5)
    assert -tip[1] / L == pytest.approx(vertical, abs=1e-5)


@pytest.mark.parametrize("method", ELASTICA_METHODS)
def test_tip_force_small_load_is_linear_beam(method):
    load = 1e-4
    force = force_for(load)
    result = elastica_tip_force(length=L, EI=EI, force=force, method=method)
    s = result.s
    # Euler-Bernoulli: w = -P (3 L s^2 - s^3) / (6 EI), tip rotation -P L^2 / (2 EI), and the
    # tip moves back by (1/2) int w'^2 = P^2 L^5 / (15 EI^2); next terms are O(load^2) relative.
    # atol: the elliptic form subtracts terms of order L / sqrt(load) near the clamp.
    linear = -force * (3 * L * s**2 - s**3) / (6 * EI)
    np.testing.assert_allclose(result.xy[:, 1], linear, rtol=1e-6, atol=1e-12 * L)
    assert result.tip[1] == pytest.approx(-force * L**3 / (3 * EI), rel=1e-6)
    assert result.tip_rotation == pytest.approx(-force * L**2 / (2 * EI), rel=1e-6)
    assert L - result.tip[0] == pytest.approx(force**2 * L**5 / (15 * EI**2), rel=1e-3)


@pytest.mark.parametrize("method", ELASTICA_METHODS)
@pytest.mark.parametrize("load", [3.0, 30.0])
def test_tip_force_shape_is_inextensible_and_in_equilibrium(method, load):
    angle = -2.0
    force = force_for(load)
    result = elastica_tip_force(length=L, EI=EI, force=force, angle=angle, method=method, samples=2001)
    s, xy, theta = result.s, result.xy, result.theta
    # The shape follows its tangent: x' = cos theta, y' = sin theta.  Trapezoid error
    # <= L h^2 max|d^2/ds^2 (cos theta, sin theta)| / 12 <= L h^2 (kappa^2 + |kappa'|) / 12 with
    # |kappa| <= 2 sqrt(load) / L and |kappa'| <= load / L^2: 3.1e-6 L at load 30.
    h = s[1] - s[0]
    tangent = np.column_stack((np.cos(theta), np.sin(theta)))
    integrated = np.vstack(([0.0, 0.0], np.cumsum(0.5 * h * (tangent[1:] + tangent[:-1]), axis=0)))
    bound = L * h**2 * 5 * load / L**2 / 12
    np.testing.assert_allclose(xy, integrated, rtol=0, atol=bound)
    # Moment balance of the part beyond s: EI theta' = ((r(L) - r(s)) x F)_z.
    F = force * np.array([math.cos(angle), math.sin(angle)])
    arm = xy[-1] - xy
    moment = arm[:, 0] * F[1] - arm[:, 1] * F[0]
    curvature = np.gradient(theta, h, edge_order=2)
    np.testing.assert_allclose(EI * curvature, moment, rtol=0, atol=1e-5 * force * L)
    # Principal branch: the tangent turns monotonically from the clamp towards the force.
    assert np.all(np.diff(theta) < 0)
    assert np.all(theta > angle)


def test_tip_force_mirror_and_trivial_cases():
    down = elastica_tip_force(length=L, EI=EI, force=force_for(2.0), angle=-1.0)
    up = elastica_tip_force(length=L, EI=EI, force=force_for(2.0), angle=1.0)
    np.testing.assert_allclose(up.xy, down.xy * [1.0, -1.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(up.theta, -down.theta, rtol=0, atol=1e-15)
    straight = np.column_stack((np.linspace(0, L, 5), np.zeros(5)))
    for kwargs in ({"force": 0.0}, {"force": force_for(5.0), "angle": 0.0}):
        result = elastica_tip_force(length=L, EI=EI, samples=5, **kwargs)
        np.testing.assert_array_equal(result.xy, straight)
        assert result.tip_rotation == 0.0


def test_result_is_immutable():
    result = elastica_tip_force(length=L, EI=EI, force=1.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.xy = np.zeros((3, 2))
    with pytest.raises(ValueError):
        result.xy[0, 0] = 1.0


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("length", -1.0),
        ("EI", float("nan")),
        ("force", -1.0),
        ("force", None),
        ("angle", float("nan")),
        ("angle", math.pi),
        ("angle", -4.0),
        ("method", "euler"),
        ("samples", 1),
    ],
)
def test_tip_force_bad_input_names_argument(name, value):
    kwargs = {"length": L, "EI": EI, "force": 1.0, name: value}
    with pytest.raises(ValueError, match=name):
        elastica_tip_force(**kwargs)


# --------------------------------------------------------------------------------------
# Elastica under an end couple
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("turns", "tip"),
    [
        (0.25, (2 / math.pi, 2 / math.pi)),  # quarter circle of radius 2L/pi
        (0.5, (0.0, 2 / math.pi)),  # half circle: diameter 2L/pi straight above the clamp
        (0.75, (-2 / (3 * math.pi), 2 / (3 * math.pi))),  # beyond the half circle
        (1.0, (0.0, 0.0)),  # full circle: back at the clamp
        (-0.5, (0.0, -2 / math.pi)),  # negative couple bends down
    ],
)
def test_end_moment_arc(turns, tip):
    moment = 2 * math.pi * turns * EI / L
    result = elastica_end_moment(length=L, EI=EI, moment=moment)
    np.testing.assert_allclose(result.tip, np.array(tip) * L, rtol=0, atol=1e-15)
    assert result.tip_rotation == pytest.approx(2 * math.pi * turns, rel=1e-15)
    radius = EI / moment
    distance = np.hypot(result.xy[:, 0], result.xy[:, 1] - radius)
    np.testing.assert_allclose(distance, abs(radius), rtol=1e-13)
    np.testing.assert_allclose(result.theta, moment * result.s / EI, rtol=1e-15)


def test_end_moment_small_and_zero():
    moment = 1e-9
    tip = elastica_end_moment(length=L, EI=EI, moment=moment).tip
    assert tip[1] == pytest.approx(moment * L**2 / (2 * EI), rel=1e-12)  # no cancellation
    straight = elastica_end_moment(length=L, EI=EI, moment=0.0, samples=3)
    np.testing.assert_array_equal(straight.xy, [[0.0, 0.0], [L / 2, 0.0], [L, 0.0]])


@pytest.mark.parametrize(("name", "value"), [("length", 0.0), ("EI", -1.0), ("moment", float("nan")), ("samples", 1.5)])
def test_end_moment_bad_input_names_argument(name, value):
    kwargs = {"length": L, "EI": EI, "moment": 1.0, name: value}
    with pytest.raises(ValueError, match=name):
        elastica_end_moment(**kwargs)
