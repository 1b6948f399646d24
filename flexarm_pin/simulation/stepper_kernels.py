"""Compiled per-step vector math of the IMEX-BDF stepper (``stepper.ImexBdf``).

The stepper's cost is one Pinocchio ABA plus this arithmetic on vectors of
size nv; as ~40 separate numpy calls the latter cost about as much as the ABA
itself, so it is fused here with numba (compiled once, cached on disk).  The
formulas are those of the ``stepper`` module docstring; ``tests/test_integrate.py``
checks the fast path against scipy's Radau on the plain dynamics.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def lagrange_weights(t, T, m, out):
    """out[:m] = weights of the polynomial through (T[0..m-1], .) evaluated at t: the extrapolation of a
    step (``predict``), its error estimate (``correct``) and the output samples (``ImexBdf.sample``)."""
    for j in range(m):
        x = 1.0
        for i in range(m):
            if i != j:
                x *= (t - T[i]) / (T[j] - T[i])
        out[j] = x


@njit(cache=True)
def predict(T, Y, k, t1, yb, yh):
    """Variable-step BDF-k on (t1, T[:k]): y1 = ybar + g f(y1); fills ybar (yb) and the
    extrapolation yhat (yh) of the last k states to t1; returns g.

    From the derivative at t1 of the Lagrange polynomial through (t1, T[:k]) (newest first).
    """
    alpha0 = 0.0
    for i in range(k):
        alpha0 += 1.0 / (t1 - T[i])
    wb = np.empty(k)
    wh = np.empty(k)
    for j in range(k):
        num = 1.0
        den = T[j] - t1
        for i in range(k):
            if i != j:
                num *= t1 - T[i]
                den *= T[j] - T[i]
        wb[j] = -num / den / alpha0
    lagrange_weights(t1, T, k, wh)
    for i in range(Y.shape[1]):
        sb = 0.0
        sh = 0.0
        for j in range(k):
            sb += wb[j] * Y[j, i]
            sh += wh[j] * Y[j, i]
        yb[i] = sb
        yh[i] = sh
    return 1.0 / alpha0


@njit(cache=True)
def stiff_terms(
    yh, yb, g, kappa, damping, motor, u, kp, kd, friction, cogging_amp, cogging_poles, cogging_coef, rhs, diag, z10, sigma
):
    """Right-hand side and armature of (M + D) a1 = rhs - nle (module docstring of ``stepper``).

    ``u`` (N,) is the controller's output at yhat and ``kp``, ``kd`` (N,) its declared
    linear feedback (du/dtheta = -kp, du/ddtheta = -kd, zeros if none), linearized
    about yhat like the springs.  ``friction`` is empty when friction is off, else
    (k_f, tau_S, tau_C, nu_s); ``cogging_coef`` is empty when cogging is off.  Fills rhs,
    diag (nv,) and the friction prediction tau_f1 = z10 + sigma * a1[motor].
    """
    nv = kappa.shape[0]
    for i in range(nv):
        c = math.cos(yh[i])
        vb = yb[nv + i]
        rhs[i] = -kappa[i] * (math.sin(yh[i]) + c * (yb[i] + g * vb - yh[i])) - damping[i] * vb
        diag[i] = g * g * kappa[i] * max(c, 0.0) + g * damping[i]
    for m in range(motor.shape[0]):
        j = motor[m]
        # u(y1) = u(yhat) - kp (theta1 - thetahat) - kd (w1 - what), theta1 = qbar + g vbar + g^2 a1
        tau = u[m] - kp[m] * (yb[j] + g * yb[nv + j] - yh[j]) - kd[m] * (yb[nv + j] - yh[nv + j])
        diag[j] += g * g * kp[m] + g * kd[m]
        if cogging_coef.shape[0] > 0:
            th = yh[j]
            s = 0.0
            for n in range(cogging_coef.shape[0]):
                s += cogging_coef[n] * math.sin(cogging_poles * (n + 1) * th)
            tau += cogging_amp * s
        if friction.shape[0] > 0:
            kf, ts, tc, nu = friction[0], friction[1], friction[2], friction[3]
            w = yh[nv + j]
            wb = yb[nv + j]
            zh = yh[2 * nv + m]
            zb = yb[2 * nv + m]
            r = w / nu
            e = math.exp(-r * r) if abs(r) < 30.0 else 0.0
            lim = tc + (ts - tc) * e
            dlim = -2.0 * (ts - tc) * w / (nu * nu) * e
            sgn = 0.0 if w == 0.0 else math.copysign(1.0, w)
            rate = kf * (w - abs(w) * zh / lim)
            g_z = -kf * abs(w) / lim
            # the negative (Stribeck) part of d rate/d w stays explicit: implicit, it would make D indefinite
            g_w = max(kf * (1.0 - sgn * zh / lim + abs(w) * zh * dlim / (lim * lim)), 0.0)
            den = 1.0 - g * g_z
            z10[m] = (zb + g * (rate - g_z * zh + g_w * (wb - w))) / den
            sigma[m] = g * g * g_w / den
            tau -= z10[m]
            diag[j] += sigma[m]
        rhs[j] += tau


@njit(cache=True)
def correct(yb, a, g, motor, z10, sigma, friction_on, T, Y, m, t1, weights, h, friction_weight):
    """y1 from the accelerations a1 (v1 = vbar + g a1, q1 = qbar + g v1, tau_f1), in place in yb;
    returns sum_j w_j (|d_q| + h |d_v|)_j + friction_weight sum_i |d_tau_f|_i with
    d = y1 - (extrapolation of the last m states to t1), 0 if m == 0.

    The sum bounds the tip's deviation, m: w_j is joint j's lever arm to the tip, so a
    position error moves the tip by at most w_j |d_q|, a rate error w_j h |d_v| within the step
    (valid for chains that are not planar too); a friction-state error (eq. 14) moves the later
    tip by friction_weight (m per N m, measured) when the motor sticks and slips.  Times its
    error constant it is Milne's estimate of the local error.
    """
    nv = a.shape[0]
    for i in range(nv):
        yb[nv + i] += g * a[i]
        yb[i] += g * yb[nv + i]
    if friction_on:
        for j in range(motor.shape[0]):
            yb[2 * nv + j] = z10[j] + sigma[j] * a[motor[j]]
    if m == 0:
        return 0.0
    we = np.empty(m)
    lagrange_weights(t1, T, m, we)
    s = 0.0
    for i in range(nv):
        dq = yb[i]
        dv = yb[nv + i]
        for j in range(m):
            dq -= we[j] * Y[j, i]
            dv -= we[j] * Y[j, nv + i]
        s += weights[i] * (abs(dq) + h * abs(dv))
    if friction_on:
        for i in range(motor.shape[0]):
            dz = yb[2 * nv + i]
            for j in range(m):
                dz -= we[j] * Y[j, 2 * nv + i]
            s += friction_weight * abs(dz)
    return s


@njit(cache=True)
def push(T, Y, t1, y1):
    """Shift the history (newest first) by one and put (t1, y1) in front."""
    for j in range(T.shape[0] - 1, 0, -1):
        T[j] = T[j - 1]
        for i in range(Y.shape[1]):
            Y[j, i] = Y[j - 1, i]
    T[0] = t1
    for i in range(Y.shape[1]):
        Y[0, i] = y1[i]


@njit(cache=True)
def push_history(T, Y, A, D, t1, y1, a1, drive1):
    """``push`` of (t1, y1) onto (T, Y), a1 onto the accelerations A and drive1 onto the drive torques D
    (rows as T), in one call: what ``ImexBdf.accept`` does per accepted step."""
    for j in range(T.shape[0] - 1, 0, -1):
        T[j] = T[j - 1]
        for i in range(Y.shape[1]):
            Y[j, i] = Y[j - 1, i]
        for i in range(A.shape[1]):
            A[j, i] = A[j - 1, i]
        for i in range(D.shape[1]):
            D[j, i] = D[j - 1, i]
    T[0] = t1
    for i in range(Y.shape[1]):
        Y[0, i] = y1[i]
    for i in range(A.shape[1]):
        A[0, i] = a1[i]
    for i in range(D.shape[1]):
        D[0, i] = drive1[i]


NON_FINITE, RUNAWAY = 1, 2  # what ``record_sample`` finds wrong with a sample


@njit(cache=True)
def _finite(x):
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            return False
    return True


@njit(cache=True)
def record_sample(k, q, v, z, a, Q, V, Z, U, A, max_rate):
    """Row k of Q, V, Z, A := q, v, z, a and 0 (row k of U holds the sample's input already); or,
    writing nothing, NON_FINITE if q, v, z, U[k] or a is not finite, else RUNAWAY if a rate |v_i|
    exceeds max_rate."""
    if not (_finite(v) and _finite(q) and _finite(z) and _finite(U[k]) and _finite(a)):
        return NON_FINITE
    for i in range(v.shape[0]):
        if abs(v[i]) > max_rate:
            return RUNAWAY
    Q[k] = q
    V[k] = v
    Z[k] = z
    A[k] = a
    return 0


def friction_vector(friction) -> np.ndarray:
    """FrictionParams (or None) as the kernel's float array."""
    if friction is None:
        return np.zeros(0)
    return np.array([friction.stiffness, friction.static_torque, friction.coulomb_torque, friction.stribeck_velocity])
