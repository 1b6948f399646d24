"""The paper's arm in MuJoCo: our URDF loaded by MuJoCo's parser, and a loop that drives it like
``flexarm_pin.simulation.integrate.simulate`` (torque table, friction, cogging, springs); see mujoco_compare.py."""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from common import tips, total_energy

from flexarm_pin.control.controllers import TorqueTable
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.simulation.integrate import MAX_RATE

INERTIA_FLOOR = 1e-14  # kg m^2, added to every principal inertia (MuJoCo needs them positive)
INTEGRATORS = ("euler", "implicit", "implicitfast", "rk4", "discrete")
MJ_NAMES = {
    "euler": "mjINT_EULER",
    "implicit": "mjINT_IMPLICIT",
    "implicitfast": "mjINT_IMPLICITFAST",
    "rk4": "mjINT_RK4",
    "discrete": "mjINT_DISCRETE",
}
COMPILER = '<mujoco><compiler angle="radian" fusestatic="false" discardvisual="true" balanceinertia="false"/></mujoco>'


def import_mujoco():
    try:
        import mujoco
    except ImportError:
        print(
            "mujoco_compare: MuJoCo is not installed; it is an optional benchmark dependency:\n"
            "    pip install 'flexarm-pin[bench]'      (or: pip install 'mujoco>=3')",
            file=sys.stderr,
        )
        return None
    return mujoco


# ----------------------------------------------------------------------------- MuJoCo model


def mujoco_xml(urdf: str) -> str:
    """Our URDF with a MuJoCo compiler element and positive principal inertias."""
    import re

    def bump(match):
        s = match.group(0)
        for k in ("ixx", "iyy", "izz"):
            s = re.sub(rf'{k}="([^"]+)"', lambda g, k=k: f'{k}="{float(g.group(1)) + INERTIA_FLOOR!r}"', s)
        return s

    text = re.sub(r"<inertia [^>]*/>", bump, urdf)
    i = text.index(">", text.index("<robot")) + 1
    return text[:i] + COMPILER + text[i:]


@dataclass
class Run:
    """One MuJoCo integration."""

    integrator: str
    dt: float
    kind: str  # "probe" (stability search, maybe shortened) or "full"
    sim_s: float = 0.0  # simulated time actually run, s
    stable: bool = False
    reason: str = ""
    steps: int = 0
    engine_s: float = 0.0  # wall time inside mj_step, minus callback time, s
    loop_s: float = 0.0  # wall time of the whole loop, s
    callback_s: float = 0.0  # wall time inside the Python passive callback, s
    err: float = math.nan  # largest tip error against the reference over the samples run, m
    q: np.ndarray | None = field(default=None, repr=False)

    @property
    def engine_per_sim_s(self) -> float:
        return self.engine_s / self.sim_s if self.sim_s else math.nan

    @property
    def loop_per_sim_s(self) -> float:
        return self.loop_s / self.sim_s if self.sim_s else math.nan

    @property
    def ms_per_step(self) -> float:
        return 1e3 * self.engine_s / self.steps if self.steps else math.nan


class MujocoArm:
    """The arm in MuJoCo plus the loop that drives it like ``flexarm_pin.simulation.integrate.simulate``."""

    def __init__(self, mujoco, arm: ArmModel, *, springs: str):
        self.mj = mujoco
        self.arm = arm
        self.springs = springs
        m = mujoco.MjModel.from_xml_string(mujoco_xml(arm.urdf))
        if m.nv != arm.nv or m.nq != arm.model.nq:
            raise RuntimeError(f"MuJoCo has {m.nv} dofs, Pinocchio {arm.nv}")
        # MuJoCo dof -> Pinocchio velocity index, by joint name
        perm = np.empty(m.nv, dtype=int)
        for j in range(m.njnt):
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
            if not arm.model.existJointName(name):
                raise RuntimeError(f"MuJoCo joint {name!r} is not in the Pinocchio model")
            perm[m.jnt_dofadr[j]] = arm.model.joints[arm.model.getJointId(name)].idx_v
        if sorted(perm) != list(range(m.nv)) or not np.all(m.jnt_qposadr == m.jnt_dofadr):
            raise RuntimeError("MuJoCo's joints do not map one to one onto Pinocchio's")
        self.perm = perm  # qpos = q_pin[perm]
        self.inv = np.argsort(perm)  # MuJoCo dof of each Pinocchio velocity index
        self.kappa = np.asarray(arm.stiffness)[perm]
        self.c = np.asarray(arm.damping)[perm]
        self.motor = [int(self.inv[i]) for i in arm.motor_v]
        m.jnt_limited[:] = 0
        m.dof_armature[:] = 0.0
        m.dof_frictionloss[:] = 0.0
        m.qpos_spring[:] = 0.0
        if springs == "native":
            m.jnt_stiffness[:] = self.kappa[m.jnt_dofadr]  # one dof per joint, checked above
            m.dof_damping[:] = self.c
        else:
            m.jnt_stiffness[:] = 0.0
            m.dof_damping[:] = 0.0
        m.opt.gravity[:] = 0.0
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
        self.m = m
        self.d = mujoco.MjData(m)
        self.spring_dofs = np.flatnonzero(self.kappa)
        self.kappa_s = self.kappa[self.spring_dofs]
        self._cb_time = 0.0

    def check(self, seed: int = 0, count: int = 3) -> dict:
        """Largest relative differences to Pinocchio at random states: M, bias forces, passive forces, link ends."""
        mj, m, d, arm = self.mj, self.m, self.d, self.arm
        rng = np.random.default_rng(seed)
        data = arm.create_data()
        worst = {"M": 0.0, "nle": 0.0, "passive": 0.0, "ends_m": 0.0}
        end_bodies = [mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, arm.model.frames[f].name) for f in arm.end_frames]
        for _ in range(count):
            q = rng.uniform(-0.3, 0.3, arm.nv)
            v = rng.normal(size=arm.nv)
            mj.mj_resetData(m, d)
            d.qpos[:] = q[self.perm]
            d.qvel[:] = v[self.perm]
            mj.mj_forward(m, d)
            M = np.zeros((m.nv, m.nv))
            mj.mj_fullM(m, d, M)
            Mp = pin.crba(arm.model, data, q)
            Mp = np.triu(Mp) + np.triu(Mp, 1).T
            Mp = Mp[np.ix_(self.perm, self.perm)]
            worst["M"] = max(worst["M"], np.abs(M - Mp).max() / np.abs(Mp).max())
            nle = pin.nle(arm.model, data, q, v)[self.perm]
            worst["nle"] = max(worst["nle"], np.abs(d.qfrc_bias - nle).max() / np.abs(nle).max())
            if self.springs == "native":
                lin = -self.kappa * q[self.perm] - self.c * v[self.perm]
                worst["passive"] = max(worst["passive"], np.abs(d.qfrc_passive - lin).max() / np.abs(lin).max())
            ends = arm.ends(q)
            if all(b >= 0 for b in end_bodies):
                ends_m = max(np.abs(d.xpos[b][:2] - e).max() for b, e in zip(end_bodies, ends, strict=True))
                worst["ends_m"] = max(worst["ends_m"], ends_m)
        mj.mj_resetData(m, d)
        return worst

    def _passive_callback(self, m, d):
        t0 = time.perf_counter()
        d.qfrc_passive[:] += -self.kappa * np.sin(d.qpos) - self.c * d.qvel
        self._cb_time += time.perf_counter() - t0

    def run(
        self,
        integrator: str,
        dt: float,
        *,
        table: TorqueTable,
        dist: Disturbances,
        times: np.ndarray,
        kind: str,
        ref_tip: np.ndarray,
        energy_bound: float,
        tip_bound: float,
        max_steps: int | None = None,
    ) -> Run:
        """Integrate from rest over ``times`` (output samples, s) with a fixed step dt (s)."""
        mj, m, d, arm = self.mj, self.m, self.d, self.arm
        m.opt.integrator = getattr(mj.mjtIntegrator, MJ_NAMES[integrator])
        m.opt.timestep = dt
        mj.mj_resetData(m, d)
        duration = float(times[-1])
        nsteps = math.ceil(duration / dt - 1e-9)
        if max_steps is not None and nsteps > max_steps:
            nsteps = max_steps
        t_end = nsteps * dt
        n_samples = int(np.searchsorted(times, t_end * (1 + 1e-12), side="right"))
        run = Run(integrator, dt, kind)
        # motor torque at every step's midpoint (zero outside the table, like TorqueTable)
        tm = (np.arange(nsteps) + 0.5) * dt
        u = np.column_stack([np.interp(tm, table.t, table.tau[:, i], left=0.0, right=0.0) for i in range(table.n_motors)])
        u = u.tolist()
        fr, cg = dist.friction, dist.cogging
        cog_terms = [] if cg is None else [(cg.amplitude * b, cg.poles * (k + 1)) for k, b in enumerate(cg.coefficients)]
        motor = self.motor
        nm = len(motor)
        z = [0.0] * nm
        qpos, qvel, qfrc = d.qpos, d.qvel, d.qfrc_applied
        sd, ks = self.spring_dofs, self.kappa_s
        correct = self.springs == "native"
        nv = arm.nv
        qs = np.empty((n_samples, nv))
        vs = np.empty((n_samples, nv))
        qs[0], vs[0] = 0.0, 0.0
        k = 1
        q0 = np.empty(nv)
        v0 = np.empty(nv)
        z0 = [0.0] * nm
        bad = int(mj.mjtWarning.mjWARN_BADQACC)
        step = mj.mj_step
        perf = time.perf_counter
        engine = 0.0
        reason = ""
        self._cb_time = 0.0
        if self.springs == "applied":
            mj.set_mjcb_passive(self._passive_callback)
        warnings: list[str] = []
        previous_warning = mj.get_mju_user_warning()
        mj.set_mju_user_warning(lambda msg: warnings.append(str(msg).strip()))  # we report divergence ourselves
        if fr is not None:
            kf, tc, ts_c, nu = fr.stiffness, fr.coulomb_torque, fr.static_torque - fr.coulomb_torque, fr.stribeck_velocity
        wall0 = perf()
        try:
            n = 0
            for n in range(nsteps):
                t1 = (n + 1) * dt
                sample_next = k < n_samples and times[k] <= t1 + 1e-9 * dt
                if sample_next:
                    q0[:] = qpos
                    v0[:] = qvel
                    z0[:] = z
                if correct:
                    qsd = qpos[sd]
                    qfrc[sd] = ks * (qsd - np.sin(qsd))
                un = u[n]
                for i in range(nm):
                    j = motor[i]
                    tau = un[i] - z[i]
                    if cog_terms:
                        th = qpos[j]
                        tau += sum(a * math.sin(p * th) for a, p in cog_terms)
                    qfrc[j] = tau
                t0 = perf()
                step(m, d)
                engine += perf() - t0
                if fr is not None:
                    for i in range(nm):
                        w = qvel[motor[i]]
                        x = w / nu
                        lim = tc + (ts_c * math.exp(-x * x) if abs(x) < 30.0 else 0.0)
                        z[i] = (z[i] + dt * kf * w) / (1.0 + dt * kf * abs(w) / lim)
                if sample_next:
                    t0s = n * dt
                    while k < n_samples and times[k] <= t1 + 1e-9 * dt:
                        s = min(max((times[k] - t0s) / dt, 0.0), 1.0)
                        s2, s3 = s * s, s * s * s
                        qs[k] = (
                            (2 * s3 - 3 * s2 + 1) * q0
                            + (s3 - 2 * s2 + s) * dt * v0
                            + (3 * s2 - 2 * s3) * qpos
                            + (s3 - s2) * dt * qvel
                        )
                        vs[k] = (6 * s2 - 6 * s) / dt * (q0 - qpos) + (3 * s2 - 4 * s + 1) * v0 + (3 * s2 - 2 * s) * qvel
                        k += 1
                    if not np.all(np.isfinite(qvel)) or np.abs(qvel).max() > MAX_RATE or d.warning[bad].number:
                        reason = f"diverged at t = {t1:.4g} s"
                        break
                elif (n & 255) == 0 and not np.abs(qvel).max() <= MAX_RATE:
                    reason = f"diverged at t = {t1:.4g} s"
                    break
        finally:
            if self.springs == "applied":
                mj.set_mjcb_passive(None)
            mj.set_mju_user_warning(previous_warning)
        run.loop_s = perf() - wall0
        run.callback_s = self._cb_time
        run.engine_s = engine - self._cb_time
        run.steps = n + 1
        run.sim_s = run.steps * dt
        if reason:
            run.reason = reason + (f" ({warnings[0]})" if warnings else "")
            return run
        q = np.empty((k, nv))
        q[:, self.perm] = qs[:k]
        v = np.empty((k, nv))
        v[:, self.perm] = vs[:k]
        e = total_energy(arm, q, v)
        if not np.all(np.isfinite(e)) or e.max() > energy_bound:
            run.reason = f"energy {np.nanmax(e):.3g} J above {energy_bound:.3g} J"
            return run
        run.err = float(np.linalg.norm(tips(arm, q) - ref_tip[:k], axis=1).max())
        if run.err > tip_bound:
            run.reason = f"bounded but the tip strays {run.err:.3g} m from the reference (> {tip_bound:g} m)"
            return run
        run.stable = True
        run.q = q
        return run


# ----------------------------------------------------------------------------- the study
