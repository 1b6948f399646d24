"""The package-level API: the short form gives the numbers of the explicit one, results know their reach."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import flexarm_pin as fa
from flexarm_pin.control.controllers import JointPD, JointReference, TorqueTable
from flexarm_pin.control.rigid import rigid_torques
from flexarm_pin.control.trajectories import ends_desired, joint_desired, linear_path
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import paper_arm
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.simulation.feedback import ControllerSum
from flexarm_pin.simulation.integrate import simulate
from flexarm_pin.simulation.results import RunResult


@pytest.fixture(scope="module")
def short_form():
    """docs/api.md's example, as written there."""
    arm = fa.ArmModel.from_params(fa.paper_arm(segments=20))
    path = fa.linear_path.for_arm(arm)
    ctrl = fa.RigidFeedforward(arm, path) + fa.JointPD.tracking(arm, path, kp=(25, 22), kd=(4.2, 2.2))
    run = fa.simulate(
        arm,
        ctrl,
        duration=path.duration,
        disturbances=fa.Disturbances.paper(),
        desired=path,
    )
    return arm, path, run


def test_short_form_gives_the_numbers_of_the_explicit_one(short_form):
    _, _, run = short_form
    # the explicit form, every step spelt out with the module-level names
    arm = ArmModel.from_params(paper_arm(segments=20))
    path = linear_path(0.5, 0.5)
    t = np.arange(0, path.duration + 1e-9, 1e-3)
    theta, dtheta, _ = joint_desired(path, t)
    feedforward = TorqueTable(t, rigid_torques(arm, path, t))
    feedback = JointPD(JointReference(t, theta, dtheta), arm.motor_v, kp=[25, 22], kd=[4.2, 2.2])
    ctrl = ControllerSum((feedforward, feedback))
    long = simulate(arm, duration=path.duration, controller=ctrl, disturbances=Disturbances.paper())
    assert run.status == "ok" and len(run.t) == len(long.t) == 1501
    # the two forms build their inputs with different roundings: angles agree to 1e-14 rad; the friction
    # states (k_f = 1000 N m/rad times an angle while a motor sticks), the torques and rates to a few 1e-12
    for name, atol in (("t", 1e-12), ("q", 1e-12), ("v", 1e-11), ("z", 1e-11), ("u", 1e-11), ("ends", 1e-12)):
        np.testing.assert_allclose(getattr(run, name), getattr(long, name), rtol=0, atol=atol, err_msg=name)
    tip = arm.ends_trajectory(long.q)[:, -1]
    np.testing.assert_allclose(run.tip, tip, rtol=0, atol=1e-12)
    error = np.linalg.norm(tip - ends_desired(path, long.t)[:, -1], axis=1) / 1.0  # l1 + l2 = 1 m
    np.testing.assert_allclose(run.relative_tip_error(), error, rtol=0, atol=1e-12)
    assert 0.005 < np.max(error) < 0.5  # the closed loop tracks, but the flexible arm does deflect


def test_the_short_form_saves_the_contract_keys(short_form, tmp_path):
    _, _, run = short_form
    run.save(tmp_path / "run.npz")
    with np.load(tmp_path / "run.npz") as f:
        keys = set(f.files)
        np.testing.assert_array_equal(f["tau"], run.u)  # the commanded motor torques, CONTRACT.md's "tau"
        meta = json.loads(str(f["meta"]))
    assert {"t", "q", "v", "tau", "ends", "ends_desired"} <= keys and "u" not in keys
    signals = {"drive_torque", "root_moment", "deflection", "tip_acceleration"}  # what a lab measures
    assert keys == {"t", "q", "v", "tau", "ends", "ends_desired", "z", "urdf", "meta"} | signals
    assert meta["reach"] == run.reach and meta["n_steps"] == run.n_steps and meta["status"] == "ok"
    back = RunResult.load(tmp_path / "run.npz")
    for name in ("t", "q", "v", "z", "u", "ends", "ends_desired"):
        np.testing.assert_array_equal(getattr(back, name), getattr(run, name))
    assert (back.reach, back.n_steps, back.status, back.urdf) == (
        run.reach,
        run.n_steps,
        run.status,
        run.urdf,
    )
    np.testing.assert_array_equal(back.relative_tip_error(), run.relative_tip_error())


def test_relative_error_of_a_bent_start_is_against_the_straight_reach(tmp_path):
    """Started folded (tip at 0.37 m from the base), the error is still divided by l1 + l2 = 0.8 m."""
    arm = ArmModel.from_params(
        fa.ArmParams(
            links=(
                fa.LinkParams(segments=4, length=0.5),
                fa.LinkParams(segments=4, length=0.3),
            )
        )
    )
    q0 = np.zeros(arm.nv)
    q0[arm.motor_v] = (0.3, 2.0)  # rad: link 2 folded back over link 1
    start = arm.ends(q0)[-1]
    assert np.linalg.norm(start) < 0.5  # far from the straight arm's 0.8 m
    path = linear_path.for_arm(arm, t_f=0.2, extension=0.05)
    run = simulate(arm, duration=path.duration, q0=q0, desired=path, output_dt=0.01)
    np.testing.assert_allclose(run.tip[0], start, atol=1e-15)
    assert run.reach == pytest.approx(0.8, rel=1e-15) == arm.reach
    np.testing.assert_allclose(run.relative_tip_error(), run.tip_error / 0.8, rtol=1e-15)
    assert not np.allclose(run.relative_tip_error(), run.tip_error / np.linalg.norm(start))
    run.save(tmp_path / "bent.npz")
    assert RunResult.load(tmp_path / "bent.npz").reach == run.reach


def test_a_run_file_without_reach_gets_it_from_its_urdf(short_form, tmp_path):
    """Files written before runs recorded their reach (meta with "steps", no "reach") still load."""
    _, _, run = short_form
    meta = {"status": "ok", "steps": 7, "wall_time_s": 1.0}
    np.savez(
        tmp_path / "old.npz",
        t=run.t,
        q=run.q,
        v=run.v,
        tau=run.u,
        ends=run.ends,
        urdf=np.array(run.urdf),
        meta=np.array(json.dumps(meta)),
    )
    back = RunResult.load(tmp_path / "old.npz")
    assert back.reach == pytest.approx(1.0, rel=1e-15) and back.n_steps == 7
    np.testing.assert_array_equal(back.z, 0.0)


def test_controllers_add_with_plus():
    t = np.linspace(0.0, 1.0, 11)
    a = TorqueTable(t, np.column_stack([t, -t]))
    b = TorqueTable(t, np.column_stack([t**2, np.ones_like(t)]))
    pd = JointPD(
        JointReference(t, np.zeros((11, 2)), np.zeros((11, 2))),
        [0, 2],
        kp=(1.0, 2.0),
        kd=(0.1, 0.2),
    )
    total = a + b + pd
    assert isinstance(total, ControllerSum) and total.parts == (
        a,
        b,
        pd,
    )  # sums flatten
    assert (pd + (a + b)).parts == (pd, a, b)
    q, v = np.array([0.1, 0.0, -0.2]), np.array([1.0, 0.0, 2.0])
    np.testing.assert_array_equal(total(0.35, q, v), a(0.35) + b(0.35) + pd(0.35, q, v))
    np.testing.assert_array_equal(total.feedback_gains()[1], [1.0, 2.0])
    with pytest.raises(TypeError):
        a + 1.0


def test_every_name_of_the_api_resolves():
    for name in fa.__all__:
        assert getattr(fa, name) is not None, name
    assert set(fa.__all__) <= set(dir(fa))
    with pytest.raises(AttributeError, match="no attribute 'simulate_pd'"):
        fa.simulate_pd  # noqa: B018


def test_paths_for_an_arm_take_its_link_lengths():
    arm = ArmModel.from_params(
        fa.ArmParams(
            links=(
                fa.LinkParams(segments=3, length=0.4),
                fa.LinkParams(segments=2, length=0.7),
            )
        )
    )
    assert arm.link_lengths == pytest.approx((0.4, 0.7), rel=1e-15)
    path = fa.parabolic_path.for_arm(arm, t_f=2.0)
    assert (path.kind, path.l1, path.t_f) == (
        "parabolic",
        pytest.approx(0.4),
        2.0,
    ) and path.l2 == pytest.approx(0.7)
    with pytest.raises(ValueError, match="two-link arm"):
        fa.linear_path.for_arm(ArmModel.from_params(fa.ArmParams(links=(fa.LinkParams(segments=2),))))


def test_a_measured_signal_field_is_saved_and_loaded_under_its_name(short_form, tmp_path):
    """A further optional array field of RunResult (a measured signal) needs no code in save or load."""
    from dataclasses import dataclass

    @dataclass(frozen=True, eq=False)
    class WithSignal(RunResult):
        motor_current: np.ndarray | None = None  # (K, N), A

    _, _, run = short_form
    signal = np.sin(run.t)[:, None] * np.array([1.0, -2.0])
    WithSignal(**{f: getattr(run, f) for f in run.__dataclass_fields__}, motor_current=signal).save(tmp_path / "s.npz")
    back = WithSignal.load(tmp_path / "s.npz")
    np.testing.assert_array_equal(back.motor_current, signal)
    assert RunResult.load(tmp_path / "s.npz").reach == run.reach  # older readers ignore the field


def test_the_straight_arm_measures_need_no_data_and_belong_to_their_own_arm(monkeypatch):
    """reach, link_lengths and gravity_torque_scale come from the joint placements, equal to Pinocchio's
    forward kinematics of the straight arm, without a Data (0.27 GB at nv = 198), never another arm's."""
    built = []
    create = ArmModel.create_data
    monkeypatch.setattr(ArmModel, "create_data", lambda self: built.append(self) or create(self))
    short, long = (
        ArmModel.from_params(fa.ArmParams(links=(fa.LinkParams(segments=3, length=a), fa.LinkParams(segments=2, length=b))))
        for a, b in ((0.4, 0.7), (0.9, 0.2))
    )
    hanging = ArmModel.from_params(dataclasses.replace(paper_arm(segments=2), gravity=(0.0, -9.81)))
    for arm, lengths in ((short, (0.4, 0.7)), (long, (0.9, 0.2)), (hanging, (0.5, 0.5))):
        assert arm.link_lengths == pytest.approx(lengths, rel=1e-15)
        assert arm.reach == pytest.approx(sum(lengths), rel=1e-15)
    weight = 9.81 * sum(inertia.mass for inertia in hanging.model.inertias)
    assert hanging.gravity_torque_scale == pytest.approx(weight * 1.0, rel=1e-12)  # the straight arm's farthest node: 1 m
    assert built == []
    mixed = ArmModel.from_params(
        fa.ArmParams(links=(fa.LinkParams(rigid=True), fa.LinkParams(segments=5, discretization="second_order")))
    )
    for arm in (short, hanging, mixed):  # the same products as forwardKinematics: equal, not close
        data = arm.model.createData()
        nodes, ends = arm.nodes(arm.neutral(), data), arm.ends(arm.neutral(), data)
        assert arm.reach == float(np.linalg.norm(nodes[-1]))
        lengths = np.linalg.norm(np.diff(np.vstack([[0.0, 0.0], ends]), axis=0), axis=1)
        assert arm.link_lengths == tuple(float(x) for x in lengths)
        weight = sum(i.mass for i in arm.model.inertias) * float(np.linalg.norm(arm.model.gravity.linear[:2]))
        assert arm.gravity_torque_scale == weight * float(np.max(np.linalg.norm(nodes[:, :2], axis=1)))
