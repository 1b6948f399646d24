"""Pre-shaping (flexarm_pin.preshape.shaping, paper eqs. 17-18) against the definitions."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import eval_legendre

from flexarm_pin.preshape.shaping import BASES, BSplineBasis, LegendreBasis, MonomialBasis, make_basis, welch_window

T_F = 1.25  # s, the parabolic case
T = np.linspace(-0.2, T_F + 0.3, 301)


def test_welch_window_is_eq_18():
    w = welch_window(T, t_f=T_F)
    inside = (T >= 0) & (T <= T_F)
    np.testing.assert_allclose(w[inside], 4 * T[inside] / T_F * (1 - T[inside] / T_F), rtol=1e-15)
    assert np.all(w[~inside] == 0.0)
    assert welch_window([0.5 * T_F], t_f=T_F)[0] == 1.0


def test_monomial_basis_is_t_to_the_h():
    b = MonomialBasis(degree=8, t_f=T_F)
    v = b.values(T)
    assert v.shape == (len(T), 9)
    for h in range(9):
        np.testing.assert_allclose(v[:, h], T**h, rtol=1e-15)


def test_legendre_basis_is_shifted_legendre():
    b = LegendreBasis(degree=8, t_f=T_F)
    x = 2 * T / T_F - 1
    np.testing.assert_allclose(b.values(T)[:, 2], (3 * x**2 - 1) / 2, atol=1e-14)
    for h in range(9):
        np.testing.assert_allclose(b.values(T)[:, h], eval_legendre(h, x), atol=1e-12)


@pytest.mark.parametrize("name", ["monomial", "legendre"])
def test_power_coefficients_give_the_same_correction(name):
    b = make_basis(name, degree=6, t_f=T_F)
    a = np.random.default_rng(5).normal(size=(2, 7))
    p = b.power_coefficients(a)
    want = b.correction(T, a)
    got = welch_window(T, t_f=T_F)[:, None] * (T[:, None] ** np.arange(7) @ p.T)
    np.testing.assert_allclose(got, want, atol=1e-12 * np.max(np.abs(want)))


def cox_de_boor(knots, j, k, t):
    """B-spline j of degree k by the textbook recursion (right-closed at the last knot)."""
    if k == 0:
        last = knots[j + 1] == knots[-1] and knots[j] < knots[j + 1]
        return ((knots[j] <= t) & ((t < knots[j + 1]) | (last & (t == knots[j + 1])))).astype(float)
    out = np.zeros_like(t)
    if knots[j + k] > knots[j]:
        out += (t - knots[j]) / (knots[j + k] - knots[j]) * cox_de_boor(knots, j, k - 1, t)
    if knots[j + k + 1] > knots[j + 1]:
        out += (knots[j + k + 1] - t) / (knots[j + k + 1] - knots[j + 1]) * cox_de_boor(knots, j + 1, k - 1, t)
    return out


def test_bspline_basis_matches_cox_de_boor_and_is_a_partition_of_unity():
    b = BSplineBasis(degree=7, t_f=T_F)
    v = b.values(T)
    inside = (T >= 0) & (T <= T_F)
    for j in range(8):
        np.testing.assert_allclose(v[inside, j], cox_de_boor(b.knots, j, 3, T[inside]), atol=1e-13)
    np.testing.assert_allclose(v[inside].sum(axis=1), 1.0, atol=1e-13)
    assert np.all(v[~inside] == 0.0) and np.all(v >= 0.0)
    with pytest.raises(ValueError, match="not polynomial"):
        b.power_coefficients(np.zeros((2, 8)))


def gram_condition(basis):
    """Condition number of the Gram matrix of the windowed functions on [0, t_f]."""
    t = np.linspace(0, basis.t_f, 2001)
    f = welch_window(t, t_f=basis.t_f)[:, None] * basis.values(t)
    return np.linalg.cond(f.T @ f)


def test_legendre_and_bspline_are_better_conditioned_than_monomials():
    mono = gram_condition(MonomialBasis(degree=8, t_f=T_F))
    assert mono > 1e9
    assert gram_condition(LegendreBasis(degree=8, t_f=T_F)) < 1e-4 * mono
    assert gram_condition(BSplineBasis(degree=8, t_f=T_F)) < 1e-4 * mono


@pytest.mark.parametrize("name", BASES)
def test_correction_vanishes_outside_the_task_and_at_its_ends(name):
    b = make_basis(name, degree=6, t_f=T_F)
    c = b.correction(np.array([-0.1, 0.0, T_F, T_F + 0.1]), np.ones((2, 7)))
    np.testing.assert_allclose(c, 0.0, atol=1e-14)


def test_user_errors_are_value_errors():
    with pytest.raises(ValueError, match="basis must be one of"):
        make_basis("fourier", degree=6, t_f=1.0)
    with pytest.raises(ValueError, match="degree must be a non-negative integer"):
        make_basis("monomial", degree=-1, t_f=1.0)
    with pytest.raises(ValueError, match="t_f must be a positive"):
        make_basis("legendre", degree=3, t_f=0.0)
    with pytest.raises(ValueError, match="needs degree >= 3"):
        make_basis("bspline", degree=2, t_f=1.0)
    with pytest.raises(ValueError, match=r"shape \(N, 7\)"):
        make_basis("monomial", degree=6, t_f=1.0).correction(T, np.zeros((2, 6)))
