"""Compiled planar kinematics of ``sensors.planar_signals`` (part of the results stage).

One pass over the joints per sample: as numpy array operations over (K, nv) the same sums
cost about three times as long (measured on the 2 x 99 arm), most of it in temporaries.
Imported by ``sensors`` only when signals are computed, so that reading a run needs no numba.
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def planar_signals(q, v, a, angle, offset, hubs, end_joints, end_offsets, deflection, acceleration):
    """Fill ``deflection`` (K, N) and ``acceleration`` (K, 2) of samples q, v, a (K, nv); see
    ``sensors.planar_signals`` for the formulas and ``sensors.PlanarChain`` for the chain's arrays."""
    k = q.shape[0]
    n_ends = end_joints.shape[0]
    last = end_joints[n_ends - 1]
    ox = offset[:, 0]
    oy = offset[:, 1]
    origin_x = ox.copy()  # joint origins of one sample
    origin_y = oy.copy()
    cos_phi = ox.copy()  # body angles' cosines and sines of one sample
    sin_phi = ox.copy()
    for s in range(k):
        phi = 0.0
        w = 0.0
        dw = 0.0
        c = 1.0
        sn = 0.0
        px = 0.0
        py = 0.0
        ax = 0.0
        ay = 0.0
        for j in range(last + 1):
            # segment j, from joint j - 1's origin to joint j's, turns with body j - 1 (the base for j = 0)
            if j == 0:
                rx = ox[0]
                ry = oy[0]
            else:
                rx = c * ox[j] - sn * oy[j]
                ry = sn * ox[j] + c * oy[j]
                ax += -dw * ry - w * w * rx
                ay += dw * rx - w * w * ry
            px += rx
            py += ry
            origin_x[j] = px
            origin_y[j] = py
            phi += q[s, j] + angle[j]
            w += v[s, j]
            dw += a[s, j]
            c = math.cos(phi)
            sn = math.sin(phi)
            cos_phi[j] = c
            sin_phi[j] = sn
        for i in range(n_ends):
            e = end_joints[i]
            h = hubs[i]
            ex = cos_phi[e] * end_offsets[i, 0] - sin_phi[e] * end_offsets[i, 1]
            ey = sin_phi[e] * end_offsets[i, 0] + cos_phi[e] * end_offsets[i, 1]
            dx = origin_x[e] + ex - origin_x[h]
            dy = origin_y[e] + ey - origin_y[h]
            deflection[s, i] = cos_phi[h] * dy - sin_phi[h] * dx
            if i == n_ends - 1:  # the tip: its frame's own segment turns with body ``last``
                ax += -dw * ey - w * w * ex
                ay += dw * ex - w * w * ey
        acceleration[s, 0] = ax
        acceleration[s, 1] = ay
