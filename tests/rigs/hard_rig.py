"""A synthetic rig built to be hard to identify, made without the package (numpy and scipy only).

A two-link planar Hencky bar chain (rigid rods, lumped masses at the rod ends, rotational springs
and dampers at the pseudo-joints), a heavy body bolted to link 1's end (the elbow's motor stage:
a mass and an inertia turning with link 1's last rod), a compliant drive at both motors (the
rotor, with the hub inertia, behind a torsional spring and damper to the link's first rod) and
a 0.4 degree base tilt (the in-plane component of gravity).  Its own equations of motion
(Lagrange over the point masses, absolute rod angles), integrated with scipy's Radau at tight
tolerances, closed loop: a PD on the motor angles tracks a smooth multi-sine.  Its strain-gauge
signals (the root bending moments) pass a 2 Hz second-order analogue low-pass (``scipy.signal.lsim``
of the continuous transfer function on a 1 kHz grid) and get AR(1) noise (phi = 0.9), seeded.

The lumped model is the one docs/model.md (MODEL.md) pins down, written out independently here:

* link i of length l_i, n_i rods of eta_i = l_i / n_i; node masses m_i / n_i inside, m_i / (2 n_i)
  at the link's two ends; hub mass m_h at a link's start node; rods have no inertia of their own;
* bodies, base to tip: rotor 1, rods 1..n_1 of link 1, rotor 2, rods 1..n_2 of link 2; every body
  turns on one joint, so the absolute angles are the cumulative sums of the joint angles
  (Phi = cumsum(q)); joints: the motor (rotor angle relative to its parent), the drive (rod 1
  relative to the rotor), the pseudo-joints (rod k + 1 relative to rod k);
* springs: every spring joint gives -k sin(phi) (kappa = EI / eta at a pseudo-joint, the drive
  stiffness at a drive joint); dampers -c dphi/dt; the motor torque acts on the motor joint;
* rotor inertia J_h on the rotor; the elbow body's inertia on link 1's last rod, its mass at the
  elbow node (with hub 2's mass and both links' end-node shares); the payload at the tip node,
  its inertia on the last rod; gravity (g_x, g_y) in the plane of motion;
* the root moment of link i (what its strain gauge reads, N m): the first two pseudo-joint
  moments kappa sin(phi) extrapolated linearly to the hub, 2 M_1 - M_2.

    python tests/rigs/hard_rig.py -o DIR [--duration 60] [--seed 7]

writes ``DIR/record.csv`` (columns t, theta_1, theta_2, tau_1, tau_2, root_moment_1,
root_moment_2; docs/formats.md, "Measured records") and ``DIR/truth.json`` (the true values,
the arm in the arm-file keys, the noise levels).
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from scipy import optimize, signal
from scipy.integrate import solve_ivp

STANDARD_GRAVITY = 9.80665  # m/s^2
RTOL = 1e-10  # Radau's relative tolerance
ATOL = 1e-12  # Radau's absolute tolerance (rad, rad/s)
FINE_HZ = 1000.0  # the grid the analogue filter runs on
PHI = 0.9  # AR(1) coefficient of the gauge noise


@dataclass(frozen=True)
class Link:
    length: float = 0.5  # m
    segments: int = 8
    mass: float = 0.3925  # kg
    EI: float = 6.66  # N m^2
    damping: float = 0.05  # N m s, per pseudo-joint
    hub_mass: float = 1.0  # kg, at the link's start node
    hub_inertia: float = 0.1  # kg m^2, on the rotor
    drive_stiffness: float = 1500.0  # N m/rad
    drive_damping: float = 0.5  # N m s/rad


@dataclass(frozen=True)
class Rig:
    links: tuple[Link, Link] = (
        Link(EI=6.66, drive_stiffness=1500.0, drive_damping=0.5),
        Link(EI=4.0, drive_stiffness=800.0, drive_damping=0.3, hub_inertia=0.05),
    )
    elbow_mass: float = 2.0  # kg, the body bolted to link 1's end
    elbow_inertia: float = 0.02  # kg m^2, about its centre (the elbow node), turns with link 1's last rod
    payload_mass: float = 0.1  # kg
    payload_inertia: float = 0.005  # kg m^2
    tilt_deg: float = 0.4  # the base's tilt from horizontal
    tilt_direction: float = -1.2  # rad, direction of the in-plane gravity from +x
    kp: tuple[float, float] = (60.0, 25.0)  # N m/rad, PD on the motor angles
    kd: tuple[float, float] = (6.0, 2.5)  # N m s/rad
    amplitudes: tuple[float, ...] = (0.3, 0.2, 0.1, 0.05)  # rad, of the reference's sines
    frequencies: tuple[float, ...] = (0.13, 0.31, 0.57, 1.1)  # Hz
    ramp_s: float = 2.0  # s, smooth start of the reference (at rest before)
    filter_hz: float = 2.0  # the gauges' second-order low-pass (Butterworth)
    noise_fraction: float = 0.01  # gauge noise standard deviation over the filtered signal's RMS
    rate_hz: float = 100.0  # the record's sampling
    encoder_step: float = 0.0  # rad, motor angle quantization (0: none)
    phases: tuple[tuple[float, ...], tuple[float, ...]] = field(default=((0.0, 1.3, 2.1, 0.4), (0.7, 2.9, 0.2, 1.7)))

    @property
    def gravity(self) -> tuple[float, float]:
        g = STANDARD_GRAVITY * math.sin(math.radians(self.tilt_deg))
        return (g * math.cos(self.tilt_direction), g * math.sin(self.tilt_direction))


class Chain:
    """The rig's bodies and joints, and its equations of motion M(q) a = f(q, v, u)."""

    def __init__(self, rig: Rig) -> None:
        self.rig = rig
        eta, inertia, kinds, k, c = [], [], [], [], []
        # point masses: (mass, body index it sits at the end of); bodies: rotor 1, rods 1.., rotor 2, rods 2..
        points: list[tuple[float, int]] = []
        body = 0
        for i, link in enumerate(rig.links):
            n, e = link.segments, link.length / link.segments
            eta.append(0.0)  # the rotor: no length, its masses sit on the axis
            inertia.append(link.hub_inertia)
            kinds.append("motor")
            k.append(0.0)
            c.append(0.0)
            body += 1
            for r in range(1, n + 1):
                eta.append(e)
                inertia.append(0.0)
                kinds.append("drive" if r == 1 else "pseudo")
                k.append(link.drive_stiffness if r == 1 else link.EI / e)
                c.append(link.drive_damping if r == 1 else link.damping)
                node = link.mass / n if r < n else link.mass / (2 * n)
                points.append((node, body))
                body += 1
            last = body - 1
            if i == 0:  # the elbow: hub 2, link 2's start node, the bolted body; the body's inertia on the last rod
                nxt = rig.links[1]
                points.append((nxt.hub_mass + nxt.mass / (2 * nxt.segments) + rig.elbow_mass, last))
                inertia[last] += rig.elbow_inertia
            else:
                points.append((rig.payload_mass, last))
                inertia[last] += rig.payload_inertia
        nb = len(eta)
        self.nb = nb
        self.eta = np.array(eta)
        self.k = np.array(k)
        self.c = np.array(c)
        self.kinds = kinds
        self.motors = [j for j, kind in enumerate(kinds) if kind == "motor"]
        # lever[m, b]: the length of body b in the position of mass m (eta_b for b at or before m's body)
        lever = np.zeros((len(points), nb))
        for m, (_, b) in enumerate(points):
            lever[m, : b + 1] = self.eta[: b + 1]
        mass = np.array([p[0] for p in points])
        self.G = lever.T @ (mass[:, None] * lever)  # sum_m m l_ma l_mb
        self.s = lever.T @ mass  # sum_m m l_ma
        self.J = np.array(inertia)
        self.L = np.tril(np.ones((nb, nb)))  # Phi = L q
        self.diagonal = np.diag_indices(nb)
        self.g = np.array(rig.gravity)
        self.kp, self.kd = np.array(rig.kp), np.array(rig.kd)
        self.first_springs = []
        start = 0
        for link in rig.links:
            self.first_springs.append((start + 2, start + 3))  # the first two pseudo-joints of the link
            start += link.segments + 1

    def joint_torques(self, q: np.ndarray, v: np.ndarray, u: np.ndarray) -> np.ndarray:
        tau = -self.k * np.sin(q) - self.c * v
        tau[self.motors] += u
        return tau

    def accelerations(self, q: np.ndarray, v: np.ndarray, u: np.ndarray) -> np.ndarray:
        phi, w = np.cumsum(q), np.cumsum(v)  # L q, L v
        d = phi[:, None] - phi[None, :]
        H = self.G * np.cos(d)
        H[self.diagonal] += self.J
        coriolis = (self.G * np.sin(d)) @ (w**2)
        gravity = self.s * (-self.g[0] * np.sin(phi) + self.g[1] * np.cos(phi))
        M = self.L.T @ H @ self.L
        f = np.cumsum((gravity - coriolis)[::-1])[::-1] + self.joint_torques(q, v, u)  # L^T (...) + joint torques
        return np.linalg.solve(M, f)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        phi = self.L @ q
        return self.L.T @ (self.G * np.cos(phi[:, None] - phi[None, :]) + np.diag(self.J)) @ self.L

    def force_jacobians(self, q: np.ndarray, *, pd: bool) -> tuple[np.ndarray, np.ndarray]:
        """d f / d q and d f / d v of the springs, dampers, gravity and the PD (if ``pd``), (nb, nb)."""
        phi = self.L @ q
        dg = self.s * (-self.g[0] * np.cos(phi) - self.g[1] * np.sin(phi))
        df_dq = self.L.T @ (dg[:, None] * self.L) - np.diag(self.k * np.cos(q))
        df_dv = -np.diag(self.c)
        for j, kp, kd in zip(self.motors, self.rig.kp, self.rig.kd, strict=True) if pd else ():
            df_dq[j, j] -= kp
            df_dv[j, j] -= kd
        return df_dq, df_dv

    def static_forces(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        phi = self.L @ q
        gravity = self.s * (-self.g[0] * np.sin(phi) + self.g[1] * np.cos(phi))
        return self.L.T @ gravity + self.joint_torques(q, np.zeros_like(q), u)

    def root_moments(self, q: np.ndarray) -> np.ndarray:
        """(K, 2) N m, 2 M_1 - M_2 of each link's first two pseudo-joints."""
        q = np.atleast_2d(q)
        out = []
        for a, b in self.first_springs:
            out.append(2 * self.k[a] * np.sin(q[:, a]) - self.k[b] * np.sin(q[:, b]))
        return np.column_stack(out)


def reference(rig: Rig, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """The PD's reference motor angles and rates, (..., 2): multi-sines times a C2 ramp from rest."""
    if isinstance(t, float):  # the integrator's calls: plain floats, no array overhead
        return _reference_scalar(rig, t)
    t = np.asarray(t, dtype=float)[..., None, None]
    s = np.clip(t / rig.ramp_s, 0.0, 1.0)
    ramp = s**3 * (10 - 15 * s + 6 * s**2)
    dramp = np.where((s > 0) & (s < 1), 30 * s**2 * (1 - s) ** 2 / rig.ramp_s, 0.0)
    a = np.asarray(rig.amplitudes)
    w = 2 * math.pi * np.asarray(rig.frequencies)
    p = np.asarray(rig.phases)  # (2, n_sines)
    y = (a * (np.sin(w * t + p) - np.sin(p))).sum(axis=-1, keepdims=True)  # zero at t = 0
    dy = (a * w * np.cos(w * t + p)).sum(axis=-1, keepdims=True)
    return (ramp * y)[..., 0], (dramp * y + ramp * dy)[..., 0]


def _reference_scalar(rig: Rig, t: float) -> tuple[np.ndarray, np.ndarray]:
    s = min(max(t / rig.ramp_s, 0.0), 1.0)
    ramp = s**3 * (10 - 15 * s + 6 * s**2)
    dramp = 30 * s**2 * (1 - s) ** 2 / rig.ramp_s if 0 < s < 1 else 0.0
    theta, rate = [], []
    for phases in rig.phases:
        y = dy = 0.0
        for a, f, p in zip(rig.amplitudes, rig.frequencies, phases, strict=True):
            w = 2 * math.pi * f
            y += a * (math.sin(w * t + p) - math.sin(p))
            dy += a * w * math.cos(w * t + p)
        theta.append(ramp * y)
        rate.append(dramp * y + ramp * dy)
    return np.array(theta), np.array(rate)


def pd_torque(rig: Rig, chain: Chain, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    ref, dref = reference(rig, t)
    m = chain.motors
    return chain.kp * (ref - q[m]) + chain.kd * (dref - v[m])


def equilibrium(chain: Chain, torque) -> np.ndarray:
    """The static configuration (nb,) at t = 0 under gravity, with the given torque law u(q)."""
    q = optimize.fsolve(lambda q: chain.static_forces(q, torque(q)), np.zeros(chain.nb), xtol=1e-14)
    residual = np.max(np.abs(chain.static_forces(q, torque(q))))
    if residual > 1e-10:
        raise RuntimeError(f"no static equilibrium found (residual {residual:.3g} N m)")
    return q


def integrate(chain: Chain, torque, q0: np.ndarray, times: np.ndarray, *, pd: bool) -> tuple[np.ndarray, np.ndarray]:
    """Radau from (q0, 0) under u = torque(t, q, v) (the rig's PD: ``pd``): q and v at ``times`` (K, nb)."""
    nb = chain.nb

    def rhs(t, y):
        q, v = y[:nb], y[nb:]
        return np.concatenate([v, chain.accelerations(q, v, torque(t, q, v))])

    def jac(t, y):
        # Newton's matrix only (the solution's accuracy is Radau's tolerances): the springs, dampers,
        # gravity and PD exactly, the derivatives of M(q) and of the velocity terms left out
        q = y[:nb]
        df_dq, df_dv = chain.force_jacobians(q, pd=pd)
        M = chain.mass_matrix(q)
        return np.block([[np.zeros((nb, nb)), np.eye(nb)], [np.linalg.solve(M, df_dq), np.linalg.solve(M, df_dv)]])

    sol = solve_ivp(rhs, (times[0], times[-1]), np.concatenate([q0, np.zeros(nb)]), method="Radau",
                    t_eval=times, rtol=RTOL, atol=ATOL, jac=jac)  # fmt: skip
    if not sol.success:
        raise RuntimeError(f"the rig's integration failed: {sol.message}")
    return sol.y[:nb].T, sol.y[nb:].T


def lowpass(rig: Rig, t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The analogue second-order Butterworth low-pass at rest at y[0] (steady before t = 0)."""
    wc = 2 * math.pi * rig.filter_hz
    tf = signal.lti([wc**2], [1.0, math.sqrt(2.0) * wc, wc**2])
    _, out, _ = signal.lsim(tf, y - y[0], t)
    return out + y[0]


def ar1_noise(rng: np.random.Generator, sd: float, k: int) -> np.ndarray:
    """Stationary AR(1) noise of standard deviation sd, coefficient PHI, k samples."""
    w = rng.normal(0.0, sd * math.sqrt(1 - PHI**2), size=k)
    e = np.empty(k)
    e[0] = rng.normal(0.0, sd)
    for i in range(1, k):
        e[i] = PHI * e[i - 1] + w[i]
    return e


def arm_table(rig: Rig) -> dict:
    """The rig in the package's arm-file keys (docs/formats.md), for configs that start from it."""
    links = []
    for i, link in enumerate(rig.links):
        d = {key: value for key, value in asdict(link).items()}
        if i == 0:
            d["end_body"] = {"mass": rig.elbow_mass, "inertia": rig.elbow_inertia}
        links.append(d)
    return {
        "links": links,
        "payload": {"mass": rig.payload_mass, "inertia": rig.payload_inertia},
        "gravity": list(rig.gravity),
    }


def generate(rig: Rig, *, duration: float, seed: int) -> tuple[list[str], np.ndarray, dict]:
    """The closed-loop record: header, rows (K, 7) at ``rig.rate_hz`` and the truth (a JSON-able dict)."""
    chain = Chain(rig)
    fine = np.arange(int(round(duration * FINE_HZ)) + 1) / FINE_HZ
    q0 = equilibrium(chain, lambda q: pd_torque(rig, chain, 0.0, q, np.zeros_like(q)))
    q, v = integrate(chain, lambda t, q, v: pd_torque(rig, chain, t, q, v), q0, fine, pd=True)
    u = np.array([pd_torque(rig, chain, t, qi, vi) for t, qi, vi in zip(fine, q, v, strict=True)])
    moments = chain.root_moments(q)
    filtered = np.column_stack([lowpass(rig, fine, moments[:, i]) for i in range(2)])
    step = int(round(FINE_HZ / rig.rate_hz))
    keep = slice(None, None, step)
    t = fine[keep]
    theta = q[keep][:, chain.motors]
    if rig.encoder_step > 0:
        theta = np.round(theta / rig.encoder_step) * rig.encoder_step
    rng = np.random.default_rng(seed)
    gauges, levels = [], {}
    for i in range(2):
        y = filtered[keep, i]
        sd = rig.noise_fraction * float(np.sqrt(np.mean(y**2)))
        levels[f"root_moment_{i + 1}"] = sd
        gauges.append(y + ar1_noise(rng, sd, y.size))
    rows = np.column_stack([t, theta, u[keep], *gauges])
    header = ["t", "theta_1", "theta_2", "tau_1", "tau_2", "root_moment_1", "root_moment_2"]
    tilt = math.radians(rig.tilt_deg)
    truth = {
        "arm": arm_table(rig),
        "values": {
            "arm.links[1].EI": rig.links[0].EI,
            "arm.links[2].EI": rig.links[1].EI,
            "arm.links[1].damping": rig.links[0].damping,
            "arm.links[2].damping": rig.links[1].damping,
            "arm.links[1].drive_stiffness": rig.links[0].drive_stiffness,
            "arm.links[2].drive_stiffness": rig.links[1].drive_stiffness,
            "arm.links[1].drive_damping": rig.links[0].drive_damping,
            "arm.links[2].drive_damping": rig.links[1].drive_damping,
            "arm.links[1].end_body.mass": rig.elbow_mass,
            "arm.links[1].end_body.inertia": rig.elbow_inertia,
            "arm.gravity.tilt": tilt,
            "arm.gravity.angle": rig.tilt_direction,
            "arm.gravity.magnitude": STANDARD_GRAVITY * math.sin(tilt),
        },
        "noise": levels,
        "noise_model": {"kind": "AR(1)", "phi": PHI, "fraction_of_rms": rig.noise_fraction},
        "filter": {"order": 2, "cutoff_hz": rig.filter_hz, "damping_ratio": 1 / math.sqrt(2)},
        "duration": duration,
        "seed": seed,
        "rate_hz": rig.rate_hz,
        "rig": asdict(rig),
    }
    return header, rows, truth


def write(folder: Path, header: list[str], rows: np.ndarray, truth: dict) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    lines = [",".join(header), *(",".join(repr(float(x)) for x in row) for row in rows)]
    (folder / "record.csv").write_text("\n".join(lines) + "\n")
    (folder / "truth.json").write_text(json.dumps(truth, indent=1) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--out", type=Path, required=True, help="folder for record.csv and truth.json")
    ap.add_argument("--duration", type=float, default=60.0, help="s (default 60)")
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args()
    write(args.out, *generate(Rig(), duration=args.duration, seed=args.seed))


if __name__ == "__main__":
    main()
