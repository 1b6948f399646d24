"""Statistics of an identification: standard errors, correlations, identifiability, residual RMS.

fit (J at the optimum, |r|^2) -> Cov(z) = s^2 (J^T J)^-1 -> per parameter: standard error, verdict

A parameter is "unidentifiable" when its relative standard error exceeds MAX_RELATIVE_SE (relative
to its value, or for a linear parameter near zero to its bounds' width) or its correlation with
another exceeds MAX_CORRELATION in magnitude (an infinite standard error: its column of J, or a
combination of columns, is zero).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from flexarm_pin.identify.problem import IdentifyProblem, IdentifyResult

MAX_RELATIVE_SE = 0.25  # a parameter whose standard error exceeds this fraction of its value is unidentifiable
MAX_CORRELATION = 0.999  # ... or whose correlation with another exceeds this in magnitude (practically collinear)
NEAR_ZERO = 0.01  # a linear parameter within this fraction of its bounds' width of zero: SE relative to the width
STRONG_CORRELATION = 0.99  # noted (not a verdict): the pair is known mostly through a combination


def covariance(J: np.ndarray, cost: float) -> tuple[np.ndarray, float]:
    """Cov(z) = s^2 (J^T J)^-1 and s^2 = |r|^2 / (m - p) from the Jacobian J (m, p) of r and |r|^2.

    Rows and columns of a parameter whose column of J is zero, or that takes part in a null
    direction of J^T J (eigenvalue below 1e-12 of the largest, after scaling to unit diagonal),
    are infinite.
    """
    m, p = J.shape
    s2 = cost / max(m - p, 1)
    JTJ = J.T @ J
    d = np.sqrt(np.diag(JTJ))
    cov_z = np.full((p, p), np.inf)
    live = d > 0
    if live.any():
        C = JTJ[np.ix_(live, live)] / np.outer(d[live], d[live])
        lam, V = np.linalg.eigh(C)
        tiny = lam <= 1e-12 * lam.max()
        inv = (V[:, ~tiny] / lam[~tiny]) @ V[:, ~tiny].T / np.outer(d[live], d[live])
        block = s2 * inv
        flat = np.any(np.abs(V[:, tiny]) > 1e-3, axis=1) if tiny.any() else np.zeros(live.sum(), bool)
        block[flat, :] = np.inf
        block[:, flat] = np.inf
        cov_z[np.ix_(live, live)] = block
    return cov_z, s2


def statistics(problem: IdentifyProblem, result: IdentifyResult) -> dict:
    """Standard errors, correlations and identifiability from J^T J and the residual variance (module docstring)."""
    J = result.jacobian
    m = J.shape[0]
    cov_z, s2 = covariance(J, result.cost)
    se_z = np.sqrt(np.diag(cov_z))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov_z / np.outer(se_z, se_z)
    corr[~np.isfinite(corr)] = np.nan
    np.fill_diagonal(corr, 1.0)
    out = []
    for i, (key, par) in enumerate(zip(result.keys, problem.spec.parameters, strict=True)):
        value = float(result.values[i])
        width = par.upper - par.lower
        if par.log:
            se, rel = value * se_z[i], se_z[i]
        else:  # relative to the value, or to the bounds' width for a value near zero (a bias, an offset)
            se = width * se_z[i]
            rel = se / max(abs(value), NEAR_ZERO * width)
        others = np.delete(np.abs(corr[i]), i)
        partners = [k for j, k in enumerate(result.keys) if j != i]
        known = np.isfinite(others)
        worst = float(others[known].max()) if known.any() else 0.0
        partner = partners[int(np.argmax(np.where(known, others, -1.0)))] if known.any() else None
        reasons, notes = [], []
        if not np.isfinite(se) or rel > MAX_RELATIVE_SE:
            reasons.append(f"relative standard error {rel:.3g} > {MAX_RELATIVE_SE}")
        if worst > MAX_CORRELATION:
            reasons.append(f"|correlation| with {partner} {worst:.5f} > {MAX_CORRELATION}")
        elif worst > STRONG_CORRELATION:
            notes.append(f"strongly correlated with {partner} ({worst:.4f})")
        out.append({
            "key": key, "value": value, "standard_error": float(se), "relative_standard_error": float(rel),
            "max_abs_correlation": worst, "identifiable": not reasons, "reasons": reasons, "notes": notes,
        })  # fmt: skip
    thresholds = {"max_relative_standard_error": MAX_RELATIVE_SE, "max_abs_correlation": MAX_CORRELATION}
    return {
        "residual_variance": float(s2), "n_residuals": int(m), "thresholds": thresholds, "parameters": out,
        "correlation": [[float(c) if np.isfinite(c) else None for c in row] for row in corr],
    }  # fmt: skip


def rms_by_signal(problem: IdentifyProblem, predicted, *, window: str) -> list[dict]:
    """Per record and signal: residual RMS in the signal's units and over its noise level, on a window."""
    out = []
    for rec, sigma, parts in zip(
        problem.spec.records, problem.sigma, problem.residual_parts(predicted, window=window), strict=True
    ):
        for name, r in parts.items():
            if r.size:
                rms = float(np.sqrt(np.mean(r**2)))
                out.append(
                    {
                        "record": rec.record.name,
                        "signal": name,
                        "rms": rms * sigma[name],
                        "rms_over_noise": rms,
                        "noise": sigma[name],
                        "samples": int(r.size),
                    }
                )
    return out
