"""Controllers: u = controller(t, q, v), commanded motor torques (fourth stage).

Feedforward tables, and (control issue) PD feedback and their sums.  Each is a
small frozen object with one call signature, returning a new array.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True, eq=False)
class TorqueTable:
    """Open-loop motor torques from a table, linearly interpolated, zero outside its range."""

    t: np.ndarray  # (K,), s, strictly increasing
    tau: np.ndarray  # (K, N), N m

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        tau = np.asarray(self.tau, dtype=float)
        if tau.ndim == 1:
            tau = tau[:, None]
        if t.ndim != 1 or tau.shape[0] != t.shape[0] or t.size < 2:
            raise ValueError(f"torque table needs t (K,) and tau (K, N) with K >= 2, got {t.shape} and {tau.shape}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(tau))):
            raise ValueError("torque table holds non-finite values")
        if np.any(np.diff(t) <= 0):
            raise ValueError("torque table times must be strictly increasing")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "tau", tau)

    @property
    def n_motors(self) -> int:
        return self.tau.shape[1]

    def __call__(self, t: float, q=None, v=None) -> np.ndarray:
        if t < self.t[0] or t > self.t[-1]:
            return np.zeros(self.n_motors)
        k = min(int(np.searchsorted(self.t, t, side="right")) - 1, len(self.t) - 2)
        w = (t - self.t[k]) / (self.t[k + 1] - self.t[k])
        return (1.0 - w) * self.tau[k] + w * self.tau[k + 1]

    @classmethod
    def from_csv(cls, path: str | Path) -> "TorqueTable":
        """Read a CSV with header ``t,tau_1,...,tau_N``."""
        path = Path(path)
        try:
            lines = path.read_text().splitlines()
        except OSError as e:
            raise ValueError(f"cannot read torque table {path}: {e.strerror}") from e
        if not lines:
            raise ValueError(f"torque table {path} is empty")
        header = [h.strip() for h in lines[0].split(",")]
        n = len(header) - 1
        if n < 1 or header != ["t"] + [f"tau_{i}" for i in range(1, n + 1)]:
            raise ValueError(f"torque table {path}: header must be t,tau_1,...,tau_N, got {lines[0]!r}")
        try:
            data = np.array([[float(x) for x in ln.split(",")] for ln in lines[1:] if ln.strip()])
        except ValueError as e:
            raise ValueError(f"torque table {path}: {e}") from e
        if data.ndim != 2 or data.shape[1] != n + 1:
            raise ValueError(f"torque table {path}: every row needs {n + 1} values")
        try:
            return cls(data[:, 0], data[:, 1:])
        except ValueError as e:
            raise ValueError(f"torque table {path}: {e}") from e

    def to_csv(self, path: str | Path) -> None:
        header = ",".join(["t"] + [f"tau_{i}" for i in range(1, self.n_motors + 1)])
        np.savetxt(path, np.column_stack([self.t, self.tau]), delimiter=",", header=header, comments="", fmt="%.17g")
