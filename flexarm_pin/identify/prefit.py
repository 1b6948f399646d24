"""The modal pre-fit of identification: a start for EI from the records' free vibration.

record (motors at rest) -> spectrum -> lowest frequency against the start model's -> EI scaled
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from scipy.ndimage import maximum_filter1d, minimum_filter1d

from flexarm_pin.identify.config import RecordInput
from flexarm_pin.identify.records import noise_level, window_slice
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.modes import natural_modes

if TYPE_CHECKING:
    from flexarm_pin.identify.problem import IdentifyProblem

PREFIT_PERIODS = 3.0  # the modal pre-fit needs the motors at rest for this many periods of the model's lowest mode
PREFIT_PROMINENCE = 5.0  # ... and a spectral peak this many times the band's median amplitude
REST_WINDOW_S = 0.05  # s, the window over which a motor at rest keeps its angle
REST_NOISE = 8.0  # a motor at rest keeps its angle within this many noise levels (50 white samples span 4.5 on average)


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


def modal_prefit(problem: IdentifyProblem) -> dict:
    """A start for the EI parameters: the measured lowest vibration frequency against the model's.

    With the motors held (prescribed) the arm vibrates in its locked-motor modes; the peak of a
    signal's spectrum where the motors rest inside a record's fit window (for at least PREFIT_PERIODS periods of the start
    model's lowest frequency f_model), between f_model / 4 and 4 f_model and PREFIT_PROMINENCE
    times above the band's median, is f_measured, and every fitted EI is
    scaled by (f_measured / f_model)^2 (the frequencies scale with sqrt(EI)), within its bounds.
    Returns what it found and did (``applied``) for fit.json.
    """
    spec = problem.spec
    ei = [i for i, p in enumerate(spec.parameters) if p.key.endswith(".EI")]
    if not ei:
        return {"applied": False, "reason": "no EI parameter is fitted"}
    arm = ArmModel.from_params(spec.start)
    q = None
    if arm.has_gravity:
        from flexarm_pin.model.statics import static_equilibrium

        q = static_equilibrium(arm, motors="locked").q
    f_model = float(natural_modes(arm, count=1, motors="locked", q=q).frequencies_hz[0])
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
            band = (f >= f_model / 4) & (f <= 4 * f_model)
            peak = int(np.argmax(a[band]))
            if a[band][peak] < PREFIT_PROMINENCE * np.median(a[band]):
                reason = f"no clear spectral peak in {name} of {rec.record.name} near {f_model:.3g} Hz"
                continue
            f_measured = float(f[band][peak])
            return {
                "applied": True, "record": rec.record.name, "signal": name, "segment": "motors at rest",
                "segment_s": [float(t[0]), float(t[-1])], "f_model_hz": f_model, "f_measured_hz": f_measured,
                "ei_factor": (f_measured / f_model) ** 2,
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
