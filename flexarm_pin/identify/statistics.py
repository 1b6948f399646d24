"""Statistics of an identification: standard errors, correlations, identifiability, residual RMS.

fit (J at the optimum, |r|^2) -> Cov(z) = s^2 (J^T J)^-1 -> per parameter: standard error, verdict
fit (J, r)                   -> Cov_HAC(z) = B S B (sandwich) -> per parameter: standard error robust to correlated residuals

The white-noise formula s^2 (J^T J)^-1 holds when the residuals are independent.  When they are
not (model error, a filter the noise passed through), it understates the spread, often by far:
``hac_covariance`` is the Newey-West sandwich, B = (J^T J)^-1 and
S = sum_l w_l sum_t g_t g_{t-l}^T over each record's signal separately, g_t = J_t^T r_t (the
rows of the residual-weighted Jacobian), Bartlett weights w_l = 1 - l / (L + 1), prewhitened by a
VAR(1) (Andrews and Monahan, 1992); L is Andrews' (1991) AR(1) plug-in bandwidth
1.1447 (4 rho^2 / ((1 - rho)^2 (1 + rho)^2) n)^(1/3) from the lag-1 autocorrelation rho of what
the kernel sums.  ``whiteness`` gives rho and the residual variance per
record and signal; beyond WHITE_LAG1 the residuals are not white, and a warning says so.

A parameter is "unidentifiable" when its relative standard error exceeds MAX_RELATIVE_SE (relative
to its value, or for a linear parameter near zero to its bounds' width) or its correlation with
another exceeds MAX_CORRELATION in magnitude (an infinite standard error: its column of J, or a
combination of columns, is zero).
"""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING

import numpy as np

from flexarm_pin.identify.records import signal_unit

if TYPE_CHECKING:
    from flexarm_pin.identify.problem import IdentifyProblem, IdentifyResult

MAX_RELATIVE_SE = 0.25  # a parameter whose standard error exceeds this fraction of its value is unidentifiable
MAX_CORRELATION = 0.999  # ... or whose correlation with another exceeds this in magnitude (practically collinear)
NEAR_ZERO = 0.01  # a linear parameter within this fraction of its bounds' width of zero: SE relative to the width
STRONG_CORRELATION = 0.99  # noted (not a verdict): the pair is known mostly through a combination
WHITE_LAG1 = 0.1  # |lag-1 autocorrelation| of a signal's residuals above this (and above 4 / sqrt(n)): not white
ANDREWS_BARTLETT = 1.1447  # Andrews (1991), eq. 6.2: the Bartlett kernel's bandwidth constant
PREWHITEN_CAP = 0.97  # Andrews and Monahan (1992): the prewhitening VAR(1)'s singular values capped below 1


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


def lag1_autocorrelation(r: np.ndarray) -> float:
    """sum r_t r_(t-1) / sum r_t^2 of a series with its mean removed (0 for fewer than 3 samples)."""
    r = np.asarray(r, dtype=float) - np.mean(r) if len(r) else np.asarray(r, dtype=float)
    den = float(r @ r)
    return float(r[1:] @ r[:-1] / den) if r.size >= 3 and den > 0 else 0.0


def hac_lags(rho: float, n: int) -> int:
    """Andrews' AR(1) plug-in bandwidth of the Bartlett kernel for n samples of lag-1 autocorrelation rho."""
    rho = float(np.clip(rho, -0.999, 0.999))
    alpha = 4.0 * rho**2 / ((1.0 - rho) ** 2 * (1.0 + rho) ** 2)
    return int(min(np.floor(ANDREWS_BARTLETT * (alpha * n) ** (1.0 / 3.0)), max(n - 1, 0)))


def hac_covariance(
    J: np.ndarray, r: np.ndarray, series: list[int], *, lags: int | None = None, prewhiten: bool = True
) -> tuple[np.ndarray, int]:
    """Newey-West Cov(z) = B S B (module docstring) of the Jacobian J (m, p) of r (m,), and the lags used.

    ``series``: the lengths of the consecutive series the rows form (each record's signal), summing to m;
    no lag reaches across two.  ``prewhiten`` (Andrews and Monahan, 1992): S from the VAR(1) residuals
    v_t = g_t - A g_(t-1), recoloured by (I - A)^-1 S_v (I - A)^-T, the singular values of A capped at
    PREWHITEN_CAP; with AR(1) errors (phi 0.9) it takes Bartlett's downward bias from -17 % to -5 %
    (tests/test_identify_uncertainty.py).  ``lags``: default Andrews' plug-in (``hac_lags``) from the
    lag-1 autocorrelation of what the kernel sums.  Scaled by m / (m - p), as the white formula's s^2.
    A parameter that the white formula finds unidentifiable (a null direction) keeps infinite entries.
    """
    m, p = J.shape
    if sum(series) != m or r.shape != (m,):
        raise ValueError(f"hac_covariance: series lengths {series} and r {r.shape} do not match J {J.shape}")
    B, _ = covariance(J, float(max(m - p, 1)))  # (J^T J)^-1, s^2 = 1
    live = np.isfinite(np.diag(B))
    out = np.full((p, p), np.inf)
    if not live.any():
        return out, 0
    g = J[:, live] * r[:, None]
    bounds = np.cumsum([0, *series])
    parts = [g[a:b] for a, b in itertools.pairwise(bounds) if b > a]
    recolour = np.eye(g.shape[1])
    if prewhiten and all(len(x) >= 3 for x in parts):
        num = sum(x[1:].T @ x[:-1] for x in parts)
        den = sum(x[:-1].T @ x[:-1] for x in parts)
        A = num @ np.linalg.pinv(den)
        U, sv, Vt = np.linalg.svd(A)
        A = (U * np.minimum(sv, PREWHITEN_CAP)) @ Vt
        parts = [x[1:] - x[:-1] @ A.T for x in parts]
        recolour = np.linalg.inv(np.eye(g.shape[1]) - A)
    if lags is None:
        rho = float(np.mean([lag1_autocorrelation(np.concatenate([x[:, j] for x in parts])) for j in range(g.shape[1])]))
        lags = hac_lags(rho, int(np.mean([len(x) for x in parts])))
    S = np.zeros((g.shape[1], g.shape[1]))
    for x in parts:
        S += x.T @ x
        for lag in range(1, min(lags, len(x) - 1) + 1):
            G = x[lag:].T @ x[:-lag]
            S += (1.0 - lag / (lags + 1.0)) * (G + G.T)
    S = recolour @ S @ recolour.T
    b = B[np.ix_(live, live)]
    out[np.ix_(live, live)] = b @ S @ b * m / max(m - p, 1)
    return out, int(lags)


def whiteness(problem: IdentifyProblem, parts) -> list[dict]:
    """Per fitted record and signal: the residuals' lag-1 autocorrelation, variance (in noise units) and samples."""
    out = []
    for rec, rec_parts in zip(problem.spec.records, parts, strict=True):
        for name, r in rec_parts.items():
            if r.size:
                out.append({
                    "record": rec.record.name, "signal": name, "lag1_autocorrelation": lag1_autocorrelation(r),
                    "variance_over_noise": float(np.mean(r**2)), "samples": int(r.size),
                    "white": not _correlated(lag1_autocorrelation(r), r.size),
                })  # fmt: skip
    return out


def _correlated(rho: float, n: int) -> bool:
    return abs(rho) > max(WHITE_LAG1, 4.0 / np.sqrt(max(n, 1)))


def statistics(problem: IdentifyProblem, result: IdentifyResult, parts=None) -> dict:
    """Standard errors (white and HAC), correlations, identifiability and the residuals' whiteness (module docstring).

    ``parts``: the fit window's residuals at the fitted values (``problem.residual_parts``), the rows
    of the Jacobian; default: computed (one simulation of each fitted record).
    """
    J = result.jacobian
    m = J.shape[0]
    cov_z, s2 = covariance(J, result.cost)
    se_z = np.sqrt(np.diag(cov_z))
    if parts is None:
        parts = problem.residual_parts(problem.predicted(result.values, problem.runs(result.values)))
    series = [r.size for rec in parts for r in rec.values()]
    white = whiteness(problem, parts)
    r = np.concatenate([r for rec in parts for r in rec.values()]) if series else np.zeros(0)
    num = sum(float(x[1:] @ x[:-1]) for rec in parts for x in (v - np.mean(v) for v in rec.values() if v.size >= 3))
    rho = num / float(r @ r) if r.size and float(r @ r) > 0 else 0.0
    lags = 0
    if m and r.size == m:
        cov_hac, lags = hac_covariance(J, r, series)
        se_hac_z = np.sqrt(np.diag(cov_hac))
    else:  # an interrupted fit has no Jacobian
        se_hac_z = np.full(len(result.keys), np.inf)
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
            se_hac, rel_hac = value * se_hac_z[i], se_hac_z[i]
        else:  # relative to the value, or to the bounds' width for a value near zero (a bias, an offset)
            se, se_hac = width * se_z[i], width * se_hac_z[i]
            rel = se / max(abs(value), NEAR_ZERO * width)
            rel_hac = se_hac / max(abs(value), NEAR_ZERO * width)
        others = np.delete(np.abs(corr[i]), i)
        partners = [k for j, k in enumerate(result.keys) if j != i]
        known = np.isfinite(others)
        worst = float(others[known].max()) if known.any() else 0.0
        partner = partners[int(np.argmax(np.where(known, others, -1.0)))] if known.any() else None
        reasons, notes = [], []
        if not np.isfinite(se) or rel > MAX_RELATIVE_SE:
            reasons.append(f"relative standard error {rel:.3g} > {MAX_RELATIVE_SE}")
        elif not np.isfinite(se_hac) or rel_hac > MAX_RELATIVE_SE:
            reasons.append(f"relative HAC standard error {rel_hac:.3g} > {MAX_RELATIVE_SE}")
        if worst > MAX_CORRELATION:
            reasons.append(f"|correlation| with {partner} {worst:.5f} > {MAX_CORRELATION}")
        elif worst > STRONG_CORRELATION:
            notes.append(f"strongly correlated with {partner} ({worst:.4f})")
        out.append({
            "key": key, "value": value, "standard_error": float(se), "relative_standard_error": float(rel),
            "standard_error_hac": float(se_hac), "relative_standard_error_hac": float(rel_hac),
            "max_abs_correlation": worst, "identifiable": not reasons, "reasons": reasons, "notes": notes,
        })  # fmt: skip
    thresholds = {
        "max_relative_standard_error": MAX_RELATIVE_SE, "max_abs_correlation": MAX_CORRELATION,
        "white_lag1_autocorrelation": WHITE_LAG1,
    }  # fmt: skip
    return {
        "residual_variance": float(s2), "n_residuals": int(m), "thresholds": thresholds, "parameters": out,
        "lag1_autocorrelation": float(rho), "white": all(w["white"] for w in white), "whiteness": white,
        "hac": {"kernel": "bartlett", "lags": int(lags), "bandwidth": "Andrews (1991) AR(1) plug-in", "prewhitened": True},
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
                        "unit": problem.spec.units.get(name) or signal_unit(name),
                        "rms_over_noise": rms,
                        "noise": sigma[name],
                        "samples": int(r.size),
                    }
                )
    return out
