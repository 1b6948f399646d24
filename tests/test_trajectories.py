"""Desired paths (flexarm_pin.control.trajectories, paper eqs. 20-22)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from numpy.polynomial import Polynomial

from flexarm_pin.control.trajectories import (
    TipPath,
    ends_desired,
    joint_desired,
    linear_path,
    parabolic_path,
    peisekah,
    tip_desired,
)

L1, L2 = 0.5, 0.5  # the paper's arm, m
EPS = np.finfo(float).eps
# Eq. 21 in r = t / t_f, expanded: the slow, obvious reference for the factored derivatives.
PEISEKAH = Polynomial([0, 0, 0, 0, 0, 126, -420, 540, -315, 70])

PATHS = {
    "linear": linear_path(L1, L2),
    "parabolic": parabolic_path(L1, L2),
    "linear_elbow_down": linear_path(L1, L2, elbow=-1),
    "parabolic_long_l1": parabolic_path(0.7, 0.4, t_f=0.8),
    "linear_long_l2": linear_path(0.3, 0.5, t_f=1.5, extension=0.2),
}


@pytest.fixture(params=sorted(PATHS))
def path(request) -> TipPath:
    return PATHS[request.param]


def assert_derivative(f, g, t, *, h):
    """Central differences of f against its claimed derivative g at times t.

    Error model of (f(t+h) - f(t-h)) / 2h: truncation h^2/6 |f'''| plus round-off
    ~eps |f| / h.  f''' = g'' is estimated by a coarse second difference of g
    (step 1e-3 s); the factor 10 covers that estimate and the round-off constant.
    """
    fd = (f(t + h) - f(t - h)) / (2.0 * h)
    big = 1e-3
    g2 = (g(t + big) - 2.0 * g(t) + g(t - big)) / big**2
    tol = 10.0 * (h**2 / 6.0 * np.max(np.abs(g2)) + EPS * np.max(np.abs(f(t))) / h)
    np.testing.assert_allclose(fd, g(t), rtol=0.0, atol=tol)


def interior_times(path: TipPath, n: int = 40) -> np.ndarray:
    """Seeded times in [0.05, 0.95] t_f, away from the singular start (theta''' ~ t^-0.5)."""
    return np.sort(np.random.default_rng(20240611).uniform(0.05, 0.95, n)) * path.t_f


# ---------------------------------------------------------------- Peisekah law (eq. 21)


def test_peisekah_polynomial_is_flat_to_fourth_order_at_both_ends():
    assert PEISEKAH(0.0) == 0.0
    assert PEISEKAH(1.0) == 1.0
    for k in range(1, 5):
        d = PEISEKAH.deriv(k)
        assert d(0.0) == 0.0 and d(1.0) == 0.0, k
    assert PEISEKAH.deriv(5)(0.0) != 0.0  # and not to fifth order


@pytest.mark.parametrize("t_f, amplitude", [(1.0, math.hypot(0.5, 1.0)), (1.25, 1.0), (0.3, -2.0)])
def test_peisekah_matches_expanded_polynomial(t_f, amplitude):
    t = np.concatenate([[-0.5, 0.0], np.random.default_rng(3).uniform(0, t_f, 50), [t_f, 2 * t_f]])
    r = np.clip(t / t_f, 0, 1)
    for k, got in enumerate(peisekah(t, t_f=t_f, amplitude=amplitude)):
        poly = PEISEKAH.deriv(k)
        want = amplitude / t_f**k * poly(r)
        # The expanded form loses ~eps sum|c_j| to cancellation on [0, 1]; the factored one does not.
        atol = 10 * EPS * abs(amplitude) / t_f**k * np.sum(np.abs(poly.coef))
        np.testing.assert_allclose(got, want, rtol=0, atol=atol, err_msg=f"derivative {k}")


def test_peisekah_ends_and_hold():
    t_f, a = 1.25, 0.7
    s, ds, dds, ddds = peisekah(np.array([-1.0, 0.0, t_f, t_f + 1.0]), t_f=t_f, amplitude=a)
    np.testing.assert_array_equal(s, [0.0, 0.0, a, a])
    for d in (ds, dds, ddds):
        np.testing.assert_array_equal(d, 0.0)


def test_peisekah_keeps_the_shape_of_t():
    t = np.linspace(0, 1, 12).reshape(3, 4)
    assert all(x.shape == (3, 4) for x in peisekah(t, t_f=1.0, amplitude=1.0))
    assert all(np.shape(x) == () for x in peisekah(0.3, t_f=1.0, amplitude=1.0))


@pytest.mark.parametrize("at_end", [False, True])
def test_peisekah_derivatives_vanish_at_the_ends_by_finite_differences(at_end):
    """Across an end, the central difference of the (k-1)-th derivative is ~ h^(5-k):
    it shrinks 10^(5-k)-fold for a 10-fold smaller step, so the k-th derivative is 0
    there (k = 4 included: the 4th derivative comes from differencing ddds)."""
    t_f, a = 1.0, 1.0
    t0 = t_f if at_end else 0.0

    def estimate(k, h):
        before = peisekah(np.array([t0 - h]), t_f=t_f, amplitude=a)[k - 1]
        after = peisekah(np.array([t0 + h]), t_f=t_f, amplitude=a)[k - 1]
        return abs((after - before)[0] / (2 * h))

    for k in range(1, 5):
        # A nonzero k-th derivative would give a ratio near 1; O(h) corrections allow 30 %.
        ratio = estimate(k, 1e-2) / estimate(k, 1e-3)
        assert ratio == pytest.approx(10.0 ** (5 - k), rel=0.3), k
        assert estimate(k, 1e-3) < 1e-2 * 10.0 ** (k - 1), k


def test_peisekah_derivatives_match_finite_differences():
    t_f, a = 1.25, 1.0
    t = np.random.default_rng(7).uniform(0.02, 0.98, 30) * t_f

    def nth(k):
        return lambda tt: peisekah(tt, t_f=t_f, amplitude=a)[k]

    for k in range(3):
        assert_derivative(nth(k), nth(k + 1), t, h=1e-5)


# ---------------------------------------------------------------- tip path (eqs. 20, 22)


def test_paper_constructors():
    lin, par = linear_path(L1, L2), parabolic_path(L1, L2)
    assert (lin.kind, lin.t_f, lin.extension, lin.elbow) == ("linear", 1.0, 0.5, 1)
    assert (par.kind, par.t_f, par.extension, par.elbow) == ("parabolic", 1.25, 0.5, 1)
    assert lin.amplitude == pytest.approx(math.sqrt(L1**2 + (L1 + L2) ** 2), rel=1e-15)
    assert par.amplitude == 1.0
    assert lin.duration == 1.5 and par.duration == 1.75
    with pytest.raises(dataclasses.FrozenInstanceError):
        lin.t_f = 2.0


def test_tip_derivatives_match_finite_differences(path):
    t = interior_times(path)
    for k in range(2):
        assert_derivative(lambda tt, k=k: tip_desired(path, tt)[k], lambda tt, k=k: tip_desired(path, tt)[k + 1], t, h=1e-5)


def test_tip_of_s_derivatives_match_finite_differences(path):
    s = np.linspace(0.05, 0.95, 19) * path.amplitude
    for k in range(2):
        assert_derivative(lambda ss, k=k: path.tip_of_s(ss)[k], lambda ss, k=k: path.tip_of_s(ss)[k + 1], s, h=1e-5)


def test_linear_path_is_the_segment_of_eq_20():
    path = linear_path(0.3, 0.5, t_f=1.5)
    start, end = np.array([0.8, 0.0]), np.array([0.0, 0.3])
    t = np.linspace(-0.1, path.duration + 0.1, 301)
    p, dp, _ = tip_desired(path, t)
    chord = end - start
    along = (p - start) @ chord / (chord @ chord)
    np.testing.assert_allclose(start + along[:, None] * chord, p, atol=1e-15)
    assert along.min() == 0.0 and along.max() == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(dp[:, 0] * chord[1] - dp[:, 1] * chord[0], 0.0, atol=1e-15)
    # eq. 20 as printed: x = l1 + l2 - s cos(atan(l1 / (l1 + l2))), y = s sin(...)
    s = peisekah(t, t_f=path.t_f, amplitude=path.amplitude)[0]
    angle = math.atan(0.3 / 0.8)
    eq_20 = np.stack([0.8 - s * math.cos(angle), s * math.sin(angle)], axis=1)
    np.testing.assert_allclose(p, eq_20, atol=1e-15)


def test_parabolic_path_is_the_parabola_of_eq_22():
    l1, l2 = 0.7, 0.4
    path = parabolic_path(l1, l2)
    p = tip_desired(path, np.linspace(-0.1, path.duration + 0.1, 301))[0]
    reach = l1 + l2
    np.testing.assert_allclose(p[:, 1], l1 * ((reach - p[:, 0]) / reach) ** 2, atol=1e-15)


def test_paths_run_from_full_reach_to_the_end_point_and_hold_it(path):
    l1, l2 = path.l1, path.l2
    p, dp, ddp = tip_desired(path, np.array([-0.2, 0.0]))
    np.testing.assert_array_equal(p, [[l1 + l2, 0.0]] * 2)
    np.testing.assert_array_equal(np.concatenate([dp, ddp]), 0.0)

    held = np.linspace(path.t_f, path.duration, 11)
    p, dp, ddp = tip_desired(path, held)
    np.testing.assert_allclose(p, [[0.0, l1]] * 11, atol=1e-15)
    np.testing.assert_array_equal(np.concatenate([dp, ddp]), 0.0)
    theta, dtheta, ddtheta = joint_desired(path, held)
    np.testing.assert_array_equal(theta, theta[[0] * 11])
    np.testing.assert_array_equal(np.concatenate([dtheta, ddtheta]), 0.0)


# ---------------------------------------------------------------- joint path (2R inverse kinematics)


def forward_tip(path: TipPath, theta: np.ndarray) -> np.ndarray:
    th1, th12 = theta[:, 0], theta.sum(axis=1)
    x = path.l1 * np.cos(th1) + path.l2 * np.cos(th12)
    y = path.l1 * np.sin(th1) + path.l2 * np.sin(th12)
    return np.stack([x, y], axis=1)


def test_forward_kinematics_reproduces_the_desired_tip(path):
    t = np.concatenate([[-0.1, 0.0], np.logspace(-12, -2, 11), np.linspace(0, path.duration + 0.1, 400)])
    theta = joint_desired(path, t)[0]
    np.testing.assert_allclose(forward_tip(path, theta), tip_desired(path, t)[0], rtol=0, atol=1e-12)


def test_joint_derivatives_match_finite_differences(path):
    t = interior_times(path)
    for k in range(2):
        assert_derivative(lambda tt, k=k: joint_desired(path, tt)[k], lambda tt, k=k: joint_desired(path, tt)[k + 1], t, h=1e-5)


def test_joint_rates_map_to_the_tip_rates(path):
    """The other way round: differentiate the forward kinematics of theta."""
    t = np.linspace(0, path.duration, 200)
    theta, dtheta, ddtheta = joint_desired(path, t)
    _, dp, ddp = tip_desired(path, t)
    th1, th12 = theta[:, 0], theta.sum(axis=1)
    w1, w12 = dtheta[:, 0], dtheta.sum(axis=1)
    a1, a12 = ddtheta[:, 0], ddtheta.sum(axis=1)
    l1, l2 = path.l1, path.l2
    vx = -l1 * np.sin(th1) * w1 - l2 * np.sin(th12) * w12
    vy = l1 * np.cos(th1) * w1 + l2 * np.cos(th12) * w12
    ax = -l1 * (np.sin(th1) * a1 + np.cos(th1) * w1**2) - l2 * (np.sin(th12) * a12 + np.cos(th12) * w12**2)
    ay = l1 * (np.cos(th1) * a1 - np.sin(th1) * w1**2) + l2 * (np.cos(th12) * a12 - np.sin(th12) * w12**2)
    np.testing.assert_allclose(np.stack([vx, vy], axis=1), dp, rtol=0, atol=1e-12 * np.abs(dp).max())
    np.testing.assert_allclose(np.stack([ax, ay], axis=1), ddp, rtol=0, atol=1e-11 * np.abs(ddp).max())


def test_joint_path_starts_unfolded_and_the_branch_follows_elbow(path):
    t = np.linspace(0, path.duration, 300)
    theta = joint_desired(path, t)[0]
    np.testing.assert_array_equal(theta[0], 0.0)
    assert np.all(path.elbow * theta[1:, 1] > 0)
    assert np.all(np.abs(np.diff(theta, axis=0)) < 0.05)  # continuous: no branch or 2 pi jumps


def test_elbow_sign_mirrors_the_branch():
    t = np.linspace(0, 1.5, 151)
    up, down = linear_path(L1, L2), linear_path(L1, L2, elbow=-1)
    th_up, th_down = joint_desired(up, t)[0], joint_desired(down, t)[0]
    np.testing.assert_allclose(th_down[:, 1], -th_up[:, 1], atol=1e-15)
    e_up, e_down = ends_desired(up, t), ends_desired(down, t)
    np.testing.assert_allclose(e_up[:, 1], e_down[:, 1], atol=0)
    # The two elbows are mirror images in the base-tip line.
    n = e_up[:, 1] / np.linalg.norm(e_up[:, 1], axis=1, keepdims=True)
    mirrored = 2 * np.sum(e_up[:, 0] * n, axis=1, keepdims=True) * n - e_up[:, 0]
    np.testing.assert_allclose(e_down[:, 0], mirrored, atol=1e-14)
    # The documented end elbows of the linear case.
    np.testing.assert_allclose(e_up[-1, 0], [math.sqrt(3) / 4, 0.25], atol=1e-15)
    np.testing.assert_allclose(e_down[-1, 0], [-math.sqrt(3) / 4, 0.25], atol=1e-15)


def test_joint_path_near_the_singular_start(path):
    """theta_2 ~ k t^2.5 with k = elbow (l1 + l2) sqrt(252 / (l1 l2)) / t_f^2.5 (from
    (l1 + l2)^2 - |p|^2 ~ 252 (l1 + l2)^2 (t / t_f)^5), theta_1 ~ -l2 / (l1 + l2) theta_2;
    the relative corrections are O(t / t_f)."""
    tiny = np.array([5e-324, 1e-300, 1e-200, 1e-100, 1e-60, 1e-45, 1e-40])
    t = np.concatenate([[-1.0, 0.0], tiny, np.logspace(-12, -2, 41) * path.t_f])
    theta, dtheta, ddtheta = joint_desired(path, t)
    for x in (theta, dtheta, ddtheta):
        assert np.all(np.isfinite(x))
        np.testing.assert_array_equal(x[:2], 0.0)
    # Continuity through the |sin theta_2| floor: everything is negligible around it.
    for x in (theta, dtheta, ddtheta):
        assert np.all(np.abs(x[2 : 2 + len(tiny)]) < 1e-15)

    reach = path.l1 + path.l2
    k = path.elbow * reach * math.sqrt(252.0 / (path.l1 * path.l2)) / path.t_f**2.5
    small = t >= 1e-12 * path.t_f
    ts, rtol = t[small], 5.0 * t[small] / path.t_f + 1e-9
    for got, want in [
        (theta[small, 1], k * ts**2.5),
        (dtheta[small, 1], 2.5 * k * ts**1.5),
        (ddtheta[small, 1], 3.75 * k * ts**0.5),
        (theta[small, 0], -path.l2 / reach * theta[small, 1]),
    ]:
        assert np.all(np.abs(got - want) <= rtol * np.abs(want))


# ---------------------------------------------------------------- link ends (the x_d of the cost)


def test_ends_layout(path):
    t = np.linspace(0, path.duration, 50)
    ends = ends_desired(path, t)
    assert ends.shape == (50, 2, 2)
    np.testing.assert_array_equal(ends[:, 1], tip_desired(path, t)[0])
    np.testing.assert_allclose(np.linalg.norm(ends[:, 0], axis=1), path.l1, rtol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1), path.l2, rtol=1e-12)
    np.testing.assert_allclose(ends[0], [[path.l1, 0.0], [path.l1 + path.l2, 0.0]], atol=0)


def test_scalar_time_is_one_sample():
    path = linear_path(L1, L2)
    assert all(x.shape == (1, 2) for x in joint_desired(path, 0.4))
    assert ends_desired(path, 0.4).shape == (1, 2, 2)


# ---------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"kind": "circle"}, "kind"),
        ({"l1": 0.0}, "l1"),
        ({"l1": float("nan")}, "l1"),
        ({"l2": -0.5}, "l2"),
        ({"l2": "0.5"}, "l2"),
        ({"t_f": 0.0}, "t_f"),
        ({"t_f": float("inf")}, "t_f"),
        ({"extension": -0.1}, "extension"),
        ({"elbow": 0}, "elbow"),
        ({"elbow": 2}, "elbow"),
        ({"elbow": True}, "elbow"),
        ({"elbow": 1.0}, "elbow"),
        ({"l1": 1.0, "l2": 0.1}, "l1/l2"),  # the segment passes inside |l1 - l2|
        ({"kind": "parabolic", "l1": 0.2, "l2": 0.5}, "l1/l2"),  # (0, l1) is unreachable
    ],
)
def test_bad_path_parameters_raise(kwargs, field):
    fields = {"kind": "linear", "l1": L1, "l2": L2, "t_f": 1.0} | kwargs
    with pytest.raises(ValueError, match=f"TipPath.{field}"):
        TipPath(**fields)


def test_zero_extension_is_allowed():
    assert linear_path(L1, L2, extension=0.0).duration == 1.0


@pytest.mark.parametrize("kwargs, field", [({"t_f": 0.0}, "t_f"), ({"amplitude": float("nan")}, "amplitude")])
def test_bad_peisekah_parameters_raise(kwargs, field):
    with pytest.raises(ValueError, match=f"peisekah.{field}"):
        peisekah(0.5, **({"t_f": 1.0, "amplitude": 1.0} | kwargs))


def test_times_must_be_one_dimensional():
    with pytest.raises(ValueError, match="t must have shape"):
        tip_desired(linear_path(L1, L2), np.zeros((2, 3)))
