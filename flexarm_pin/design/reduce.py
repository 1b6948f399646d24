"""Reduced linear models: modal truncation and balanced truncation, and their frequency-response error.

linearize -> (this module) small models -> LQG design (``lqg``)

Modal truncation works on the second-order structure of ``linearize``'s states
(q, v[, tau_f]): A's block dv'/dq = -M^-1 K has the mode shapes Phi as right
eigenvectors (eigenvalues -omega^2; zero for the rigid modes of free motors).  With
Psi = Phi^-1 the modal coordinates are eta = Psi q; keeping the rigid modes and the
k lowest flexible ones, the model is projected with V = diag(Phi_k, Phi_k, I) and
W = diag(Psi_k, Psi_k, I): A_r = W A V, B_r = W B, C_r = C V (the friction states,
if any, are kept whole).  Damping that couples kept and dropped modes is dropped
with them.

Balanced truncation is python-control's ``balred`` (SLICOT's AB09MD through slycot):
the rigid modes (poles at 0) are set apart as its unstable part and kept; the stable
part is balanced and truncated to the order asked.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from flexarm_pin.design.linear import LinearModel
from flexarm_pin.errors import ConfigError, ModelError

BALANCED_EXTRA = "pip install 'flexarm-pin[balanced]'  (python-control with slycot)"
RIGID_SEPARATION = 1e-6  # 1/s: poles with a real part above -this are kept out of the balancing


def joint_count(model: LinearModel) -> int:
    """nv of a model with the full states of ``linearize`` (q_*, then v_*)."""
    nv = sum(1 for name in model.state_names if name.startswith("q_"))
    names = model.state_names
    if nv == 0 or not all(n.startswith("v_") for n in names[nv : 2 * nv]):
        raise ConfigError("modal truncation needs a model with the joint states (q, v) of linearize")
    return nv


def modal_truncation(model: LinearModel, *, flexible_modes: int) -> LinearModel:
    """Keep the rigid modes and the ``flexible_modes`` lowest flexible modes (see the module docstring).

    Returns a LinearModel with states ``eta_j`` (modal amplitudes), ``deta_j`` and the
    friction states, and ``projection`` = W; inputs and outputs unchanged.
    """
    nv = joint_count(model)
    A = model.A
    lam, Phi = np.linalg.eig(-A[nv : 2 * nv, :nv])
    if np.abs(lam.imag).max() > 1e-6 * np.abs(lam).max():
        raise ModelError("the stiffness part of A has complex eigenvalues: not a mechanical model about an equilibrium")
    lam, Phi = lam.real, Phi.real
    order = np.argsort(lam)
    lam, Phi = lam[order], Phi[:, order]
    rigid = int(np.count_nonzero(np.abs(lam) < 1e-9 * np.abs(lam).max()))
    if (
        isinstance(flexible_modes, bool)
        or not isinstance(flexible_modes, (int, np.integer))
        or not 1 <= flexible_modes <= nv - rigid
    ):
        raise ConfigError(f"flexible_modes must be an integer from 1 to {nv - rigid}, got {flexible_modes!r}")
    keep = rigid + flexible_modes
    Psi = np.linalg.inv(Phi)[:keep]
    Phi = Phi[:, :keep]
    nz = model.n_states - 2 * nv
    V = _block_diag(Phi, Phi, np.eye(nz))
    W = _block_diag(Psi, Psi, np.eye(nz))
    names = [f"eta_{j}" for j in range(1, keep + 1)] + [f"deta_{j}" for j in range(1, keep + 1)]
    return replace(
        model,
        A=W @ A @ V,
        B=W @ model.B,
        C=model.C @ V,
        state_names=tuple(names) + model.state_names[2 * nv :],
        projection=W if model.projection is None else W @ model.projection,
        provenance={
            **model.provenance,
            "reduction": {"method": "modal truncation", "rigid_modes": rigid, "flexible_modes": flexible_modes},
        },
    )


def _block_diag(*blocks: np.ndarray) -> np.ndarray:
    rows = sum(b.shape[0] for b in blocks)
    cols = sum(b.shape[1] for b in blocks)
    out = np.zeros((rows, cols))
    r = c = 0
    for b in blocks:
        out[r : r + b.shape[0], c : c + b.shape[1]] = b
        r, c = r + b.shape[0], c + b.shape[1]
    return out


def balanced_truncation(model: LinearModel, *, order: int) -> LinearModel:
    """Balanced truncation to ``order`` states in all (the rigid modes included), via python-control.

    Raises
    ------
    ImportError
        Without python-control or slycot, naming the extra to install.
    """
    try:
        import control
        import slycot  # noqa: F401  (balred's backend)
    except ImportError as e:
        raise ImportError(f"balanced truncation needs python-control and slycot: {BALANCED_EXTRA}") from e
    reduced = control.balred(model.to_control(), order, method="truncate", alpha=-RIGID_SEPARATION)
    names = tuple(f"x_{j}" for j in range(1, reduced.nstates + 1))
    return replace(
        model,
        A=reduced.A,
        B=reduced.B,
        C=reduced.C,
        D=reduced.D,
        state_names=names,
        projection=None,
        provenance={**model.provenance, "reduction": {"method": "balanced truncation (python-control balred)", "order": order}},
    )


def frequency_response_error(full: LinearModel, reduced: LinearModel, omega) -> np.ndarray:
    """Relative error of the reduced model's frequency response at each omega (rad/s).

    max singular value of G(j omega) - G_r(j omega) over that of G(j omega), (len(omega),).
    """
    G = full.frequency_response(omega)
    Gr = reduced.frequency_response(omega)
    return np.linalg.norm(G - Gr, ord=2, axis=(1, 2)) / np.linalg.norm(G, ord=2, axis=(1, 2))
