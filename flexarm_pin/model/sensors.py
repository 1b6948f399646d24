"""The signals a lab measures, computed from a run's samples (part of the results stage).

integrator -> (q, v, a) samples -> (this module) strain-gauge moments, deflections, tip accelerometer

* ``root_moment`` (K, N), N m: the bending moment M = EI kappa at the root of every
  flexible link, positive when the link bends to the left (counter-clockwise curvature).
  At rest it equals the moment about the root of every load outboard of it
  (sum of r x F).  From the chain's springs, whose torques kappa sin(phi) are the
  bending moments at their nodes: the clamp spring at the hub (``second_order``, exact
  at the root); in the ``paper`` layout the first spring sits one rod out, so the moments
  at nodes 1 and 2 are extrapolated linearly to the hub (exact for a tip load, off by
  about 2/n^2 of the root moment for self-weight).  NaN for a rigid link (no spring).
  A strain gauge on the surface at distance c from the neutral axis (c = thickness / 2)
  reads eps = -M c / EI on the link's left side and +M c / EI on its right side.
* ``deflection`` (K, N), m: each link end's offset from the straight line of its hub,
  in the frame of the link's hub body after its rotation (motor i's, or behind a compliant
  drive's spring ``ArmModel.hub_v``), positive to the left.
* ``tip_acceleration`` (K, 2), m/s^2: the tip frame's classical acceleration in the world frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from flexarm_pin.model.arm import ArmModel, root_moment_springs
from flexarm_pin.model.instruments import AXES, UNITS, MountedAccelerometer, MountedEncoder, MountedStrainGauge


def root_moment(arm: ArmModel, q: np.ndarray) -> np.ndarray:
    """Bending moment at the root of every link, (K, N), N m (module docstring); NaN without springs."""
    q = np.atleast_2d(q)
    out = np.full((q.shape[0], arm.n_motors), np.nan)
    for i, springs in enumerate(root_moment_springs(arm)):
        if springs:
            out[:, i] = sum(w * arm.stiffness[j] * np.sin(q[:, j]) for j, w in springs)
    return out


def kinematic_signals(
    arm: ArmModel, q: np.ndarray, v: np.ndarray, a: np.ndarray, data: pin.Data | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """``deflection`` (K, N), m, and ``tip_acceleration`` (K, 2), m/s^2, of samples q, v, a (K, nv).

    NaN for an arm without ``link{i}_end`` frames.  A serial chain of joints about z
    (every URDF of ``urdf``) takes the vectorized planar path (``planar_signals``, equal
    to ``pinocchio_signals`` to rounding, ~1e-15 of the signals' size); any other arm
    ``pinocchio_signals``, for which ``data`` is scratch space (``ArmModel.create_data``),
    a new one if omitted.
    """
    q, v, a = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, v, a))
    chain = planar_chain(arm)
    if chain is None:
        return pinocchio_signals(arm, q, v, a, data)
    return planar_signals(chain, q, v, a)


def pinocchio_signals(
    arm: ArmModel, q: np.ndarray, v: np.ndarray, a: np.ndarray, data: pin.Data | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """``kinematic_signals`` from Pinocchio's frame kinematics, one ``forwardKinematics`` per sample.

    The slow, obvious path the planar one is tested against, and the one of any arm that
    is not a planar chain; ``data`` as in ``kinematic_signals``.
    """
    q, v, a = (np.atleast_2d(x) for x in (q, v, a))
    k = q.shape[0]
    deflection = np.full((k, arm.n_motors), np.nan)
    acceleration = np.full((k, 2), np.nan)
    if not arm.end_frames:
        return deflection, acceleration
    model = arm.model
    data = arm.create_data() if data is None else data
    hubs = [next(j for j in range(1, model.njoints) if model.joints[j].idx_v == hv) for hv in arm.hub_v]
    frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    for s in range(k):
        pin.forwardKinematics(model, data, q[s], v[s], a[s])
        acceleration[s] = pin.getFrameClassicalAcceleration(model, data, arm.end_frames[-1], frame).linear[:2]
        for i, (hub, end) in enumerate(zip(hubs, arm.end_frames, strict=True)):
            placement = data.oMi[hub]
            offset = pin.updateFramePlacement(model, data, end).translation - placement.translation
            deflection[s, i] = (placement.rotation.T @ offset)[1]
    return deflection, acceleration


@dataclass(frozen=True)
class PlanarChain:
    """A serial chain of revolute-z joints in the x-y plane, as ``planar_signals`` needs it.

    Joint j (0-based, velocity index j) turns the body after it by q_j about z; its
    placement in the body before it is a turn by ``angle[j]`` and an offset ``offset[j]``.
    """

    angle: np.ndarray  # (nv,), rad, each joint placement's turn about z
    offset: np.ndarray  # (nv, 2), m, each joint placement's (x, y) in the body before it
    hubs: np.ndarray  # (N,), joint (velocity) index of each link's hub body (``ArmModel.hub_v``)
    end_joints: np.ndarray  # (N,), joint index of the body carrying each link{i}_end frame
    end_offsets: np.ndarray  # (N, 2), m, (x, y) of each link{i}_end frame in that body


def _turn_about_z(rotation: np.ndarray) -> float | None:
    """The angle of a rotation about z, rad; None for any other rotation."""
    (r00, _, r02), (r10, _, r12), (r20, r21, r22) = rotation.tolist()
    if r22 != 1.0 or r20 != 0.0 or r21 != 0.0 or r02 != 0.0 or r12 != 0.0:
        return None
    return math.atan2(r10, r00)


def planar_chain(arm: ArmModel) -> PlanarChain | None:
    """The arm as a ``PlanarChain``, or None: no ``link{i}_end`` frames, or not a serial chain of
    joints about z whose placements turn about z only (then ``pinocchio_signals`` applies)."""
    model = arm.model
    if not arm.end_frames or model.nq != model.nv or model.njoints != model.nv + 1:
        return None
    parents = list(model.parents)
    angle, offset = np.empty(model.nv), np.empty((model.nv, 2))
    for j, (joint, placement) in enumerate(zip(model.joints, model.jointPlacements, strict=True)):
        if j == 0:  # the universe
            continue
        if parents[j] != j - 1 or joint.idx_v != j - 1 or joint.shortname() != "JointModelRZ":
            return None
        turn = _turn_about_z(placement.rotation)
        if turn is None:
            return None
        angle[j - 1], offset[j - 1] = turn, placement.translation[:2]
    frames = [model.frames[f] for f in arm.end_frames]
    if any(f.parentJoint < 1 for f in frames):
        return None
    return PlanarChain(
        angle=angle,
        offset=offset,
        hubs=np.array(arm.hub_v, dtype=int),
        end_joints=np.array([f.parentJoint - 1 for f in frames], dtype=int),
        end_offsets=np.array([f.placement.translation[:2] for f in frames]),
    )


def planar_signals(chain: PlanarChain, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``kinematic_signals`` of a planar chain from the samples q, v, a (K, nv).

    Body j (after joint j) has the world angle phi_j = sum_{i <= j} (angle_i + q_i), rate
    omega_j = sum_{i <= j} v_i and angular acceleration alpha_j = sum_{i <= j} a_i.  The
    segment from joint j's origin to joint j + 1's is r = R(phi_j) offset_{j+1}, a vector
    turning with body j, so d^2 r/dt^2 = alpha_j (-r_y, r_x) - omega_j^2 r; the tip's
    acceleration is the sum of that over the segments from the base to the tip frame, and
    every origin the sum of the segments before it.  The deflection of link i is the y of
    (end_i - hub_i) in the frame of the hub's body (angle phi of its joint ``ArmModel.hub_v``).
    Compiled (``sensor_kernels``): one pass over the joints per sample.
    """
    from flexarm_pin.model import sensor_kernels  # numba, only where signals are computed

    q, v, a = (np.ascontiguousarray(x, dtype=float) for x in (q, v, a))
    deflection = np.empty((q.shape[0], chain.hubs.size))
    acceleration = np.empty((q.shape[0], 2))
    sensor_kernels.planar_signals(
        q, v, a, chain.angle, chain.offset, chain.hubs, chain.end_joints, chain.end_offsets, deflection, acceleration
    )
    return deflection, acceleration


def units(arm: ArmModel) -> dict[str, str]:
    """``meta["units"]`` entries of the arm's instruments: ``sensor_<name>`` -> unit."""
    kinds = {MountedAccelerometer: "accelerometer", MountedStrainGauge: "strain_gauge", MountedEncoder: "encoder"}
    return {f"sensor_{m.name}": UNITS[kinds[type(m)]] for m in arm.instruments}


def axes_labels(arm: ArmModel) -> dict[str, list[str]]:
    """The axes of each accelerometer, ``sensor_<name>`` -> ["x", "y"] (``meta["sensor_axes"]``)."""
    return {f"sensor_{m.name}": [AXES[a] for a in m.axes] for m in arm.instruments if isinstance(m, MountedAccelerometer)}


def instrument_signals(
    arm: ArmModel, q: np.ndarray, v: np.ndarray, a: np.ndarray, data: pin.Data | None = None
) -> dict[str, np.ndarray]:
    """Every instrument's reading of samples q, v, a (K, nv): name -> (K,) or (K, n_axes).

    Accelerometers by Pinocchio's kinematics, one ``forwardKinematics(q, v, a)`` per sample:
    the joint's spatial velocity and acceleration moved to the mounting point, plus the
    omega x v term (the classical acceleration), minus gravity, all in the rod's axes.
    """
    import pinocchio as pin

    q, v, a = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, v, a))
    out: dict[str, np.ndarray] = {}
    accelerometers = [m for m in arm.instruments if isinstance(m, MountedAccelerometer)]
    for m in arm.instruments:
        if isinstance(m, MountedStrainGauge):
            moment = sum((w * arm.stiffness[j] * np.sin(q[:, j]) for j, w in m.springs), np.zeros(q.shape[0]))
            out[m.name] = m.scale * moment
        elif isinstance(m, MountedEncoder):
            theta = q[:, m.v].copy()
            if m.counts_per_rev is not None:
                step = 2.0 * math.pi / m.counts_per_rev
                theta = np.floor(theta / step) * step
            out[m.name] = theta
    if accelerometers:
        model = arm.model
        data = arm.create_data() if data is None else data
        g = model.gravity.linear
        readings = {m.name: np.empty((q.shape[0], len(m.axes))) for m in accelerometers}
        for s in range(q.shape[0]):
            pin.forwardKinematics(model, data, q[s], v[s], a[s])
            for m in accelerometers:
                vp = m.placement.actInv(data.v[m.joint])
                ap = m.placement.actInv(data.a[m.joint])
                rotation = data.oMi[m.joint].rotation @ m.placement.rotation
                proper = ap.linear + np.cross(vp.angular, vp.linear) - rotation.T @ g
                readings[m.name][s] = proper[list(m.axes)]
        out.update(readings)
    return {m.name: out[m.name] for m in arm.instruments}
