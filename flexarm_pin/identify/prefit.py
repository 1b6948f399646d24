"""The modal pre-fit of identification: a start for EI from the records' free vibration.

record (motors at rest) -> spectrum -> lowest frequency against the start model's -> EI scaled

Compliant drives add modes of their own (the link turning against the drive spring, the rotor
held).  Each locked-motor mode's share of strain energy in the drive springs tells them apart: a
lowest mode with more than DRIVE_DOMINATED of it in the drives is the drive's, whose frequency
tells the drive stiffness, not EI, and the pre-fit is skipped; a drive's mode above the lowest one
caps the spectral band (the peak found must be the lowest mode's); and the EI factor is the one
that puts the start model's own lowest frequency at the measured one (a drive spring in series
breaks f ~ sqrt(EI)).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from scipy.ndimage import maximum_filter1d, minimum_filter1d
from scipy.optimize import brentq

from flexarm_pin.identify.config import RecordInput
from flexarm_pin.identify.records import noise_level, window_slice
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.modes import NaturalModes, natural_modes
from flexarm_pin.model.params import ArmParams

if TYPE_CHECKING:
    from flexarm_pin.identify.problem import IdentifyProblem

PREFIT_PERIODS = 3.0  # the modal pre-fit needs the motors at rest for this many periods of the model's lowest mode
PREFIT_PROMINENCE = 5.0  # ... and a spectral peak this many times the band's median amplitude
REST_WINDOW_S = 0.05  # s, the window over which a motor at rest keeps its angle
REST_NOISE = 8.0  # a motor at rest keeps its angle within this many noise levels (50 white samples span 4.5 on average)
DRIVE_DOMINATED = 0.5  # a mode with more than this share of its strain energy in the drive springs is a drive's mode
FACTOR_RTOL = 1e-6  # relative tolerance of the EI factor that matches the model's lowest frequency (compliant drives)


def rest_segment(rec: RecordInput, *, min_s: float) -> slice | None:
    """The longest stretch of the record's fit window (at least ``min_s`` long) where the motors are at rest, or None.

    At rest: within REST_WINDOW_S around the sample, every motor angle stays within
    max(1e-3 of its range over the fit window, REST_NOISE times its noise level) (noisy encoders
    rest too).  Only the fit window's samples are looked at: the pre-fit uses nothing the fit does not.
    """
    r = rec.record
    if rec.inputs != "motor_angles" or r.motor_angles is None or rec.fit_window is None:
        return None
    window = window_slice(r, rec.fit_window, what="fit window")
    width = max(3, int(round(REST_WINDOW_S * r.rate_hz)) | 1)
    theta = r.motor_angles[window]
    spread = maximum_filter1d(theta, width, axis=0, mode="nearest") - minimum_filter1d(theta, width, axis=0, mode="nearest")
    noise = np.array([noise_level(theta[:, i]) for i in range(theta.shape[1])])
    tolerance = np.maximum(1e-3 * np.ptp(theta, axis=0), REST_NOISE * np.nan_to_num(noise))
    still = np.all(spread <= np.maximum(tolerance, 1e-12), axis=1)
    best, start = (0, 0), None
    for k, s in enumerate([*still, False]):
        if s and start is None:
            start = k
        elif not s and start is not None:
            best = max(best, (k - start, start))
            start = None
    length, first = best
    first += window.start
    return slice(first, first + length) if length * (r.t[1] - r.t[0]) >= min_s else None


def spectrum(t: np.ndarray, y: np.ndarray, *, pad: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies (Hz) and amplitude spectrum of y (NaN filled by interpolation, detrended, Hann window)."""
    y = np.asarray(y, dtype=float)
    good = np.isfinite(y)
    y = np.interp(t, t[good], y[good]) if not good.all() else y
    y = y - np.polyval(np.polyfit(t - t[0], y, 1), t - t[0])
    n = len(y) * pad
    amplitude = np.abs(np.fft.rfft(y * np.hanning(len(y)), n=n))
    return np.fft.rfftfreq(n, d=t[1] - t[0]), amplitude


def drive_energy_share(arm: ArmModel, modes: NaturalModes) -> np.ndarray:
    """Per mode, the share of its spring strain energy phi^T diag(kappa) phi in the drive springs, (K,) (0: rigid drives)."""
    energy = arm.stiffness[:, None] * modes.shapes**2
    total = energy.sum(axis=0)
    drives = arm.hub_v[arm.compliant_drives]
    return energy[drives].sum(axis=0) / np.where(total > 0, total, 1.0)


def locked_modes(params: ArmParams, count: int | None = None) -> tuple[ArmModel, NaturalModes]:
    """The arm's locked-motor modes about its static equilibrium (the straight arm without gravity)."""
    arm = ArmModel.from_params(params)
    q = None
    if arm.has_gravity:
        from flexarm_pin.model.statics import static_equilibrium

        q = static_equilibrium(arm, motors="locked").q
    return arm, natural_modes(arm, count=count, motors="locked", q=q)


def ei_factor(problem: IdentifyProblem, f_model: float, f_measured: float) -> float:
    """The factor on every fitted EI that puts the start model's lowest locked-motor frequency at f_measured.

    Rigid drives: (f_measured / f_model)^2, the frequencies scaling with sqrt(EI).  Compliant drives:
    the root (brentq) of the model's own lowest frequency against the factor, within the EI bounds
    (a bound where the root lies beyond it).
    """
    spec = problem.spec
    ei = [i for i, p in enumerate(spec.parameters) if p.key.endswith(".EI")]
    plain = (f_measured / f_model) ** 2
    start = np.array([p.start for p in spec.parameters])
    if not ArmModel.from_params(spec.start).compliant_drives.any():
        return plain
    lo = max(spec.parameters[i].lower / start[i] for i in ei)
    hi = min(spec.parameters[i].upper / start[i] for i in ei)

    def mismatch(c: float) -> float:
        values = start.copy()
        values[ei] *= c
        _, modes = locked_modes(problem.arm_params(values), count=1)
        return float(np.log(modes.frequencies_hz[0] / f_measured))

    at_lo, at_hi = mismatch(lo), mismatch(hi)
    if at_lo * at_hi > 0:
        return lo if abs(at_lo) < abs(at_hi) else hi
    return float(brentq(mismatch, lo, hi, rtol=FACTOR_RTOL))


def modal_prefit(problem: IdentifyProblem) -> dict:
    """A start for the EI parameters: the measured lowest vibration frequency against the model's.

    With the motors held (prescribed) the arm vibrates in its locked-motor modes; the peak of a
    signal's spectrum where the motors rest inside a record's fit window (for at least PREFIT_PERIODS periods of the start
    model's lowest frequency f_model), between f_model / 4 and 4 f_model and PREFIT_PROMINENCE
    times above the band's median, is f_measured, and every fitted EI is
    scaled by (f_measured / f_model)^2 (the frequencies scale with sqrt(EI)), within its bounds.
    With compliant drives (module docstring): skipped when the lowest mode is a drive's, the band
    capped at the geometric mean of f_model and the lowest drive's mode above it, the factor from
    ``ei_factor``.  Returns what it found and did (``applied``) for fit.json.
    """
    spec = problem.spec
    ei = [i for i, p in enumerate(spec.parameters) if p.key.endswith(".EI")]
    if not ei:
        return {"applied": False, "reason": "no EI parameter is fitted"}
    arm, modes = locked_modes(spec.start)
    f_model = float(modes.frequencies_hz[0])
    share = drive_energy_share(arm, modes)
    if share[0] > DRIVE_DOMINATED:
        return {
            "applied": False, "f_model_hz": f_model, "drive_energy_share": float(share[0]),
            "reason": (
                f"the start model's lowest locked-motor mode ({f_model:.3g} Hz) is a drive's: {share[0]:.0%} of its strain "
                "energy lies in the drive springs, so its frequency tells the drive stiffness, not EI"
            ),
        }  # fmt: skip
    drive_modes = modes.frequencies_hz[share > DRIVE_DOMINATED]
    f_top = min(4 * f_model, float(np.sqrt(f_model * drive_modes[0])) if drive_modes.size else np.inf)
    candidates = [s for s in spec.sensors if s.startswith(("root_moment", "deflection", "tip_acceleration"))]
    reason = "no record holds a root moment, deflection or tip acceleration"
    for rec in spec.records:
        seg = rest_segment(rec, min_s=PREFIT_PERIODS / f_model)
        if seg is None:
            reason = (
                f"no record has the motors at rest for {PREFIT_PERIODS:g} periods of the start model's {f_model:.3g} Hz "
                "inside its fit window"
            )
            continue
        for name in candidates:
            if name not in rec.record.signals:
                continue
            t = rec.record.t[seg]
            f, a = spectrum(t, rec.record.signals[name][seg])
            band = (f >= f_model / 4) & (f <= f_top)
            peak = int(np.argmax(a[band]))
            if a[band][peak] < PREFIT_PROMINENCE * np.median(a[band]):
                reason = f"no clear spectral peak in {name} of {rec.record.name} near {f_model:.3g} Hz"
                continue
            f_measured = float(f[band][peak])
            return {
                "applied": True, "record": rec.record.name, "signal": name, "segment": "motors at rest",
                "segment_s": [float(t[0]), float(t[-1])], "f_model_hz": f_model, "f_measured_hz": f_measured,
                "band_hz": [f_model / 4, f_top], "drive_energy_share": float(share[0]),
                "ei_factor": ei_factor(problem, f_model, f_measured),
            }  # fmt: skip
    return {"applied": False, "reason": reason, "f_model_hz": f_model}


def prefit_start(problem: IdentifyProblem, prefit: dict) -> np.ndarray:
    """z_start with every EI scaled by the pre-fit's factor (clipped to its bounds)."""
    values = np.array([p.start for p in problem.spec.parameters])
    if prefit.get("applied"):
        for i, p in enumerate(problem.spec.parameters):
            if p.key.endswith(".EI"):
                values[i] = float(np.clip(values[i] * prefit["ei_factor"], p.lower, p.upper))
    return problem.to_z(values)
