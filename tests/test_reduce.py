"""Reduced models (flexarm_pin.design.reduce): modal truncation keeps exactly the modes asked for and
converges to the full model's frequency response; balanced truncation through python-control
when slycot is present, and a clear error naming the extra when it is not."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from flexarm_pin.design.linear import linearize
from flexarm_pin.design.reduce import balanced_truncation, frequency_response_error, modal_truncation
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.modes import damping_ratios, natural_modes
from flexarm_pin.model.params import ArmParams, LinkParams

OUTPUTS = ("motor_angles", "root_moments", "tip_position")


@pytest.fixture(scope="module")
def arm() -> ArmModel:
    link = LinkParams(segments=8)
    return ArmModel.from_params(ArmParams(links=(link, link)))


@pytest.fixture(scope="module")
def full(arm):
    return linearize(arm, outputs=OUTPUTS)


def test_modal_truncation_keeps_the_rigid_and_the_lowest_modes(arm, full):
    reduced = modal_truncation(full, flexible_modes=3)
    assert reduced.n_states == 2 * (2 + 3)
    assert reduced.state_names[:2] == ("eta_1", "eta_2") and reduced.state_names[5] == "deta_1"
    free = natural_modes(arm, motors="free", count=3)
    f, zeta = reduced.oscillatory_modes()
    # proportional damping: the modal projection decouples exactly, the modes stay those of the full arm
    np.testing.assert_allclose(f, free.frequencies_hz, rtol=1e-8)
    np.testing.assert_allclose(zeta, damping_ratios(arm, free), rtol=1e-8)
    assert np.count_nonzero(np.abs(reduced.poles()) < 1e-6) == 4  # two double zeros: the rigid modes
    # the projection maps full states onto the reduced ones: a state made of kept modes comes back unchanged
    x = np.random.default_rng(5).normal(size=reduced.n_states)
    V = np.linalg.pinv(reduced.projection)
    np.testing.assert_allclose(reduced.projection @ (V @ x), x, atol=1e-9)


def test_modal_truncation_error_falls_with_the_modes_kept(full, arm):
    f1 = natural_modes(arm, motors="free", count=1).frequencies_hz[0]
    omega = 2 * np.pi * np.geomspace(0.2 * f1, 5 * f1, 60)
    errors = [frequency_response_error(full, modal_truncation(full, flexible_modes=k), omega).max() for k in (2, 6, 14)]
    assert errors[0] > errors[1] > errors[2]
    assert frequency_response_error(full, modal_truncation(full, flexible_modes=14), omega).max() < 1e-9  # all modes


def test_modal_truncation_rejects_bad_counts(full):
    with pytest.raises(ValueError, match="flexible_modes must be an integer from 1 to 14"):
        modal_truncation(full, flexible_modes=15)


def test_balanced_truncation_beats_modal_at_equal_order(full, arm):
    pytest.importorskip("control")
    pytest.importorskip("slycot")
    f1 = natural_modes(arm, motors="free", count=1).frequencies_hz[0]
    omega = 2 * np.pi * np.geomspace(0.2 * f1, 20 * f1, 80)
    modal = modal_truncation(full, flexible_modes=6)
    balanced = balanced_truncation(full, order=modal.n_states)
    assert balanced.n_states == modal.n_states
    assert np.count_nonzero(np.abs(balanced.poles()) < 1e-6) == 4  # rigid modes kept
    assert frequency_response_error(full, balanced, omega).max() < frequency_response_error(full, modal, omega).max()


def test_balanced_truncation_names_the_extra_without_slycot(full, monkeypatch):
    monkeypatch.setitem(sys.modules, "slycot", None)
    with pytest.raises(ImportError, match=r"pip install 'flexarm-pin\[balanced\]'"):
        balanced_truncation(full, order=10)


def test_without_python_control_the_design_tools_work(arm, monkeypatch):
    """Only to_control and balanced truncation need python-control: the rest is numpy and scipy."""
    monkeypatch.setitem(sys.modules, "control", None)
    monkeypatch.setitem(sys.modules, "slycot", None)
    from flexarm_pin.design.lqg import MEASURED, design_lqg
    from flexarm_pin.design.shapers import zvd

    lin = linearize(arm, outputs=(*MEASURED, "tip_position"))
    reduced = modal_truncation(lin, flexible_modes=4)
    design = design_lqg(
        reduced, n_measured=4, sample_time=1e-3, performance={"tip_x": 1e4, "tip_y": 1e4},
        input_weight=1e-2, torque_noise=0.2, measurement_noise=[1e-4, 1e-4, 1e-3, 1e-3],
    )  # fmt: skip
    assert np.abs(design.closed_loop_poles()).max() < 1.0
    f, zeta = reduced.oscillatory_modes()
    assert zvd(f[0], zeta[0]).residual_vibration(f[0], zeta[0]) < 1e-12
    assert damping_ratios(arm, natural_modes(arm, count=2)).shape == (2,)
    with pytest.raises(ImportError, match=r"flexarm-pin\[control\]"):
        lin.to_control()
