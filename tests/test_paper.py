"""The paper pipeline (flexarm_pin.studies.paper, ``flexarm paper``, scripts/paper_*.py) on a small, fast case.

The central check: every number of summary.json is recomputed here from the saved runs.
"""

from __future__ import annotations

import itertools
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import trapezoid

from flexarm_pin.cli import main
from flexarm_pin.control.rigid import rigid_torques
from flexarm_pin.control.trajectories import joint_desired
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams, paper_arm
from flexarm_pin.preshape.shaping import welch_window
from flexarm_pin.simulation.results import RunResult
from flexarm_pin.simulation.stepping import Fixed
from flexarm_pin.studies import continuation, paper
from flexarm_pin.studies.case_result import CaseResult
from flexarm_pin.studies.paper import CHECKPOINT, RUN_FILES, case_path, run_case
from flexarm_pin.studies.paper_report import write_case_report

ROOT = Path(__file__).resolve().parents[1]
ARM = paper_arm(segments=6)
FAST = Fixed(4e-3, order=2)  # fixed steps: the small arm's runs take milliseconds
CASE = dict(arm=ARM, t_f=0.6, extension=0.2, degree=3, stepping=FAST)
SMALL_CLI = ["--segments", "4", "--t-f", "0.5", "--extension", "0.1", "--degree", "3", "--max-evaluations", "3", "--quiet"]


@pytest.fixture(scope="module")
def case_run(tmp_path_factory) -> tuple[Path, CaseResult]:
    out = tmp_path_factory.mktemp("linear")
    lines = []
    result = run_case("linear", **CASE, out_dir=out, progress=lines.append, report=write_case_report)
    assert any("iteration" in line for line in lines)
    return out, result


@pytest.fixture
def case_dir(case_run) -> tuple[Path, dict]:
    out, result = case_run
    return out, result.to_summary()


def load(out: Path) -> dict[str, RunResult]:
    return {name.removesuffix(".npz"): RunResult.load(out / name) for name in RUN_FILES}


def test_writes_the_contract_files(case_dir):
    out, summary = case_dir
    on_disk = json.loads((out / "summary.json").read_text())
    for key in (
        "max_rel_tip_error_preshaped_pd",
        "max_rel_tip_error_pd",
        "max_rel_tip_error_open_loop",
        "max_rel_tip_error_zvd_pd",
        "coefficients",
        "cost",
        "wall_time_s",
    ):
        assert key in on_disk, key
    assert on_disk == json.loads(json.dumps(summary))
    assert list(on_disk) == list(summary)  # summary.json in the order of CaseResult's fields

    assert on_disk["stepping"] == {"method": "imex-bdf2", "stepping": "Fixed", "dt": 4e-3, "order": 2}  # FAST, resolved
    assert on_disk["provenance"]["integrator"] == on_disk["stepping"] and len(on_disk["provenance"]["code_fingerprint"]) == 64
    assert on_disk["provenance"]["code_fingerprint"] in (out / "report.md").read_text().split("## Provenance")[1]
    for run in load(out).values():
        assert run.ends_desired is not None and run.ends_desired.shape == run.ends.shape
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert len(pngs) >= 5 and all((out / p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)
    report = (out / "report.md").read_text()
    assert "4.50 %" in report and "Table 1" in report and f"{100 * summary['max_rel_tip_error_pd']:.2f} %" in report
    assert "ZVD-shaped rigid torques and joint path + PD" in report
    assert f"{100 * summary['max_rel_tip_error_zvd_pd']:.2f} %" in report
    assert not (out / CHECKPOINT).exists()


def test_the_case_result_is_what_summary_json_holds(case_run):
    out, result = case_run
    on_disk = json.loads((out / "summary.json").read_text())
    assert CaseResult.from_summary(on_disk) == CaseResult.from_summary(json.loads(json.dumps(result.to_summary())))
    assert result.max_rel_tip_error("pd") == on_disk["max_rel_tip_error_pd"] and result.peak_torque_rigid is None
    assert "peak_torque_rigid" not in on_disk and on_disk["max_torque"] is None  # None kept where it is a value


def test_summary_is_recomputed_from_the_saved_runs(case_dir):
    out, s = case_dir
    runs = load(out)
    reach = ARM.reach
    for name in ("preshaped_pd", "pd", "open_loop", "zvd_pd", "rigid_open_loop"):
        run = runs[name]
        tip = np.linalg.norm(run.ends[:, -1] - run.ends_desired[:, -1], axis=1)
        assert s[f"max_rel_tip_error_{name}"] == pytest.approx(np.max(tip) / reach, rel=1e-12)
    # the flags: tau_0 alone is the rigid open-loop run, the pre-shaped one must be clearly below it
    rigid = runs["rigid_open_loop"]
    path = case_path("linear", ARM, t_f=0.6, extension=0.2)
    np.testing.assert_allclose(rigid.u, rigid_torques(ArmModel.from_params(ARM), path, rigid.t), atol=1e-9)
    assert s["effective"] == (s["max_rel_tip_error_open_loop"] <= 0.5 * s["max_rel_tip_error_rigid_open_loop"])
    assert s["converged"] == (s["optimization"]["status"] == "converged") and s["feasible"] and s["max_torque"] is None
    assert (not s["effective"]) == any("not clearly better than tau_0" in w for w in s["warnings"])

    # cost: eq. 16 by hand on the open-loop run, R = diag(10, 10, 100, 100)
    ol = runs["open_loop"]
    e = (ol.ends - ol.ends_desired).reshape(len(ol.t), 4)
    assert s["cost"] == pytest.approx(0.5 * trapezoid(e**2 @ np.array([10.0, 10.0, 100.0, 100.0]), ol.t), rel=1e-12)

    # coefficients: tau_0 + w(t) sum_h a_h t^h is the open loop's torque (eq. 17)
    arm = ArmModel.from_urdf(ol.urdf)
    path = case_path(s["case"], ARM, t_f=s["t_f"], extension=s["extension"])
    a = np.array(s["coefficients"])
    tau = rigid_torques(arm, path, ol.t) + welch_window(ol.t, t_f=s["t_f"])[:, None] * (
        ol.t[:, None] ** np.arange(a.shape[1]) @ a.T
    )
    np.testing.assert_allclose(ol.u, tau, atol=1e-9 * np.max(np.abs(tau)))

    # eq. 19: feedforward + PD on the open loop's motor angles and rates
    motor = arm.motor_v
    kp, kd, kd_pd = (np.array(s[k]) for k in ("kp", "kd", "kd_pd"))
    cl = runs["preshaped_pd"]
    want = ol.u + kp * (ol.q[:, motor] - cl.q[:, motor]) + kd * (ol.v[:, motor] - cl.v[:, motor])
    np.testing.assert_allclose(cl.u, want, atol=1e-9 * np.max(np.abs(want)))

    # plain PD on the rigid desired joint path, no feedforward
    pd = runs["pd"]
    theta, dtheta, _ = joint_desired(path, pd.t)
    want = kp * (theta - pd.q[:, motor]) + kd_pd * (dtheta - pd.v[:, motor])
    np.testing.assert_allclose(pd.u, want, atol=1e-9 * np.max(np.abs(want)))

    # ZVD + PD: the impulse train applied by hand (linear interpolation between samples, as tabulated
    # references are) to the rigid joint path and torques, then the PD of eq. 19
    zv = runs["zvd_pd"]
    shaper = zv.meta["shaper"]
    assert zv.t[-1] == pytest.approx(s["t_f"] + s["zvd"]["delay_s"] + s["extension"], abs=s["output_dt"])
    assert shaper["times_s"][-1] == pytest.approx(1.0 / (s["zvd"]["frequency_hz"] * np.sqrt(1 - s["zvd"]["damping_ratio"] ** 2)))
    th, dth, _ = joint_desired(path, zv.t)
    tau0 = rigid_torques(arm, path, zv.t)

    def delayed(x, ti):
        return np.column_stack([np.interp(zv.t - ti, zv.t, col) for col in x.T])

    theta_s = sum(a * delayed(th, ti) for a, ti in zip(shaper["amplitudes"], shaper["times_s"], strict=True))
    dtheta_s = sum(a * delayed(dth, ti) for a, ti in zip(shaper["amplitudes"], shaper["times_s"], strict=True))
    tau_s = sum(a * delayed(tau0, ti) for a, ti in zip(shaper["amplitudes"], shaper["times_s"], strict=True))
    want = tau_s + kp * (theta_s - zv.q[:, motor]) + kd * (dtheta_s - zv.v[:, motor])
    np.testing.assert_allclose(zv.u, want, atol=1e-9 * np.max(np.abs(want)))


def test_preshaping_beats_plain_pd_and_disturbances_act(case_dir):
    out, s = case_dir
    assert s["max_rel_tip_error_preshaped_pd"] < s["max_rel_tip_error_pd"]
    runs = load(out)
    assert np.max(np.abs(runs["preshaped_pd"].z)) > 0.05  # friction torque tau_f (N m) really acts
    assert np.all(runs["open_loop"].z == 0.0)
    assert s["optimization"]["status"] in ("converged", "stalled", "max_evaluations")


def test_run_case_without_out_dir_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = run_case("parabolic", **{**CASE, "degree": 2}, max_evaluations=2, workers=0)
    assert result.case == "parabolic" and result.coefficients is not None and len(result.coefficients) == 2
    assert list(tmp_path.iterdir()) == []


def test_an_interrupted_case_keeps_its_checkpoint_and_resumes(tmp_path):
    def stop(line):
        if "iteration   2" in line:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_case("linear", **CASE, out_dir=tmp_path, progress=stop)
    # this fast task starts on a slower rung of the continuation in t_f, which keeps its own checkpoint
    (saved,) = tmp_path.glob("optimize_checkpoint*.json")
    state = json.loads(saved.read_text())
    assert len(state["log"]) == 2 and not (tmp_path / "summary.json").exists()
    lines = []
    summary = run_case("linear", **CASE, out_dir=tmp_path, progress=lines.append)
    iterations = [line for line in lines if "iteration" in line]
    assert "iteration   3" in iterations[0]  # resumed where it stopped
    assert summary.continuation[0]["iterations"] >= 3
    assert not list(tmp_path.glob("optimize_checkpoint*.json"))


@pytest.mark.slow
def test_the_continuation_reaches_a_hard_fast_task_in_rungs_that_stay_in_the_good_basin():
    # The parabola in 0.35 s on 2 x 4 rods: tau_0 alone leaves the tip 43 % off.  Eight rungs down from
    # 0.85 s reach 0.48 s with J rising smoothly (0.13 -> 0.039); a jump from there straight to 0.35 s lands
    # in another basin (J = 0.77, open loop 35 %, not below half of tau_0's).
    arm = paper_arm(segments=4)
    summary = run_case("parabolic", arm=arm, t_f=0.35, extension=0.2, degree=6, stepping=FAST, workers=0)
    rungs = summary.continuation
    kept = [rung for rung in rungs if not rung.get("dropped")]
    assert kept[-1]["t_f"] == 0.35
    assert all(a["t_f"] > b["t_f"] for a, b in itertools.pairwise(kept))
    assert kept[-1]["cost"] <= continuation.CONTINUATION_GROWTH * kept[-2]["cost"]  # the final search stayed in the basin
    assert summary.effective and summary.converged  # open loop at most half of tau_0's off


@pytest.mark.slow
def test_a_rung_that_leaves_the_good_basin_is_dropped_for_a_shorter_step(monkeypatch):
    # The same task with a coarse continuation (t_f / 0.6 per rung, no shortening by the start's tracking):
    # the step from 0.97 s to 0.58 s lands at J = 0.62 against 0.062; kept, it leads to J = 3.2 at 0.35 s and
    # the result falls back to tau_0 alone (43 % off).
    monkeypatch.setattr(continuation, "CONTINUATION_FACTOR", 0.6)
    monkeypatch.setattr(continuation, "CONTINUATION_MIN_STEP", 0.5)
    arm = paper_arm(segments=4)
    summary = run_case("parabolic", arm=arm, t_f=0.35, extension=0.2, degree=6, stepping=FAST, workers=0)
    rungs = summary.continuation
    kept = [rung for rung in rungs if not rung.get("dropped")]
    assert len(kept) < len(rungs) and kept[-1]["t_f"] == 0.35
    assert all(a["t_f"] > b["t_f"] for a, b in itertools.pairwise(kept))
    assert all(b["cost"] <= continuation.CONTINUATION_GROWTH * a["cost"] for a, b in itertools.pairwise(kept))
    assert summary.effective


def test_cli_warns_of_an_unconverged_optimization_and_reports_an_infeasible_torque_bound(tmp_path, capsys):
    out = tmp_path / "short"
    assert main(["paper", "linear", "-o", str(out), *SMALL_CLI]) == 0
    captured = capsys.readouterr()
    summary = json.loads((out / "summary.json").read_text())
    assert not summary["converged"] and "warning: the optimizer did not converge (max_evaluations" in captured.err
    assert "(tau_0 alone" in captured.out
    out = tmp_path / "bounded"
    assert main(["paper", "linear", "-o", str(out), *SMALL_CLI, "--max-torque", "0.001,0.001"]) == 0
    captured = capsys.readouterr()
    assert "infeasible under the torque limit (0.001, 0.001) N m" in captured.out
    summary = json.loads((out / "summary.json").read_text())
    assert summary["feasible"] is False and summary["max_rel_tip_error_preshaped_pd"] is None
    assert summary["optimization"]["status"] == "infeasible" and sorted(p.name for p in out.iterdir()) == ["summary.json"]
    assert main(["paper", "linear", "-o", str(tmp_path / "bad"), "--max-torque", "5,-1", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--max-torque must be two positive torques" in err[0] and not (tmp_path / "bad").exists()


def test_check_records_each_closed_loops_accuracy_estimate_as_simulate_check_gives_it(case_dir, tmp_path, capsys):
    """``flexarm paper --check``: summary.json's ``accuracy_estimate_m`` holds each closed loop's estimate, the one
    its run file's meta holds; the plain-PD baseline's is the one ``simulate(check=True)`` gives for that run
    (built here from the case's path and gains); report.md and the closing line say them.  Unchecked, none."""
    from flexarm_pin.control.controllers import JointPD
    from flexarm_pin.model.torques import Disturbances
    from flexarm_pin.simulation.integrate import simulate

    out = tmp_path / "checked"
    assert main(["paper", "linear", "-o", str(out), *SMALL_CLI, "--check"]) == 0
    assert "accuracy estimate up to" in capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    estimates = summary["accuracy_estimate_m"]
    assert list(estimates) == ["preshaped_pd", "pd", "zvd_pd"]
    for name, estimate in estimates.items():
        assert estimate == RunResult.load(out / f"{name}.npz").meta["accuracy_estimate_m"] > 0.0
    params = paper_arm(segments=4)
    model = ArmModel.from_params(params)
    path = case_path("linear", params, t_f=summary["t_f"], extension=summary["extension"])
    baseline = JointPD.tracking(model, path, kp=summary["kp"], kd=summary["kd_pd"], sample_dt=summary["output_dt"])
    run = simulate(
        model, baseline, duration=path.duration, disturbances=Disturbances.paper(), output_dt=summary["output_dt"],
        desired=path, check=True,
    )  # fmt: skip
    np.testing.assert_array_equal(run.ends, RunResult.load(out / "pd.npz").ends)  # the same run
    assert run.meta["accuracy_estimate_m"] == estimates["pd"]
    report = (out / "report.md").read_text()
    assert "## Accuracy check" in report and f"| plain PD | {estimates['pd']:.3g} m |" in report
    unchecked, _ = case_dir
    assert "accuracy_estimate_m" not in json.loads((unchecked / "summary.json").read_text())
    assert "Accuracy check" not in (unchecked / "report.md").read_text()


def test_user_errors_are_one_line_and_write_nothing(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["paper", "linear", "-o", str(out), "--degree", "-1", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "degree" in err[0]
    assert main(["paper", "linear", "-o", str(out), "--segments", "0", "--quiet"]) == 2
    assert "--segments" in capsys.readouterr().err
    assert not out.exists()
    with pytest.raises(ValueError, match="two-link arm"):
        run_case("linear", arm=ArmParams(links=ARM.links * 2))
    with pytest.raises(ValueError, match="case must be one of"):
        run_case("circle")
    with pytest.raises(ValueError, match="kd must hold 2 values"):
        run_case("linear", arm=ARM, kd=(1.0,))
    with pytest.raises(ValueError, match="stepping must be"):
        run_case("linear", arm=ARM, stepping={"rtol": 1e-3}, max_evaluations=1, workers=0)


@pytest.mark.parametrize("case", ["linear", pytest.param("parabolic", marks=pytest.mark.slow)])
def test_scripts_run_a_small_case(case, tmp_path):
    out = tmp_path / case
    done = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / f"paper_{case}.py"), "-o", str(out), *SMALL_CLI],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["case"] == case and summary["segments"] == [4, 4]
    assert f"{case}:" in done.stdout


def test_stroboscopic_shapes_are_the_model_kinematics():
    """Link polylines from q: rigid rods of length eta, ending where ArmModel.ends says."""
    arm = ArmModel.from_params(ARM)
    q = np.random.default_rng(4).normal(scale=0.3, size=arm.nv)
    shapes = [s[:, :2] for s in arm.link_nodes(q)]
    assert [len(s) for s in shapes] == [link.segments + 1 for link in ARM.links]
    np.testing.assert_allclose(shapes[0][0], 0.0, atol=1e-15)
    np.testing.assert_allclose(np.array([s[-1] for s in shapes]), arm.ends(q), atol=1e-14)
    np.testing.assert_allclose(shapes[1][0], shapes[0][-1], atol=1e-14)  # link 2 starts at the elbow
    for s, link in zip(shapes, ARM.links, strict=True):
        np.testing.assert_allclose(np.linalg.norm(np.diff(s, axis=0), axis=1), link.rod_length, rtol=1e-12)


def test_simulate_with_control_reproduces_the_plain_pd_baseline(case_dir, tmp_path):
    """``flexarm simulate`` with a [control] table (no feedforward, the baseline's gains) is the case's pd.npz."""
    out, summary = case_dir
    (tmp_path / "pd.toml").write_text(
        f"[arm]\n[[arm.links]]\nsegments = {ARM.links[0].segments}\n[[arm.links]]\nsegments = {ARM.links[1].segments}\n"
        f"[simulation]\nduration = {CASE['t_f'] + CASE['extension']}\noutput_dt = 0.001\n"
        f"tol = 0\ndt = 0.001\norder = {FAST.order}\n"  # FAST.dt shrinks to the 1 ms samples in Python; a scenario says so
        "[disturbances]\nfriction = true\ncogging = true\n"
        f'[trajectory]\nkind = "linear"\nt_f = {CASE["t_f"]}\nextension = {CASE["extension"]}\n'
        f"[control]\nkp = {summary['kp']}\nkd = {summary['kd_pd']}\n"
    )
    assert main(["simulate", str(tmp_path / "pd.toml"), "-o", str(tmp_path / "pd.npz"), "--quiet"]) == 0
    ours, baseline = RunResult.load(tmp_path / "pd.npz"), RunResult.load(out / "pd.npz")
    np.testing.assert_array_equal(ours.t, baseline.t)
    assert np.max(np.linalg.norm(ours.ends - baseline.ends, axis=-1)) < 1e-6  # m
    np.testing.assert_allclose(ours.ends_desired, baseline.ends_desired, rtol=0, atol=1e-12)


def test_a_case_runs_on_one_blas_thread_and_restores_the_callers_setting(monkeypatch):
    from threadpoolctl import threadpool_info, threadpool_limits

    seen = []

    class Seen(Exception):
        pass

    def record(*args, **kwargs):
        seen.extend(p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas")
        raise Seen

    monkeypatch.setattr(paper, "preshape_case", record)
    with threadpool_limits(limits=2, user_api="blas"):
        with pytest.raises(Seen):
            run_case("linear", **CASE)
        after = [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]
    assert seen and set(seen) == {1}
    assert after and set(after) == {2}


def test_without_disturbances_pre_shaped_pd_is_the_open_loop_that_j_was_minimized_on(case_dir):
    """J (eq. 16) is evaluated on the open loop without disturbances: eq. 19's PD then has nothing to correct,
    and all the closed loop adds to the tip error comes from the friction and cogging it faces."""
    from flexarm_pin.model.torques import Disturbances

    calm = run_case("linear", **CASE, disturbances=Disturbances()).to_summary()
    _, rough = case_dir  # run_case("linear", **CASE), the paper's disturbances on (its files change no number)
    assert calm["basis_coefficients"] == rough["basis_coefficients"]  # the same optimization: disturbances play no part
    assert calm["max_rel_tip_error_preshaped_pd"] == pytest.approx(calm["max_rel_tip_error_open_loop"], rel=1e-3)
    assert rough["max_rel_tip_error_open_loop"] == calm["max_rel_tip_error_open_loop"]
    assert abs(rough["max_rel_tip_error_preshaped_pd"] - calm["max_rel_tip_error_preshaped_pd"]) > 1e-4  # they act
