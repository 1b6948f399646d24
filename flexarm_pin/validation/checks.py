"""Every check at once: the numbers measured against their bands, with the sizes each band applies to."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from flexarm_pin.errors import ConfigError
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import DISCRETIZATIONS, ArmParams
from flexarm_pin.validation.common import (
    DEFAULT_REFERENCE_SEGMENTS,
    DEFAULT_SEGMENTS,
    NO_PAYLOAD,
    PAPER_PAYLOAD,
)
from flexarm_pin.validation.elastica import (
    HALF_CIRCLE,
    TIP_FORCE_LOADS,
    ElasticaComparison,
    elastica_comparison,
)
from flexarm_pin.validation.energy import ENERGY_STEPS, EnergyStudy, energy_study
from flexarm_pin.validation.frequencies import (
    ArmModes,
    FrequencyConvergence,
    WavelengthRule,
    arm_modes,
    cantilever_convergence,
    wavelength_rule,
)

SMOKE_RUN = "smoke run: bands apply to the default sizes"
MOMENT_SWEEP = (0.25, 0.5, 0.75, 1.0)  # end moments of the sweep, fractions of the half circle


@dataclass(frozen=True)
class Check:
    """A measured number against its band, and the sizes the band is meant for."""

    name: str
    measured: float
    lower: float
    upper: float
    unit: str = ""
    note: str = ""  # context printed beside it, e.g. the other discretization's value
    sizes: str = ""  # the sizes the band applies to, e.g. "99 rods" or "fitted over 5 to 200 rods"
    at_sizes: bool = True  # whether this run measured it at those sizes

    @property
    def passed(self) -> bool:
        return self.lower <= self.measured <= self.upper

    @property
    def result(self) -> str:
        """ "pass", "FAIL", or SMOKE_RUN when this run is smaller than the band's sizes."""
        if not self.at_sizes:
            return SMOKE_RUN
        return "pass" if self.passed else "FAIL"


@dataclass(frozen=True)
class ValidationSettings:
    """Sizes of the validation (those the bands are meant for by default; smaller for a smoke run).

    ``reference_segments`` is added to ``segments`` in the convergence studies.
    """

    segments: tuple[int, ...] = DEFAULT_SEGMENTS  # rods, convergence studies
    reference_segments: int = DEFAULT_REFERENCE_SEGMENTS  # rods per link: single-link checks, sweeps, the paper's arm
    count: int = 3  # modes in the convergence studies
    arm_modes: int = 6  # modes of the paper's arm
    energy_steps: tuple[float, ...] = ENERGY_STEPS  # s

    def __post_init__(self) -> None:
        if len(self.segments) < 2 or any(n < 1 for n in self.segments):
            raise ConfigError(f"segments needs at least two positive rod counts, got {self.segments!r}")
        if self.reference_segments < 4:
            raise ConfigError(
                f"reference_segments must be at least 4 (a half circle needs n > pi), got {self.reference_segments!r}"
            )
        if not self.energy_steps or any(not (h > 0) for h in self.energy_steps):
            raise ConfigError(f"energy_steps must be positive, got {self.energy_steps!r}")


@dataclass(frozen=True, eq=False)
class ValidationReport:
    """Everything ``run_validation`` measured; ``checks`` hold the numbers with bands."""

    settings: ValidationSettings
    frequencies: tuple[FrequencyConvergence, ...]  # (discretization x payload)
    wavelength: tuple[WavelengthRule, ...]  # per discretization
    tip_force: tuple[ElasticaComparison, ...]  # convergence, per (discretization x load)
    end_moment: tuple[ElasticaComparison, ...]  # convergence at the half circle, per discretization
    moment_sweep: tuple[ElasticaComparison, ...]  # M L / EI up to pi at reference_segments, per discretization
    energy: EnergyStudy  # the paper's linear case, disturbances on
    paper_arm: tuple[ArmModes, ...]  # the paper's arm, per discretization (DISCRETIZATIONS order)
    checks: tuple[Check, ...]


def _find(items, **attributes):
    return next(i for i in items if all(getattr(i, k) == v for k, v in attributes.items()))


def _frequency_studies(settings: ValidationSettings, segments: tuple[int, ...]):
    """The clamped-free convergence (discretization x payload) and the wavelength rule (per discretization)."""
    frequencies = tuple(
        cantilever_convergence(discretization=d, segments=segments, payload=p, count=settings.count)
        for d in DISCRETIZATIONS
        for p in (NO_PAYLOAD, PAPER_PAYLOAD)
    )
    wavelength = tuple(wavelength_rule(discretization=d, count=settings.count) for d in DISCRETIZATIONS)
    return frequencies, wavelength


def _elastica_studies(segments: tuple[int, ...], n_ref: int):
    """(tip_force, end_moment, moment_sweep) of ``ValidationReport``."""
    tip_force = tuple(
        elastica_comparison(discretization=d, kind="tip_force", loads=load, segments=segments)
        for d in DISCRETIZATIONS
        for load in TIP_FORCE_LOADS
    )
    end_moment = tuple(
        elastica_comparison(discretization=d, kind="end_moment", loads=HALF_CIRCLE, segments=segments) for d in DISCRETIZATIONS
    )
    moment_sweep = tuple(
        elastica_comparison(discretization=d, kind="end_moment", loads=HALF_CIRCLE * np.array(MOMENT_SWEEP), segments=n_ref)
        for d in DISCRETIZATIONS
    )
    return tip_force, end_moment, moment_sweep


def _paper_arm_studies(settings: ValidationSettings, say) -> tuple[list[ArmModes], EnergyStudy]:
    """The paper arm's modes per discretization, and the energy balance of its paper discretization."""
    n_ref = settings.reference_segments
    paper_arm: list[ArmModes] = []
    energy: EnergyStudy | None = None
    for d in DISCRETIZATIONS:
        say(f"the paper's arm, {d} discretization")
        links = tuple(replace(link, segments=n_ref, discretization=d) for link in ArmParams().links)
        arm = ArmModel.from_params(ArmParams(links=links))
        paper_arm.append(arm_modes(arm, count=settings.arm_modes))
        if d == "paper":
            say("energy balance of the paper's linear case")
            energy = energy_study(arm, steps=settings.energy_steps)
        del arm  # one large model at a time

    assert energy is not None  # DISCRETIZATIONS holds "paper"
    return paper_arm, energy


def _checks(settings: ValidationSettings, segments: tuple[int, ...], frequencies, tip_force, energy: EnergyStudy) -> list[Check]:
    """The measured numbers against their bands, each with the sizes its band is meant for."""
    n_ref = settings.reference_segments

    def at(study, values, n):
        return values[list(study.segments).index(n)]

    paper_free = _find(frequencies, discretization="paper", payload=NO_PAYLOAD)
    second_free = _find(frequencies, discretization="second_order", payload=NO_PAYLOAD)
    second_payload = _find(frequencies, discretization="second_order", payload=PAPER_PAYLOAD)
    force3 = {c.discretization: c for c in tip_force if c.loads[0] == 3.0}
    paper_force3 = 100 * at(force3["paper"], force3["paper"].tip_error, n_ref)
    at_reference = n_ref == DEFAULT_REFERENCE_SEGMENTS
    at_segments = segments == tuple(sorted(set(DEFAULT_SEGMENTS) | {DEFAULT_REFERENCE_SEGMENTS}))
    reference: dict[str, Any] = {"sizes": f"{DEFAULT_REFERENCE_SEGMENTS} rods", "at_sizes": at_reference}
    fitted: dict[str, Any] = {"sizes": f"fitted over {', '.join(map(str, DEFAULT_SEGMENTS))} rods", "at_sizes": at_segments}
    paper_arm_sizes: dict[str, Any] = {"sizes": f"2 x {DEFAULT_REFERENCE_SEGMENTS} rods", "at_sizes": at_reference}
    return [
        Check(
            f"paper: mode 1 error at {n_ref} rods, no tip body",
            100 * at(paper_free, paper_free.relative_error, n_ref)[0],
            0.95,
            1.08,
            "%",
            **reference,
        ),
        Check("paper: fitted order of mode 1", paper_free.order[0], 0.9, 1.1, **fitted),
        Check(
            f"second_order: magnitude of mode 1 error at {n_ref} rods, no tip body",
            100 * abs(at(second_free, second_free.relative_error, n_ref)[0]),
            0.0,
            0.01,
            "%",
            **reference,
        ),
        *(
            Check(f"second_order: fitted order of mode {k + 1}, {name}", study.order[k], 1.8, 2.2, **fitted)
            for name, study in (("no tip body", second_free), ("paper payload", second_payload))
            for k in range(settings.count)
        ),
        Check(
            f"second_order: tip error at P L^2/EI = 3, {n_ref} rods",
            100 * at(force3["second_order"], force3["second_order"].tip_error, n_ref),
            0.0,
            0.1,
            "% of L",
            note=f"paper: {paper_force3:.4g} % of L",
            **reference,
        ),
        Check(
            "energy residual, paper's linear case, default integrator",
            100 * energy.adaptive.relative_residual,
            0.0,
            0.1,
            "% of exchanged",
            note=f"{energy.adaptive.exchanged:.4g} J exchanged",
            **paper_arm_sizes,
        ),
    ]


def run_validation(settings: ValidationSettings = ValidationSettings(), *, progress=None) -> ValidationReport:
    """Run every validation study and measure the checks against their bands.

    Parameters
    ----------
    settings : ValidationSettings
    progress : callable (str) -> None, optional
        Told the name of each stage as it starts.
    """
    say = progress or (lambda _msg: None)
    n_ref = settings.reference_segments
    segments = tuple(sorted(set(settings.segments) | {n_ref}))
    say("clamped-free frequencies")
    frequencies, wavelength = _frequency_studies(settings, segments)
    say("elastica")
    tip_force, end_moment, moment_sweep = _elastica_studies(segments, n_ref)
    paper_arm, energy = _paper_arm_studies(settings, say)
    checks = _checks(settings, segments, frequencies, tip_force, energy)
    return ValidationReport(
        settings, frequencies, wavelength, tip_force, end_moment, moment_sweep, energy, tuple(paper_arm), tuple(checks)
    )
