"""Helpers shared by the benchmarks: the benchmark motion, the Radau reference (cached), ABA timing.

Each benchmark script is ``argparse -> these helpers and flexarm_pin -> printed figures``; what
more than one of them builds or measures lives here, once.
"""

from __future__ import annotations

import hashlib
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin

import flexarm_pin
from flexarm_pin.control.controllers import TorqueTable
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.torques import Disturbances, spring_energy
from flexarm_pin.simulation.integrate import simulate
from flexarm_pin.simulation.reference import simulate_reference
from flexarm_pin.simulation.stepping import Adaptive
from flexarm_pin.validation import paper_linear_torques

CACHE = Path(__file__).resolve().parent / ".cache"  # gitignored: references that take minutes


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def paper_motion(arm: ArmModel, *, table_dt: float = 1e-4) -> tuple[TorqueTable, float]:
    """The benchmark motion: the rigid torques tau_0 of the paper's linear case, sampled every ``table_dt`` s,
    and its duration t_f + extension, s (``validation.paper_linear_torques``)."""
    return paper_linear_torques(arm, table_dt=table_dt)


def tips(arm: ArmModel, q: np.ndarray) -> np.ndarray:
    """Tip (last link end) positions along a trajectory, (K, 2), m."""
    return arm.ends_trajectory(q)[:, -1, :]


def total_energy(arm: ArmModel, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Kinetic plus elastic energy at every sample, (K,), J (finite inputs only)."""
    data = arm.create_data()
    ke = np.array([pin.computeKineticEnergy(arm.model, data, qk, vk) for qk, vk in zip(q, v, strict=True)])
    return ke + spring_energy(arm.stiffness, q)


def aba_seconds(arm: ArmModel, repeats: int = 300) -> float:
    """Wall time of one ``pin.aba`` on the arm, s (median of 5 batches of ``repeats``)."""
    rng = np.random.default_rng(1)
    q, v, tau = rng.normal(size=(3, arm.nv)) * 0.1
    data = arm.create_data()
    batches = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(repeats):
            pin.aba(arm.model, data, q, v, tau)
        batches.append((time.perf_counter() - t0) / repeats)
    return float(np.median(batches))


def _cached_path(prefix: str, arm: ArmModel, table, dist: Disturbances, settings: tuple, key: str | None, cache: Path | None):
    """Cache file of a reference run: a hash of the URDF, the disturbances, the settings, the package version and
    the input (``key`` naming it, else the torque table's samples); None without a cache."""
    h = hashlib.sha256()
    for part in (arm.urdf, repr(dist), repr(settings), flexarm_pin.__version__):
        h.update(part.encode())
    if key is not None:
        h.update(key.encode())
    else:
        h.update(np.ascontiguousarray(table.t).tobytes())
        h.update(np.ascontiguousarray(table.tau).tobytes())
    return None if cache is None else cache / f"{prefix}_{arm.nv}dof_{h.hexdigest()[:16]}.npz"


def _load(path: Path | None) -> dict | None:
    if path is None or not path.exists():
        return None
    with np.load(path) as f:
        out = {k: f[k] for k in f.files}
    log(f"reference: cached {path}")
    return out


def _save(path: Path | None, traj, **extra) -> dict:
    out = {"t": traj.t, "q": traj.q, "v": traj.v, "z": traj.z, "wall_s": np.array(traj.wall_time_s), **extra}
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, **out)
        log(f"reference: {traj.wall_time_s:.1f} s, saved {path}")
    return out


def radau_reference(
    arm: ArmModel,
    table: TorqueTable | Callable,
    dist: Disturbances,
    *,
    duration: float,
    output_dt: float,
    rtol: float = 1e-9,
    atol: float = 1e-9,
    cache: Path | None = CACHE,
    key: str | None = None,
    compute: bool = True,
) -> dict | None:
    """Radau reference samples (``t``, ``q``, ``v``, ``z``, ``wall_s``, ``nfev``) of ``simulate_reference``,
    cached as npz under a hash of its inputs (URDF, torque table or, for another controller, ``key``
    naming it, disturbances, tolerances, version); None if not cached and not ``compute``."""
    path = _cached_path("radau", arm, table, dist, (duration, output_dt, rtol, atol), key, cache)
    out = _load(path)
    if out is not None or not compute:
        return out
    log(f"reference: scipy Radau, rtol {rtol:g}, atol {atol:g}, {arm.nv} dof (minutes at 99 rods per link) ...")
    traj = simulate_reference(
        arm, duration=duration, controller=table, disturbances=dist, output_dt=output_dt, rtol=rtol, atol=atol
    )
    return _save(path, traj, nfev=np.array(traj.meta["nfev"]))


def fast_reference(
    arm: ArmModel,
    table: TorqueTable | Callable,
    dist: Disturbances,
    *,
    duration: float,
    output_dt: float,
    stepping: Adaptive,
    cache: Path | None = CACHE,
    key: str | None = None,
) -> dict:
    """Samples (``t``, ``q``, ``v``, ``z``, ``wall_s``, ``steps``) of the fast path ``simulate`` at a tight
    ``stepping``, cached like ``radau_reference`` (the cache key holds the stepping)."""
    path = _cached_path("fast", arm, table, dist, (duration, output_dt, stepping), key, cache)
    out = _load(path)
    if out is not None:
        return out
    log(f"reference: fast path at {stepping}, {arm.nv} dof ...")
    traj = simulate(arm, table, duration=duration, disturbances=dist, stepping=stepping, output_dt=output_dt)
    return _save(path, traj, steps=np.array(traj.n_steps))
