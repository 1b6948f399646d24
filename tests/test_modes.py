"""Natural modes (flexarm_pin.model.modes) and ``flexarm modes``: the eigenproblem against a
hand-derived one, Rayleigh's interlacing of locked and free motors, and the clamped-free
frequencies of one paper link against Euler-Bernoulli (both discretizations, n = 5 .. 200)."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
from analytical import cumsum_jacobian, lumped_chain

from flexarm_pin.cli import main
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.modes import damping_ratios, mode_deflections, moving_dofs, natural_modes
from flexarm_pin.model.params import ArmParams, LinkParams, PayloadParams
from flexarm_pin.validation import PAPER_PAYLOAD, cantilever_convergence, single_link
from flexarm_pin.validation.beam_theory import cantilever_modes

PAPER_LINK = LinkParams()


def hand_frequencies(arm_params: ArmParams, motors: str) -> np.ndarray:
    """All flexible frequencies, Hz, from analytical.py's Lagrangian linearized by hand.

    M_q = T^T M_Phi(0) T (Phi = T q); every spring joins consecutive rods, so its
    stiffness sits on the diagonal of K_q at the relative angle of the later rod.
    """
    chain = lumped_chain(arm_params)
    T = cumsum_jacobian(chain.n)
    M = T.T @ chain.mass_matrix(np.zeros(chain.n)) @ T
    K = np.zeros((chain.n, chain.n))
    for s in chain.springs:
        assert s.b == s.a + 1
        K[s.b, s.b] += s.stiffness
    keep = np.arange(chain.n)
    if motors == "locked":
        keep = np.setdiff1d(keep, [m.driven for m in chain.motors])
    omega2 = np.linalg.eigvals(np.linalg.solve(M[np.ix_(keep, keep)], K[np.ix_(keep, keep)])).real
    omega2 = np.sort(omega2)[np.count_nonzero(np.diag(K)[keep] == 0.0) :]
    return np.sqrt(omega2) / (2 * np.pi)


@pytest.fixture(params=["three_link_arm", "mixed_arm"])
def arm_params(request) -> ArmParams:
    return request.getfixturevalue(request.param)


@pytest.mark.parametrize("motors", ["locked", "free"])
def test_frequencies_equal_hand_derived_linearization(arm_params, motors):
    arm = ArmModel.from_params(arm_params)
    expected = hand_frequencies(arm_params, motors)
    modes = natural_modes(arm, motors=motors)
    assert modes.frequencies_hz.shape == expected.shape
    np.testing.assert_allclose(modes.frequencies_hz, expected, rtol=1e-9)


@pytest.mark.parametrize("motors", ["locked", "free"])
def test_shapes_solve_the_generalized_eigenproblem(arm_params, motors):
    arm = ArmModel.from_params(arm_params)
    modes = natural_modes(arm, count=6, motors=motors)
    M = pin.crba(arm.model, arm.model.createData(), arm.neutral())
    K = np.diag(arm.stiffness)
    dofs = moving_dofs(arm, motors=motors)
    phi = modes.shapes[dofs]
    Md, Kd = M[np.ix_(dofs, dofs)], K[np.ix_(dofs, dofs)]
    np.testing.assert_allclose(phi.T @ Md @ phi, np.eye(6), atol=1e-10)
    np.testing.assert_allclose(Kd @ phi, Md @ phi * modes.omega**2, rtol=1e-8, atol=1e-8 * np.max(np.abs(Kd @ phi)))
    assert np.all(np.diff(modes.frequencies_hz) > 0)
    np.testing.assert_allclose(modes.frequencies_hz, modes.omega / (2 * np.pi))
    if motors == "locked":
        assert np.all(modes.shapes[arm.motor_v] == 0.0)
    assert np.all(phi[np.argmax(np.abs(phi), axis=0), np.arange(6)] > 0)


def test_locked_and_free_interlace(three_link_arm):
    """Rayleigh's theorem of constraint: with N motors locked, w_j(free) <= w_j(locked) <= w_{j+N}(free),
    the free spectrum counting its N rigid modes (zero)."""
    arm = ArmModel.from_params(three_link_arm)
    n = arm.n_motors
    locked = natural_modes(arm, motors="locked").frequencies_hz
    free = np.concatenate([np.zeros(n), natural_modes(arm, motors="free").frequencies_hz])
    assert len(free) == len(locked) + n
    assert np.all(free[: len(locked)] <= locked * (1 + 1e-12))
    assert np.all(locked <= free[n:] * (1 + 1e-12))


def test_a_huge_hub_inertia_makes_free_motors_locked():
    link = replace(PAPER_LINK, segments=12, hub_inertia=1e7)
    arm = ArmModel.from_params(ArmParams(links=(link,), payload=PayloadParams(0.0, 0.0)))
    free = natural_modes(arm, count=3, motors="free").frequencies_hz
    locked = natural_modes(arm, count=3, motors="locked").frequencies_hz
    np.testing.assert_allclose(free, locked, rtol=1e-6)


def test_mode_deflections_are_the_linearized_kinematics(three_link_arm):
    arm = ArmModel.from_params(three_link_arm)
    modes = natural_modes(arm, count=2)
    x, w = mode_deflections(arm, modes.shapes)
    eps = 1e-7
    points = arm.nodes(arm.neutral())[:, :2]
    np.testing.assert_allclose(x, points[:, 0], atol=1e-15)
    for k in range(2):
        moved = arm.nodes(eps * modes.shapes[:, k])[:, :2]
        np.testing.assert_allclose(w[:, k], moved[:, 1] / eps, rtol=1e-5, atol=1e-9)


def test_first_mode_shape_is_the_euler_bernoulli_one():
    arm = single_link(segments=99, discretization="second_order")
    x, w = mode_deflections(arm, natural_modes(arm, count=1).shapes)
    b = cantilever_modes(length=PAPER_LINK.length, mass=PAPER_LINK.mass, EI=PAPER_LINK.EI, count=1).beta_L[0]
    s = b * x / PAPER_LINK.length
    sigma = (np.cosh(b) + np.cos(b)) / (np.sinh(b) + np.sin(b))
    exact = np.cosh(s) - np.cos(s) - sigma * (np.sinh(s) - np.sin(s))
    np.testing.assert_allclose(w[:, 0] / w[-1, 0], exact / exact[-1], atol=2e-4)


def test_bad_arguments_are_named():
    arm = single_link(segments=4, discretization="paper")
    with pytest.raises(ValueError, match="motors"):
        natural_modes(arm, motors="clamped")
    with pytest.raises(ValueError, match="count must be an integer from 1 to 3"):
        natural_modes(arm, count=4)
    with pytest.raises(ValueError, match="no flexible mode"):
        natural_modes(single_link(segments=1, discretization="paper"))


# --------------------------------------------------------------------------------------
# Clamped-free frequencies of one paper link (motor locked, hub clamped)
# --------------------------------------------------------------------------------------

FAST_SEGMENTS = (5, 10, 20, 40, 99)


def test_paper_discretization_is_first_order_one_percent_high():
    study = cantilever_convergence(discretization="paper", segments=FAST_SEGMENTS, count=1)
    error = 100 * study.relative_error[-1, 0]
    assert 0.95 <= error <= 1.08, f"mode 1 at 99 rods: {error:+.4f} %"
    assert 0.9 <= study.order[0] <= 1.1
    # the chain behaves like a beam shortened by half a rod: f ~ (L - eta/2)^-2, error ~ 1/n
    np.testing.assert_allclose(study.relative_error[-1, 0], 1 / 99, rtol=0.01)


@pytest.mark.parametrize("payload", [PayloadParams(0.0, 0.0), PayloadParams(0.1, 0.0)], ids=["no_tip_body", "tip_mass"])
def test_second_order_discretization_converges_at_second_order(payload):
    study = cantilever_convergence(discretization="second_order", segments=FAST_SEGMENTS, payload=payload)
    assert np.all((1.8 <= study.order) & (study.order <= 2.2)), study.order
    assert abs(study.relative_error[-1, 0]) <= 1e-4


def test_second_order_discretization_with_the_paper_payload():
    """The payload rides on its own body behind an end clamp of 2 EI/eta, as the hub does at the start."""
    study = cantilever_convergence(discretization="second_order", segments=FAST_SEGMENTS, payload=PAPER_PAYLOAD)
    assert np.all((1.8 <= study.order) & (study.order <= 2.2)), study.order


@pytest.mark.slow
@pytest.mark.parametrize("discretization", ["paper", "second_order"])
@pytest.mark.parametrize("payload", [PayloadParams(0.0, 0.0), PAPER_PAYLOAD], ids=["no_tip_body", "paper_payload"])
def test_frequency_orders_over_5_to_200_rods(discretization, payload):
    """The full convergence study (n = 5 .. 200), orders as in the report."""
    study = cantilever_convergence(discretization=discretization, payload=payload)
    if discretization == "paper":
        assert np.all((0.9 <= study.local_order[-1]) & (study.local_order[-1] <= 1.1)), study.local_order
        assert 0.9 <= study.order[0] <= 1.1
    else:  # with or without the payload (the end clamp carries it)
        assert np.all((1.8 <= study.order) & (study.order <= 2.2)), study.order


# --------------------------------------------------------------------------------------
# flexarm modes
# --------------------------------------------------------------------------------------


def test_cli_prints_the_contract_json(capsys):
    from threadpoolctl import threadpool_limits

    assert main(["modes", "--count", "3"]) == 0
    out = json.loads(capsys.readouterr().out)
    # as the CLI computes them, on one BLAS thread: the lowest of the 2 x 99 arm's frequencies move by
    # about 2e-7 (relative) with the order of the round-offs, so another thread count gives other digits
    with threadpool_limits(limits=1, user_api="blas"):
        expected = natural_modes(ArmModel.from_params(ArmParams()), count=3).frequencies_hz
    np.testing.assert_allclose(out["frequencies_hz"], expected, rtol=1e-12)
    assert out["motors"] == "locked"


def test_cli_reads_an_arm_file_with_free_motors(tmp_path):
    arm_toml = tmp_path / "arm.toml"
    arm_toml.write_text('[[links]]\nsegments = 8\ndiscretization = "second_order"\n[payload]\nmass = 0\ninertia = 0\n')
    done = subprocess.run(
        [sys.executable, "-m", "flexarm_pin.cli", "modes", str(arm_toml), "--count", "2", "--motors", "free"],
        capture_output=True,
        text=True,
        check=True,
    )
    out = json.loads(done.stdout)
    arm = single_link(segments=8, discretization="second_order")
    expected = natural_modes(arm, count=2, motors="free").frequencies_hz
    np.testing.assert_allclose(out["frequencies_hz"], expected, rtol=1e-12)


def test_cli_bad_count_is_one_line(tmp_path, capsys):
    arm_toml = tmp_path / "arm.toml"
    arm_toml.write_text("[[links]]\nsegments = 3\n")
    assert main(["modes", str(arm_toml), "--count", "9"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "count must be an integer from 1 to 2" in err


# --------------------------------------------------------------------------------------
# damping ratios and mode shapes
# --------------------------------------------------------------------------------------


def hand_damping_ratios(arm_params: ArmParams, motors: str, count: int) -> np.ndarray:
    """zeta of the lowest underdamped modes of M q'' + C q' + K q = 0 from analytical.py's chain."""
    chain = lumped_chain(arm_params)
    T = cumsum_jacobian(chain.n)
    M = T.T @ chain.mass_matrix(np.zeros(chain.n)) @ T
    K, C = np.zeros((chain.n, chain.n)), np.zeros((chain.n, chain.n))
    for s in chain.springs:
        K[s.b, s.b] += s.stiffness
        C[s.b, s.b] += s.damping
    keep = np.arange(chain.n)
    if motors == "locked":
        keep = np.setdiff1d(keep, [m.driven for m in chain.motors])
    m = len(keep)
    Mi = np.linalg.inv(M[np.ix_(keep, keep)])
    A = np.block([[np.zeros((m, m)), np.eye(m)], [-Mi @ K[np.ix_(keep, keep)], -Mi @ C[np.ix_(keep, keep)]]])
    lam = np.linalg.eigvals(A)
    lam = lam[lam.imag > 1e-9]
    lam = lam[np.argsort(np.abs(lam))][:count]
    return -lam.real / np.abs(lam)


@pytest.mark.parametrize("motors", ["locked", "free"])
def test_damping_ratios_equal_the_hand_derived_damped_eigenproblem(arm_params, motors):
    """The three links differ in c / kappa: the damping is not proportional, the modes couple."""
    arm = ArmModel.from_params(arm_params)
    modes = natural_modes(arm, count=6, motors=motors)
    np.testing.assert_allclose(damping_ratios(arm, modes), hand_damping_ratios(arm_params, motors, 6), rtol=1e-8)


def test_proportional_damping_gives_zeta_c_over_kappa_omega_over_two():
    """One c / kappa on every spring (the paper's arm): C = (c / kappa) K, zeta = (c / kappa) omega / 2."""
    link = LinkParams(segments=12)
    arm = ArmModel.from_params(ArmParams(links=(link, link)))
    modes = natural_modes(arm, count=8)
    beta = link.damping / link.spring_stiffness
    np.testing.assert_allclose(damping_ratios(arm, modes), beta * modes.omega / 2, rtol=1e-9)
    undamped = ArmModel.from_params(ArmParams(links=(replace(link, damping=0.0),) * 2))
    assert np.abs(damping_ratios(undamped, natural_modes(undamped, count=3))).max() < 1e-12


def test_cli_reports_damping_ratios_and_plots_the_shapes(tmp_path, capsys):
    arm_toml = tmp_path / "arm.toml"
    arm_toml.write_text("[[links]]\nsegments = 6\n[[links]]\nsegments = 5\n")
    assert main(["modes", str(arm_toml), "--count", "3", "--plot", str(tmp_path / "fig")]) == 0
    out = json.loads(capsys.readouterr().out)
    arm = ArmModel.from_params(ArmParams(links=(LinkParams(segments=6), LinkParams(segments=5))))
    modes = natural_modes(arm, count=3)
    np.testing.assert_allclose(out["frequencies_hz"], modes.frequencies_hz, rtol=1e-12)
    np.testing.assert_allclose(out["damping_ratios"], damping_ratios(arm, modes), rtol=1e-12)
    assert (tmp_path / "fig" / "mode_shapes.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (tmp_path / "file").write_text("")
    assert main(["modes", "--plot", str(tmp_path / "file")]) == 2
    assert "is not a directory" in capsys.readouterr().err
