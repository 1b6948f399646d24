"""The compiled kernels of the IMEX-BDF step, each against the torque module or a closed form."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import lagrange

from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.dynamics import joint_torque
from flexarm_pin.model.params import paper_arm
from flexarm_pin.model.torques import (
    CoggingParams,
    Disturbances,
    FrictionParams,
    cogging_torque,
    damper_torque,
    friction_rate,
    friction_rate_jacobian,
    spring_torque,
)
from flexarm_pin.simulation import stepper_kernels as kernels

DIST = Disturbances(friction=FrictionParams(), cogging=CoggingParams())


@pytest.fixture(scope="module")
def arm() -> ArmModel:
    return ArmModel.from_params(paper_arm(segments=5))


def stiff_terms(arm, yh, yb, g, u, kp, kd, dist):
    """Call the kernel; returns (rhs, diag, z10, sigma)."""
    nv, n = arm.nv, arm.n_motors
    cog = dist.cogging
    out = np.empty(nv), np.empty(nv), np.zeros(n), np.zeros(n)
    kernels.stiff_terms(
        yh,
        yb,
        g,
        arm.stiffness,
        arm.damping,
        np.asarray(arm.motor_v, dtype=np.int64),
        u,
        kp,
        kd,
        kernels.friction_vector(dist.friction),
        0.0 if cog is None else float(cog.amplitude),
        0.0 if cog is None else float(cog.poles),
        np.zeros(0) if cog is None else np.array(cog.coefficients, dtype=float),
        *out,
    )
    return out


def random_state(arm, seed):
    rng = np.random.default_rng(seed)
    nv, n = arm.nv, arm.n_motors
    q, v, z = rng.normal(0, 0.4, nv), rng.normal(0, 0.5, nv), rng.normal(0, 0.08, n)
    return np.concatenate([q, v, z]), rng.normal(0, 1.0, n)


@pytest.mark.parametrize("dist", [Disturbances(), DIST], ids=["none", "friction and cogging"])
def test_explicit_limit_is_the_joint_torque(arm, dist):
    """g = 0 and ybar = yhat: rhs is every generalized force of dynamics.joint_torque, D = 0."""
    y, u = random_state(arm, 1)
    nv = arm.nv
    rhs, diag, z10, sigma = stiff_terms(arm, y, y.copy(), 0.0, u, np.array([25.0, 22.0]), np.array([4.2, 2.2]), dist)
    q, v, z = y[:nv], y[nv : 2 * nv], y[2 * nv :]
    np.testing.assert_allclose(rhs, joint_torque(arm, q, v, u, z, dist), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(diag, 0.0)
    np.testing.assert_allclose(z10, z if dist.friction is not None else 0.0, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(sigma, 0.0)


@pytest.mark.parametrize("seed", [2, 3])
def test_linearized_step_terms_from_the_torque_module(arm, seed):
    """g > 0: springs, dampers, PD and friction linearized about yhat (integrate's docstring), term by term."""
    yh, u = random_state(arm, seed)
    yb = yh + np.random.default_rng(seed + 10).normal(0, 0.02, yh.size)
    g, kp, kd = 3e-4, np.array([25.0, 22.0]), np.array([4.2, 2.2])
    nv, m = arm.nv, arm.motor_v
    rhs, diag, z10, sigma = stiff_terms(arm, yh, yb, g, u, kp, kd, DIST)

    qh, vh, zh = yh[:nv], yh[nv : 2 * nv], yh[2 * nv :]
    qb, vb, zb = yb[:nv], yb[nv : 2 * nv], yb[2 * nv :]
    q_lin = qb + g * vb  # q1 at a1 = 0; q1 = q_lin + g^2 a1
    want_rhs = spring_torque(arm.stiffness, qh) - arm.stiffness * np.cos(qh) * (q_lin - qh) + damper_torque(arm.damping, vb)
    want_diag = g**2 * arm.stiffness * np.maximum(np.cos(qh), 0.0) + g * arm.damping
    # friction: tau_f1 = tau_fbar + g rate(w1, tau_f1), linearized in tau_f1 and (its non-negative part) in w1
    p = DIST.friction
    w, wb = vh[m], vb[m]
    g_w, g_z = friction_rate_jacobian(p, w, zh)
    g_w = np.maximum(g_w, 0.0)
    den = 1.0 - g * g_z
    want_z10 = (zb + g * (friction_rate(p, w, zh) - g_z * zh + g_w * (wb - w))) / den
    want_sigma = g**2 * g_w / den
    motor = u - kp * (q_lin[m] - qh[m]) - kd * (vb[m] - vh[m]) + cogging_torque(DIST.cogging, qh[m]) - want_z10
    want_rhs[m] += motor
    want_diag[m] += g**2 * kp + g * kd + want_sigma
    np.testing.assert_allclose(z10, want_z10, rtol=0, atol=1e-12)
    np.testing.assert_allclose(sigma, want_sigma, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rhs, want_rhs, rtol=0, atol=1e-12)
    np.testing.assert_allclose(diag, want_diag, rtol=0, atol=1e-12)
    assert np.all(g_w >= 0) and np.any(want_sigma > 0)  # friction is implicit here


@pytest.mark.parametrize("k", [1, 2, 3])
def test_variable_step_bdf_is_exact_on_polynomials(k):
    """BDF-k is exact for polynomials of degree k: y(t1) = ybar + g y'(t1); yhat extrapolates degree k - 1."""
    rng = np.random.default_rng(k)
    T = np.zeros(k + 1)
    T[:k] = 1.0 - np.cumsum(rng.uniform(0.5e-3, 2e-3, k))  # newest first, uneven steps
    t1 = 1.0
    c = rng.normal(size=(k + 1, 3))  # three components, degree k

    def y(t, deg):
        return sum(c[j] * t**j for j in range(deg + 1))

    def dy(t):
        return sum(j * c[j] * t ** (j - 1) for j in range(1, k + 1))

    Y = np.zeros((k + 1, 3))
    Y[:k] = [y(t, k) for t in T[:k]]
    yb, yh = np.empty(3), np.empty(3)
    g = kernels.predict(T, Y, k, t1, yb, yh)
    np.testing.assert_allclose(yb + g * dy(t1), y(t1, k), rtol=0, atol=1e-12)
    Y[:k] = [y(t, k - 1) for t in T[:k]]
    kernels.predict(T, Y, k, t1, yb, yh)
    np.testing.assert_allclose(yh, y(t1, k - 1), rtol=0, atol=1e-12)


def test_fixed_step_coefficients_are_the_textbook_bdf():
    h = 1e-3
    T = np.array([0.0, -h, -2 * h, -3 * h])
    Y = np.array([[1.0], [2.0], [4.0], [8.0]])  # y_n, y_{n-1}, ...
    yb, yh = np.empty(1), np.empty(1)
    for k, (weights, beta) in {
        2: ((4 / 3, -1 / 3), 2 / 3),
        3: ((18 / 11, -9 / 11, 2 / 11), 6 / 11),
    }.items():
        g = kernels.predict(T, Y, k, h, yb, yh)
        assert g == pytest.approx(beta * h, rel=1e-13)
        assert yb[0] == pytest.approx(np.dot(weights, Y[:k, 0]), rel=1e-13)


def test_correct_and_its_error_estimate(arm):
    rng = np.random.default_rng(5)
    nv, n = arm.nv, arm.n_motors
    size = 2 * nv + n
    yb0, a = rng.normal(size=size), rng.normal(size=nv)
    z10, sigma = rng.normal(size=n), rng.uniform(0, 1e-3, n)
    g, h, t1 = 2e-4, 3e-4, 1.0
    T = np.array([1.0 - h, 1.0 - 2.5 * h, 1.0 - 4 * h, 0.0])
    Y = rng.normal(size=(4, size))
    weights = rng.uniform(0.1, 1.0, nv)
    motor = np.asarray(arm.motor_v, dtype=np.int64)
    friction_weight = 0.3  # m per N m
    for m in (0, 3):
        yb = yb0.copy()
        err = kernels.correct(yb, a, g, motor, z10, sigma, True, T, Y, m, t1, weights, h, friction_weight)
        v1 = yb0[nv : 2 * nv] + g * a
        np.testing.assert_allclose(yb[nv : 2 * nv], v1, rtol=0, atol=1e-15)
        np.testing.assert_allclose(yb[:nv], yb0[:nv] + g * v1, rtol=0, atol=1e-15)
        np.testing.assert_allclose(yb[2 * nv :], z10 + sigma * a[arm.motor_v], rtol=0, atol=1e-15)
        if m == 0:
            assert err == 0.0
            continue
        extrapolated = np.array([lagrange(T[:m], Y[:m, i])(t1) for i in range(size)])
        d = yb - extrapolated
        want = np.sum(weights * (np.abs(d[:nv]) + h * np.abs(d[nv : 2 * nv]))) + friction_weight * np.sum(np.abs(d[2 * nv :]))
        assert err == pytest.approx(want, rel=1e-9)  # scipy's lagrange works in monomials: 1e-9 is its accuracy here


def test_push_shifts_the_history():
    T, Y = np.array([3.0, 2.0, 1.0]), np.arange(6.0).reshape(3, 2)
    kernels.push(T, Y, 4.0, np.array([9.0, 8.0]))
    np.testing.assert_array_equal(T, [4.0, 3.0, 2.0])
    np.testing.assert_array_equal(Y, [[9.0, 8.0], [0.0, 1.0], [2.0, 3.0]])


def test_push_history_is_push_on_each_array():
    rng = np.random.default_rng(4)
    T, Y, A, D = np.array([3.0, 2.0, 1.0]), rng.normal(size=(3, 5)), rng.normal(size=(3, 4)), rng.normal(size=(3, 1))
    y1, a1, d1 = rng.normal(size=5), rng.normal(size=4), rng.normal(size=1)
    want = []
    for history, row in ((Y, y1), (A, a1), (D, d1)):
        times, shifted = T.copy(), history.copy()
        kernels.push(times, shifted, 4.0, row)
        want.append(shifted)
    kernels.push_history(T, Y, A, D, 4.0, y1, a1, d1)
    np.testing.assert_array_equal(T, times)
    for got, expected in zip((Y, A, D), want, strict=True):
        np.testing.assert_array_equal(got, expected)
    kernels.push_history(T, Y, A, np.zeros((3, 0)), 5.0, y1, a1, np.zeros(0))  # no prescribed motors: no drive torques
    assert T[0] == 5.0


def test_lagrange_weights_interpolate_the_history():
    """The weights of m nodes reproduce every polynomial of degree m - 1 at t and sum to one."""
    T, t = np.array([0.7, 0.4, 0.25, 0.1]), 0.55
    w = np.empty(4)
    for m in (1, 2, 3, 4):
        kernels.lagrange_weights(t, T, m, w)
        coefficients = [1.0, 1.0, -3.0, 2.0][-m:]  # t^3 + t^2 - 3 t + 2, its last m terms
        assert w[:m] @ np.polyval(coefficients, T[:m]) == pytest.approx(np.polyval(coefficients, t), rel=1e-14)
        assert np.sum(w[:m]) == pytest.approx(1.0, rel=1e-14)


def test_record_sample_copies_a_finite_sample_and_refuses_a_bad_one():
    rng = np.random.default_rng(5)
    Q, V, A, Z, U = np.zeros((3, 4)), np.zeros((3, 4)), np.zeros((3, 4)), np.zeros((3, 2)), np.zeros((3, 2))
    q, v, a, z = rng.normal(size=4), rng.normal(size=4), rng.normal(size=4), rng.normal(size=2)
    U[1] = rng.normal(size=2)
    assert kernels.record_sample(1, q, v, z, a, Q, V, Z, U, A, 1e5) == 0
    for got, want in ((Q, q), (V, v), (Z, z), (A, a)):
        np.testing.assert_array_equal(got[1], want)
        assert not np.any(got[[0, 2]])
    U[2] = 1.0
    for bad in (q, v, z, U[2], a):
        saved = bad[0]
        bad[0] = np.nan
        assert kernels.record_sample(2, q, v, z, a, Q, V, Z, U, A, 1e5) == kernels.NON_FINITE
        bad[0] = saved
    v[1] = -2e5
    assert kernels.record_sample(2, q, v, z, a, Q, V, Z, U, A, 1e5) == kernels.RUNAWAY
    assert not np.any(Q[2]) and not np.any(V[2]) and not np.any(A[2])  # nothing written
