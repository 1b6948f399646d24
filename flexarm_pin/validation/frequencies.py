"""Natural frequencies: the clamped-free link against Euler-Bernoulli, the "13 rods per wavelength" rule, the modes of an arm."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.modes import NaturalModes, mode_deflections, natural_modes
from flexarm_pin.model.params import LinkParams, PayloadParams
from flexarm_pin.validation.beam_theory import cantilever_modes
from flexarm_pin.validation.common import (
    DEFAULT_SEGMENTS,
    NO_PAYLOAD,
    fitted_order,
    frozen,
    local_orders,
    single_link,
)

RULE_RODS_PER_WAVELENGTH = 13.0  # the paper's thumb rule (its ref. [26])


@dataclass(frozen=True, eq=False)
class FrequencyConvergence:
    """Clamped-free frequencies of one link against Euler-Bernoulli, for several rod counts.

    Attributes
    ----------
    discretization : str
    payload : PayloadParams
        Tip mass and inertia (the beam's tip body).
    segments : ndarray of int, (S,)
        Rod counts n.
    frequencies_hz : ndarray, (S, K)
        Chain frequencies, motor locked (``natural_modes``), Hz.
    reference_hz : ndarray, (K,)
        Euler-Bernoulli frequencies with the same tip body, Hz.
    beta_L : ndarray, (K,)
        Roots of the beam's frequency equation, dimensionless.
    """

    discretization: str
    payload: PayloadParams
    segments: np.ndarray
    frequencies_hz: np.ndarray
    reference_hz: np.ndarray
    beta_L: np.ndarray

    def __post_init__(self) -> None:
        frozen(self.segments, self.frequencies_hz, self.reference_hz, self.beta_L)

    @property
    def relative_error(self) -> np.ndarray:
        """f_chain / f_beam - 1, (S, K)."""
        return self.frequencies_hz / self.reference_hz - 1.0

    @property
    def order(self) -> np.ndarray:
        """Fitted convergence order of each mode over all ``segments``, (K,)."""
        return np.array([fitted_order(self.segments, e) for e in self.relative_error.T])

    @property
    def local_order(self) -> np.ndarray:
        """Order between consecutive rod counts, (S - 1, K)."""
        return local_orders(self.segments, self.relative_error)

    @property
    def rods_per_wavelength(self) -> np.ndarray:
        """n lambda_k / L = 2 pi n / (beta_k L), (S, K): rods per bending wavelength."""
        return 2.0 * np.pi * self.segments[:, None] / self.beta_L[None, :]


def cantilever_convergence(
    *,
    discretization: str,
    segments=DEFAULT_SEGMENTS,
    payload: PayloadParams = NO_PAYLOAD,
    count: int = 3,
    link: LinkParams = LinkParams(),
) -> FrequencyConvergence:
    """Lowest ``count`` clamped-free frequencies of ``link`` for each rod count.

    The hub is clamped (motor locked, its mass and inertia then do nothing);
    the payload is the beam's tip body.
    """
    beam = cantilever_modes(
        length=link.length, mass=link.mass, EI=link.EI, tip_mass=payload.mass, tip_inertia=payload.inertia, count=count
    )
    segments = np.array(segments, dtype=int)
    freqs = np.array(
        [
            natural_modes(
                single_link(segments=n, discretization=discretization, payload=payload, link=link), count=count
            ).frequencies_hz
            for n in segments
        ]
    )
    return FrequencyConvergence(discretization, payload, segments, freqs, beam.frequencies_hz, beam.beta_L)


@dataclass(frozen=True, eq=False)
class WavelengthRule:
    """Frequency error of each mode at (at least) a given number of rods per wavelength.

    Mode k of the beam has wavelength lambda_k = 2 pi L / (beta_k L); mode k is
    computed with the fewest rods n_k that give at least ``rods_per_wavelength``.

    Attributes
    ----------
    discretization : str
    rods_per_wavelength : float
        The rule's count (13).
    segments : ndarray of int, (K,)
        n_k, rods of the link for mode k.
    actual_rods_per_wavelength : ndarray, (K,)
        2 pi n_k / (beta_k L).
    relative_error : ndarray, (K,)
        f_chain / f_beam - 1 of mode k at n_k rods.
    dispersion_error : float
        The same error predicted for a wave inside a uniform chain,
        (sin(x/2) / (x/2))^2 - 1, x = 2 pi / rods_per_wavelength: the chain's
        fourth difference has symbol (4 sin^2(x/2))^2 where the beam has x^4.
    """

    discretization: str
    rods_per_wavelength: float
    segments: np.ndarray
    actual_rods_per_wavelength: np.ndarray
    relative_error: np.ndarray
    dispersion_error: float

    def __post_init__(self) -> None:
        frozen(self.segments, self.actual_rods_per_wavelength, self.relative_error)


def wavelength_rule(
    *,
    discretization: str,
    rods_per_wavelength: float = RULE_RODS_PER_WAVELENGTH,
    count: int = 3,
    link: LinkParams = LinkParams(),
) -> WavelengthRule:
    """Check the thumb rule "13 rods per wavelength" on the clamped-free link (no tip body)."""
    beam = cantilever_modes(length=link.length, mass=link.mass, EI=link.EI, count=count)
    segments = np.ceil(rods_per_wavelength * beam.beta_L / (2.0 * np.pi) - 1e-9).astype(int)
    chain = [
        natural_modes(single_link(segments=n, discretization=discretization, link=link), count=k + 1).frequencies_hz[k]
        for k, n in enumerate(segments)
    ]
    errors = np.array(chain) / beam.frequencies_hz - 1.0
    half = np.pi / rods_per_wavelength
    return WavelengthRule(
        discretization=discretization,
        rods_per_wavelength=float(rods_per_wavelength),
        segments=segments,
        actual_rods_per_wavelength=2.0 * np.pi * segments / beam.beta_L,
        relative_error=errors,
        dispersion_error=float((np.sin(half) / half) ** 2 - 1.0),
    )


@dataclass(frozen=True, eq=False)
class ArmModes:
    """Lowest modes of an arm, motors locked and free, with their deflection shapes.

    Attributes
    ----------
    locked, free : NaturalModes
    x : ndarray, (P,)
        Abscissae of the nodes along the straight arm, m.
    locked_deflections, free_deflections : ndarray, (P, K)
        Transverse deflection of the mass-normalized mode shapes, m.
    """

    locked: NaturalModes
    free: NaturalModes
    x: np.ndarray
    locked_deflections: np.ndarray
    free_deflections: np.ndarray

    def __post_init__(self) -> None:
        frozen(self.x, self.locked_deflections, self.free_deflections)


def arm_modes(arm: ArmModel, *, count: int = 6) -> ArmModes:
    """``count`` lowest modes of ``arm``, motors locked and free."""
    locked = natural_modes(arm, count=count, motors="locked")
    free = natural_modes(arm, count=count, motors="free")
    x, w_locked = mode_deflections(arm, locked.shapes)
    _, w_free = mode_deflections(arm, free.shapes)
    return ArmModes(locked, free, x, w_locked, w_free)
