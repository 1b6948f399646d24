"""Sampled LQG with strain feedback (flexarm_pin.design.lqg, flexarm_pin.studies.lqg_study): gains against
python-control's dlqr and dlqe, the separation principle, the sample-and-hold semantics of
the controller, and closed loops on the nonlinear arm with friction and cogging."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.linalg

from flexarm_pin.config.files import with_segments
from flexarm_pin.design.linear import linearize, motor_configuration
from flexarm_pin.design.lqg import MEASURED, LQGController, LQGDesignError, design_lqg, reference_states, unseen_modes
from flexarm_pin.design.reduce import modal_truncation
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams, LinkParams
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.studies.lqg_study import compare_on_line

NOISE = [1e-4, 1e-4, 1e-3, 1e-3]


@pytest.fixture(scope="module")
def arm() -> ArmModel:
    link = LinkParams(segments=6)
    return ArmModel.from_params(ArmParams(links=(link, link)))


@pytest.fixture(scope="module")
def design(arm):
    full = linearize(arm, q=motor_configuration(arm, [0.2, 1.0]), outputs=(*MEASURED, "tip_position"))
    reduced = modal_truncation(full, flexible_modes=4)
    return design_lqg(
        reduced, n_measured=4, sample_time=1e-3, performance={"tip_x": 1e4, "tip_y": 1e4, "theta_1": 1e2},
        input_weight=1e-2, torque_noise=0.2, measurement_noise=NOISE,
    )  # fmt: skip


def test_gains_equal_python_control(design):
    control = pytest.importorskip("control")
    model = design.model
    Cz = model.C[[model.output_names.index(n) for n in ("tip_x", "tip_y", "theta_1")]]
    Q = Cz.T @ np.diag([1e4, 1e4, 1e2]) @ Cz + 1e-6 * np.eye(model.n_states)
    Q = (Q + Q.T) / 2
    K, _, _ = control.dlqr(design.Ad, design.Bd, Q, 1e-2 * np.eye(2))
    np.testing.assert_allclose(design.K, K, rtol=1e-6, atol=1e-9 * np.abs(K).max())
    Wn = 0.04 * design.Bd @ design.Bd.T + 1e-12 * np.eye(model.n_states)
    Wn = (Wn + Wn.T) / 2  # python-control insists on exact symmetry
    L_predictor, _, _ = control.dlqe(design.Ad, np.eye(model.n_states), design.measurement_matrix, Wn, np.diag(np.square(NOISE)))
    np.testing.assert_allclose(design.Ad @ design.L, L_predictor, rtol=1e-6, atol=1e-9 * np.abs(L_predictor).max())


def test_closed_loop_poles_are_the_separation_principle(design):
    """On its own model the loop's poles are those of A - B K and of the estimator A - A L C."""
    poles = np.sort_complex(design.closed_loop_poles(design.model))
    expected = np.concatenate([
        np.linalg.eigvals(design.Ad - design.Bd @ design.K),
        np.linalg.eigvals(design.Ad - design.Ad @ design.L @ design.measurement_matrix),
    ])  # fmt: skip
    np.testing.assert_allclose(poles, np.sort_complex(expected), atol=1e-8)
    assert np.abs(poles).max() < 1.0


def test_controller_samples_and_holds(design, arm):
    t = np.linspace(0.0, 1.0, 11)
    theta = np.zeros((11, 2))
    ref = reference_states(design.model, arm, t, theta, theta)
    controller = LQGController(design, arm, reference_state=ref)
    q = motor_configuration(arm, [0.25, 1.0])  # off the design point: a non-zero correction
    v = np.zeros(arm.nv)
    u0 = controller(0.0, q, v)
    assert np.abs(u0).max() > 0
    assert np.array_equal(controller(0.0009, q + 0.1, v), u0)  # same sample: held
    u2 = controller(0.0021, q, v)  # two more updates with this state
    assert np.array_equal(controller(0.0005, q, v), u0)  # back in time (a rejected step): the stored value
    controller.reset()
    assert np.array_equal(controller(0.0, q, v), u0)
    assert not np.array_equal(u2, u0)
    # Well-posed designs (reduced, detectable) whose first outputs are not MEASURED in MEASURED's order:
    # design_lqg accepts them, the controller, which reads the sensors in MEASURED's order, refuses them.
    for outputs, n_measured in (
        (("root_moments", "motor_angles", "tip_position"), 4),  # the same sensors, another order
        (("motor_angles", "tip_position"), 2),  # the encoders alone
    ):
        model = modal_truncation(linearize(arm, q=motor_configuration(arm, [0.2, 1.0]), outputs=outputs), flexible_modes=4)
        bad = design_lqg(
            model, n_measured=n_measured, sample_time=1e-3, performance={"tip_x": 1.0}, input_weight=1.0,
            torque_noise=0.1, measurement_noise=[1e-3] * n_measured,
        )  # fmt: skip
        assert np.abs(bad.closed_loop_poles()).max() < 1.0
        with pytest.raises(ValueError, match="the LQG measures"):
            LQGController(bad, arm, reference_state=ref)


def test_unseen_modes_is_the_pbh_test():
    """A sampled double integrator (z = 1, twice) and a decaying mode: position sensing sees the
    integrator, rate sensing misses its position, and an unseen decaying mode does not count."""
    T = 1e-3
    A = np.array([[1.0, T, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.5]])
    assert unseen_modes(A, np.array([[1.0, 0.0, 0.0]])).size == 0
    missed = unseen_modes(A, np.array([[0.0, 1.0, 1.0]]))
    np.testing.assert_allclose(missed, [1.0], atol=1e-12)
    assert unseen_modes(A, np.zeros((1, 3))).size == 2
    assert unseen_modes(A.T, np.array([[0.0, 1.0, 0.0]])).size == 0  # a force on the rate reaches both: stabilizable
    assert unseen_modes(A.T, np.array([[0.0, 0.0, 1.0]])).size == 2


@pytest.fixture(scope="module")
def lqg_arguments(arm):
    full = linearize(arm, q=motor_configuration(arm, [0.2, 1.0]), outputs=(*MEASURED, "tip_position"))
    model = modal_truncation(full, flexible_modes=4)
    return dict(
        model=model, n_measured=4, sample_time=1e-3, performance={"tip_x": 1e4, "theta_1": 1e2}, input_weight=1e-2,
        torque_noise=0.2, measurement_noise=NOISE,
    )  # fmt: skip


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"n_measured": 0}, "n_measured must be an integer from 1 to 6"),
        ({"n_measured": 7}, "n_measured must be an integer from 1 to 6"),
        ({"n_measured": 2.0}, "n_measured must be an integer"),
        ({"n_measured": True}, "n_measured must be an integer"),
        ({"measurement_noise": NOISE[:3]}, "measurement_noise must have n_measured = 4 entries"),
        ({"measurement_noise": [1e-4, 0.0, 1e-3, 1e-3]}, "measurement_noise must be positive"),
        ({"measurement_noise": [1e-4, np.nan, 1e-3, 1e-3]}, "measurement_noise must be positive"),
        ({"sample_time": 0.0}, "sample_time must be positive"),
        ({"sample_time": np.inf}, "sample_time must be positive"),
        ({"sample_time": "1ms"}, "sample_time must be a positive number"),
        ({"input_weight": -1.0}, "input_weight must be positive"),
        ({"state_weight": 0.0}, "state_weight must be positive"),
        ({"torque_noise": -0.1}, "torque_noise must be finite and >= 0"),
        ({"performance": {"tip_x": 0.0}}, r"performance\['tip_x'\] must be positive"),
        ({"performance": {"tip_z": 1.0}}, "performance names unknown output 'tip_z'"),
        ({"performance": [("tip_x", 1.0)]}, "performance must be a dict"),
    ],
)
def test_design_lqg_names_a_bad_argument_before_solving(lqg_arguments, monkeypatch, change, message):
    def no_solve(*args, **kwargs):
        raise AssertionError("a Riccati equation was solved before the arguments were checked")

    monkeypatch.setattr(scipy.linalg, "solve_discrete_are", no_solve)
    with pytest.raises(LQGDesignError, match=message) as caught:
        design_lqg(**{**lqg_arguments, **change})
    assert "\n" not in str(caught.value)


def test_design_lqg_refuses_undetectable_and_unstabilizable_models(arm, lqg_arguments, monkeypatch):
    """Straight, the tip's y is one combination of the two rigid rotations and its x none: the tip
    alone misses a rigid mode.  Without the second motor's torque the momentum conjugate to its
    joint is kept: a rigid mode that nothing reaches.  All are found before any Riccati solve."""

    def no_solve(*args, **kwargs):
        raise AssertionError("a Riccati equation was solved on an ill-posed model")

    monkeypatch.setattr(scipy.linalg, "solve_discrete_are", no_solve)
    tip_first = modal_truncation(linearize(arm, outputs=("tip_position", *MEASURED)), flexible_modes=4)
    with pytest.raises(LQGDesignError, match=r"not detectable: the measured outputs \(tip_x, tip_y\) do not see") as caught:
        design_lqg(**{**lqg_arguments, "model": tip_first, "n_measured": 2, "measurement_noise": [1e-3, 1e-3]})
    assert "mode(s) at z = 1, 1;" in str(caught.value)  # the rigid pair of the double integrators
    with pytest.raises(LQGDesignError, match="not detectable"):  # the unreduced model: the same, not a solver failure
        design_lqg(**{**lqg_arguments, "model": linearize(arm, outputs=("tip_position", "motor_angles")), "n_measured": 2,
                      "measurement_noise": [1e-3, 1e-3]})  # fmt: skip
    model = lqg_arguments["model"]
    one_motor = dataclasses.replace(model, B=model.B * np.array([1.0, 0.0]), D=model.D * np.array([1.0, 0.0]))
    with pytest.raises(LQGDesignError, match="not stabilizable: the motor torques do not reach"):
        design_lqg(**{**lqg_arguments, "model": one_motor})
    # the stiction spring's state: d/dt (tau_f - k_f theta) = k_f v - k_f v = 0 whatever the torques,
    # an offset that no input moves (scipy's solver returns a solution whose loop keeps |z| = 1 there)
    with_friction = linearize(arm, q=motor_configuration(arm, [0.2, 1.0]), outputs=(*MEASURED, "tip_position"),
                              disturbances=Disturbances.paper())  # fmt: skip
    with pytest.raises(LQGDesignError, match=r"not stabilizable: .* at z = 1, 1$"):
        design_lqg(**{**lqg_arguments, "model": with_friction})


@pytest.mark.parametrize("failure", [np.linalg.LinAlgError, RuntimeError, "nan"])
def test_a_riccati_failure_is_our_error_whatever_the_solver_does(lqg_arguments, monkeypatch, failure):
    """Whatever a scipy version raises (or returns) when a Riccati solve fails, design_lqg says which one."""
    solve = scipy.linalg.solve_discrete_are
    calls = []

    def second_fails(a, b, q, r):
        calls.append(1)
        if len(calls) == 1:
            return solve(a, b, q, r)
        if failure == "nan":
            return np.full_like(q, np.nan)
        raise failure("Failed to find a finite solution.")

    monkeypatch.setattr(scipy.linalg, "solve_discrete_are", second_fails)
    with pytest.raises(
        LQGDesignError, match=r"the Kalman filter \(estimator\) Riccati equation .*likely cause: .*not detectable"
    ):
        design_lqg(**lqg_arguments)
    assert len(calls) == 2


def test_a_riccati_solution_that_does_not_stabilize_is_refused(lqg_arguments, monkeypatch):
    """P = 0 is a finite answer but gives K = 0: the loop is the open arm, whose rigid modes stay at z = 1."""
    monkeypatch.setattr(scipy.linalg, "solve_discrete_are", lambda a, b, q, r: np.zeros_like(q))
    with pytest.raises(LQGDesignError, match=r"the LQR gain does not stabilize the model \(spectral radius 1"):
        design_lqg(**lqg_arguments)


def test_lqg_on_the_nonlinear_arm_beats_plain_pd():
    """2 x 10 rods, the straight line, friction and cogging: a stable loop, smaller tip error and torques."""
    rows, runs, design = compare_on_line(with_segments(ArmParams(), segments=[10]))
    by = {r.controller: r for r in rows}
    lqg, pd = by["tau_0 + LQG"], by["plain PD"]
    assert np.all(np.isfinite(runs["tau_0 + LQG"].q))
    assert lqg.max_rel_tip_error < 0.8 * pd.max_rel_tip_error
    assert max(lqg.peak_torque) < max(pd.peak_torque)
    assert np.abs(design.closed_loop_poles()).max() < 1.0


@pytest.mark.slow
def test_lqg_closes_a_stable_loop_on_the_paper_arm():
    """2 x 99 rods with friction and cogging (the study's case)."""
    rows, runs, _ = compare_on_line()
    by = {r.controller: r for r in rows}
    assert np.all(np.isfinite(runs["tau_0 + LQG"].q))
    assert by["tau_0 + LQG"].max_rel_tip_error < 0.8 * by["plain PD"].max_rel_tip_error
