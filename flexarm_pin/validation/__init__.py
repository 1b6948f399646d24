"""Checks that the lumped model is right, as functions returning data.

parameters -> URDF -> Pinocchio model -> torques -> integrator -> results
                           |                                         |
                           +--> modes, statics ---> (this module) <--+
                                                        ^
                                       beam_theory (the continuum references)

Every check compares the bar chain with an independent reference and returns a
frozen result; ``report.validation`` turns them into a report, the tests
assert on them.

* Clamped-free frequencies of one link (motor locked) against the
  Euler-Bernoulli characteristic equation, relative error and fitted order in n
  for both discretizations; the "13 rods per wavelength" rule.
* Large static deflection under a dead tip force and an end couple against the
  exact elastica.
* Energy balance of a simulated motion: motor work and cogging work = change of
  kinetic and elastic energy + damper and friction dissipation, every power
  integrated from the samples with the trapezoidal rule.
* The lowest frequencies of the paper's 2 x 99 arm, motors locked and free.

The package, by study: ``frequencies`` (clamped-free link, wavelength rule, arm
modes), ``elastica``, ``energy``; ``checks`` runs them all (``run_validation``)
and holds the bands, each with the sizes it is meant for; ``common`` holds the
default sizes and the fitted orders.
"""

from flexarm_pin.validation.checks import (
    SMOKE_RUN,
    Check,
    ValidationReport,
    ValidationSettings,
    run_validation,
)
from flexarm_pin.validation.common import (
    DEFAULT_REFERENCE_SEGMENTS,
    DEFAULT_SEGMENTS,
    NO_PAYLOAD,
    PAPER_PAYLOAD,
    fitted_order,
    local_orders,
    single_link,
)
from flexarm_pin.validation.elastica import (
    ELASTICA_KINDS,
    HALF_CIRCLE,
    TIP_FORCE_LOADS,
    ElasticaComparison,
    elastica_comparison,
)
from flexarm_pin.validation.energy import (
    ENERGY_STEPS,
    EnergyBalance,
    EnergyStudy,
    energy_balance,
    energy_study,
    paper_linear_torques,
)
from flexarm_pin.validation.frequencies import (
    RULE_RODS_PER_WAVELENGTH,
    ArmModes,
    FrequencyConvergence,
    WavelengthRule,
    arm_modes,
    cantilever_convergence,
    wavelength_rule,
)

__all__ = [
    "DEFAULT_REFERENCE_SEGMENTS",
    "DEFAULT_SEGMENTS",
    "ELASTICA_KINDS",
    "ENERGY_STEPS",
    "HALF_CIRCLE",
    "NO_PAYLOAD",
    "PAPER_PAYLOAD",
    "RULE_RODS_PER_WAVELENGTH",
    "SMOKE_RUN",
    "TIP_FORCE_LOADS",
    "ArmModes",
    "Check",
    "ElasticaComparison",
    "EnergyBalance",
    "EnergyStudy",
    "FrequencyConvergence",
    "ValidationReport",
    "ValidationSettings",
    "WavelengthRule",
    "arm_modes",
    "cantilever_convergence",
    "elastica_comparison",
    "energy_balance",
    "energy_study",
    "fitted_order",
    "local_orders",
    "paper_linear_torques",
    "run_validation",
    "single_link",
    "wavelength_rule",
]
