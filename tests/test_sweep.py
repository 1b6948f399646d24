"""Design studies (flexarm_pin.studies.sweep): parsing, hashing, one point, and a study on a 2-worker
LocalCluster that is killed midway and resumed (on a 2-worker cluster given by its address)
without recomputing what was finished."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from flexarm_pin.cli import main
from flexarm_pin.simulation.results import RunResult
from flexarm_pin.studies import sweep

SMALL_ARM = "[[base.arm.links]]\nsegments = 6\n[[base.arm.links]]\nsegments = 6\n"


def write_study(tmp_path: Path, text: str, name: str = "study.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def study_of(tmp_path: Path, text: str) -> sweep.Study:
    return sweep.load_study(write_study(tmp_path, text))


# --- study definition ------------------------------------------------------------------


def test_grid_expands_in_order_last_key_fastest(tmp_path):
    s = study_of(
        tmp_path,
        '[study]\nrun = "simulate"\n[base]\ntrajectory = { kind = "linear" }\n'
        '[parameters]\n"arm.payload.mass" = [0.0, 0.1]\n"trajectory.t_f" = { start = 0.6, stop = 1.0, num = 3 }\n',
    )
    assert s.values() == [{"arm.payload.mass": m, "trajectory.t_f": t} for m in (0.0, 0.1) for t in (0.6, 0.8, 1.0)]


def test_integer_keys_are_rounded_on_a_linspace_and_log_grid(tmp_path):
    s = study_of(tmp_path, '[parameters]\n"arm.links.segments" = { start = 10, stop = 200, num = 5, log = true }\n')
    values = s.parameters[0].values
    assert values == (10, 21, 45, 95, 200) and all(isinstance(v, int) for v in values)


def test_apply_values_all_links_one_link_and_list_items():
    base = {"control": {"kp": [25.0, 22.0]}}
    d = sweep.apply_values(base, {"arm.links.segments": 7, "arm.links[2].EI": 3.0, "control.kp[1]": 30.0})
    assert d["arm"]["links"] == [{"segments": 7}, {"segments": 7, "EI": 3.0}]
    assert d["control"]["kp"] == [30.0, 22.0]
    assert base == {"control": {"kp": [25.0, 22.0]}}  # the base is not touched


def test_random_sample_is_seeded_and_a_prefix_of_a_longer_one(tmp_path):
    text = (
        '[study]\nsample = "random"\nsamples = {n}\nseed = 7\n[parameters]\n'
        '"arm.payload.mass" = {{ distribution = "normal", mean = 0.1, std = 0.01 }}\n'
        '"arm.payload.inertia" = {{ distribution = "lognormal", median = 0.005, sigma = 0.2 }}\n'
        '"disturbances.static_torque" = {{ distribution = "uniform", low = 0.15, high = 0.25 }}\n'
        '"disturbances.friction" = {{ distribution = "choice", values = [true, false] }}\n'
        '"arm.links.segments" = {{ distribution = "uniform", low = 5, high = 9 }}\n'
    )
    a = study_of(tmp_path, text.format(n=200)).values()
    b = study_of(tmp_path, text.format(n=200)).values()
    c = study_of(tmp_path, text.format(n=20)).values()
    assert a == b and a[:20] == c
    mass = np.array([v["arm.payload.mass"] for v in a])
    assert abs(mass.mean() - 0.1) < 0.003 and 0.007 < mass.std() < 0.013
    inertia = np.array([v["arm.payload.inertia"] for v in a])
    assert abs(np.median(np.log(inertia / 0.005))) < 0.05 and np.all(inertia > 0)
    assert all(0.15 <= v["disturbances.static_torque"] <= 0.25 for v in a)
    assert {v["disturbances.friction"] for v in a} == {True, False}
    assert {v["arm.links.segments"] for v in a} <= set(range(5, 10)) and all(isinstance(v["arm.links.segments"], int) for v in a)


@pytest.mark.parametrize(
    "parameters, message",
    [
        ('"arm.links.segmnts" = [5]', "parameters.arm.links.segmnts: unknown link key 'segmnts'"),
        ('"arm.links[3].segments" = [5]', "parameters.arm.links[3].segments: the base arm has links [1] to [2]"),
        ('"trajectory.tf" = [1.0]', "parameters.trajectory.tf: unknown key 'tf' in [trajectory]"),
        ('"solver.tol" = [1.0]', "parameters.solver.tol: unknown section 'solver'"),
        ('"paper.degree" = [4]', "parameters.paper.degree: unknown section 'paper' for run = 'simulate'"),
        ('"arm.payload.mass" = { distribution = "normal", mean = 0.1, std = 0.01 }', "needs study.sample = 'random'"),
        ('"arm.payload.mass" = []', "parameters.arm.payload.mass.values must be a non-empty list"),
        ('"arm.payload.mass" = [0.1, 0.1]', "parameters.arm.payload.mass.values repeats a value"),
        ('"trajectory.t_f" = { start = 1.0, num = 3 }', "parameters.trajectory.t_f: give values = [...] or start, stop and num"),
        ('"disturbances.coulomb_torque" = [0.1, 0.2]', "has no effect: disturbances.friction is off"),
        ('"control.kp[1]" = [1.0]', "parameters.control.kp[1]: the base scenario has no control.kp list"),
    ],
)
def test_bad_study_is_a_one_line_error_naming_the_key(tmp_path, parameters, message):
    with pytest.raises(ValueError, match=None) as e:
        study_of(tmp_path, f"[parameters]\n{parameters}\n")
    assert message in str(e.value) and "\n" not in str(e.value)


def test_bad_study_table_and_random_settings(tmp_path):
    for text, message in [
        ('[study]\nrun = "simulat"\n[parameters]\n"arm.payload.mass" = [0.1]\n', "study.run must be one of"),
        ('[study]\nsample = "random"\nseed = 1\n[parameters]\n"arm.payload.mass" = [0.1]\n', "study.samples is needed"),
        ('[study]\nsamples = 3\n[parameters]\n"arm.payload.mass" = [0.1]\n', "study.samples needs sample = 'random'"),
        (
            '[study]\nrun = "paper"\n[parameters]\n"input.torque_table" = ["a.csv"]\n',
            "input.torque_table: not supported in studies",
        ),
        ('[study]\nrun = "paper"\n[parameters]\n"simulation.duration" = [2.0]\n', "unknown key 'duration' in [simulation]"),
        ("[parameters]\n", "give at least one key to vary"),
        (
            '[study]\nrun = "paper"\n[base]\nsimulation = { duration = 2.0 }\n[parameters]\n"arm.payload.mass" = [0.1]\n',
            "unknown key simulation.duration (allowed: dt, order, tol)",
        ),
        ('[study]\ncolour = 1\n[parameters]\n"arm.payload.mass" = [0.1]\n', "unknown key study.colour"),
        ('[study]\ncheck = "yes"\n[parameters]\n"arm.payload.mass" = [0.1]\n', "study.check must be true or false"),
        (
            '[study]\nrun = "paper"\n[base.input]\ntorque_table = "a.csv"\n[parameters]\n"arm.payload.mass" = [0.1]\n',
            "base.input: not supported in studies with run = 'paper' (the paper's pipeline computes its own torques)",
        ),
        (
            '[study]\nrun = "paper"\n[base.initial]\ntheta = [0.1, 0.0]\n[parameters]\n"arm.payload.mass" = [0.1]\n',
            "base.initial: not supported in studies with run = 'paper'",
        ),
        (
            '[study]\nrun = "paper"\ncontroller = "c.py:make"\n[parameters]\n"arm.payload.mass" = [0.1]\n',
            "study.controller needs run = 'simulate'",
        ),
        ('[study]\ncontroller = "c.py"\n[parameters]\n"arm.payload.mass" = [0.1]\n', "study.controller must be FILE.py:FUNCTION"),
        ('[study]\ncontroller = "c.py:make"\n[parameters]\n"arm.payload.mass" = [0.1]\n', "study.controller file not found"),
    ]:
        with pytest.raises(ValueError) as e:
            study_of(tmp_path, text)
        assert message in str(e.value)


def test_cli_rejects_a_bad_study_with_one_line_and_writes_nothing(tmp_path, capsys):
    path = write_study(tmp_path, '[parameters]\n"arm.links.segmnts" = [5]\n')
    out = tmp_path / "out"
    assert main(["sweep", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("flexarm sweep: error: parameters.arm.links.segmnts") and "\n" not in err
    assert not out.exists()


def test_a_study_whose_every_point_is_invalid_is_an_error(tmp_path):
    s = study_of(tmp_path, '[parameters]\n"arm.payload.mass" = [-1.0, -2.0]\n')
    with pytest.raises(ValueError, match=r"no point of the study is valid; point 0: arm\.payload\.mass must be non-negative"):
        s.points()
    bounded = '[study]\nrun = "paper"\n[base]\npaper = { max_torque = [10.0] }\n[parameters]\n"trajectory.t_f" = [1.0]\n'
    s = study_of(tmp_path, bounded)
    with pytest.raises(ValueError, match=r"point 0: paper.max_torque must be 2 positive finite torques \(N m\), got \[10.0\]"):
        s.points()


# --- hashing -----------------------------------------------------------------------------


def test_point_keys_hash_the_resolved_inputs(tmp_path):
    def key(values, base=None):
        return sweep.resolve("simulate", sweep.apply_values(base or {"trajectory": {"kind": "linear"}}, values)).key

    k = key({"arm.payload.mass": 0.1})
    assert k == key({"arm.payload.mass": 0.1})  # stable
    assert k == key({}) == key({"arm.links.segments": 99})  # the paper's defaults, written out or not
    assert k == key({}, {"trajectory": {"kind": "linear", "t_f": 1.0}})  # the path's default t_f
    assert k != key({"arm.payload.mass": 0.1000001})
    assert key({"arm.links[1].segments": 98}) != key({"arm.links[2].segments": 98})
    assert len(k) == 16 and int(k, 16) >= 0


def test_a_base_scenario_naming_its_arm_file_gives_the_points_of_the_arm_pasted(tmp_path):
    """``arm = "arm.toml"`` in the base scenario (relative to it) or in [base] (relative to the study): every
    point hashes as with the file's tables pasted under [arm], so the arm keys vary the file's arm."""
    arm = "gravity = [0.0, -9.81]\n[[links]]\nsegments = 4\nEI = 1.2\n"
    (tmp_path / "sc").mkdir()
    (tmp_path / "sc" / "arm.toml").write_text(arm)
    (tmp_path / "sc" / "named.toml").write_text('arm = "arm.toml"\n[simulation]\nduration = 0.05\n')
    pasted = "[arm]\n" + arm.replace("[[links]]", "[[arm.links]]") + "[simulation]\nduration = 0.05\n"
    (tmp_path / "sc" / "pasted.toml").write_text(pasted)
    params = '[parameters]\n"arm.links[1].EI" = [1.0, 2.0]\n"arm.payload.mass" = [0.0, 0.1]\n'
    keys = {}
    for name, study in (
        ("pasted", f'[study]\nscenario = "sc/pasted.toml"\n{params}'),
        ("named", f'[study]\nscenario = "sc/named.toml"\n{params}'),
        ("in_base", f'[base]\narm = "sc/arm.toml"\nsimulation = {{ duration = 0.05 }}\n{params}'),
    ):
        points = study_of(tmp_path, study).points()
        assert all(p.spec is not None for p in points), [p.error for p in points]
        keys[name] = [p.key for p in points]
        arms = [p.spec.arm for p in points if p.spec is not None]
        assert [(a.gravity, a.n_links, a.links[0].EI, a.links[0].segments) for a in arms[::2]] == [
            ((0.0, -9.81), 1, EI, 4) for EI in (1.0, 2.0)
        ]
    assert keys["named"] == keys["pasted"] == keys["in_base"] and len(set(keys["named"])) == 4
    (tmp_path / "sc" / "named.toml").write_text('arm = "missing.toml"\n')
    with pytest.raises(ValueError, match=r"^arm: file not found: .*missing\.toml$"):
        study_of(tmp_path, f'[study]\nscenario = "sc/named.toml"\n{params}')


def test_point_keys_hash_the_code_fingerprint(tmp_path, monkeypatch):
    fingerprint = sweep.code_fingerprint()
    assert len(fingerprint) == 64 and int(fingerprint, 16) >= 0
    sweep.code_fingerprint.cache_clear()
    assert sweep.code_fingerprint() == fingerprint  # deterministic: the same files give the same digest

    base = {"trajectory": {"kind": "linear"}}
    s = study_of(tmp_path, '[parameters]\n"arm.payload.mass" = [0.1, -1.0]\n')  # a valid and an invalid point
    k, keys = sweep.resolve("simulate", base).key, [p.key for p in s.points()]
    monkeypatch.setattr(sweep.points, "code_fingerprint", lambda: "another version of the code")
    k2, keys2 = sweep.resolve("simulate", base).key, [p.key for p in s.points()]
    assert k2 != k and all(a != b for a, b in zip(keys, keys2, strict=True))  # other code: other keys, recomputed
    assert sweep.resolve("simulate", base).key == k2 and [p.key for p in s.points()] == keys2  # same inputs and code
    monkeypatch.setattr(sweep.points, "code_fingerprint", lambda: fingerprint)
    assert sweep.resolve("simulate", base).key == k


def test_point_keys_follow_file_contents_not_names(tmp_path):
    (tmp_path / "a.csv").write_text("t,tau_1,tau_2\n0,1,0\n1,1,0\n")
    (tmp_path / "b.csv").write_text("t,tau_1,tau_2\n0,1,0\n1,1,0\n")
    (tmp_path / "c.csv").write_text("t,tau_1,tau_2\n0,2,0\n1,2,0\n")
    keys = [sweep.resolve("simulate", {"input": {"torque_table": str(tmp_path / f)}}).key for f in ("a.csv", "b.csv", "c.csv")]
    assert keys[0] == keys[1] != keys[2]

    from flexarm_pin.model.params import ArmParams, LinkParams
    from flexarm_pin.model.urdf import arm_to_urdf

    for name, n in (("a.urdf", 3), ("b.urdf", 3), ("c.urdf", 4)):
        (tmp_path / name).write_text(arm_to_urdf(ArmParams(links=(LinkParams(segments=n),) * 2)))
    keys = [sweep.resolve("simulate", {"arm": {"urdf": str(tmp_path / f)}}).key for f in ("a.urdf", "b.urdf", "c.urdf")]
    assert keys[0] == keys[1] != keys[2]


# --- one point -----------------------------------------------------------------------------


def test_simulate_point_figures_of_merit_and_a_diverging_point(tmp_path):
    base = {"arm": {"links": [{"segments": 4}, {"segments": 4}]}, "trajectory": {"kind": "linear", "t_f": 0.6, "extension": 0.1}}
    spec = sweep.resolve("simulate", sweep.apply_values(base, {"control.feedforward": "rigid"}))
    assert spec.simulation.duration == pytest.approx(0.7)  # the path's whole task
    rec = sweep.run_point(spec, runs_dir=str(tmp_path))
    assert rec["status"] == "ok" and rec["error"] is None
    defaults = {"method": "imex-bdf3", "stepping": "Adaptive", "tol": 5e-6, "max_dt": 1e-3, "order": 3}
    assert rec["integrator"] == defaults  # resolved
    m = rec["metrics"]
    assert 0 < m["max_rel_tip_error"] < 1 and m["peak_tau_1"] > m["peak_tau_2"] > 0

    run = RunResult.load(tmp_path / f"{spec.key}.npz")  # the saved run gives the same figures
    assert np.max(run.relative_tip_error()) == pytest.approx(m["max_rel_tip_error"])
    assert np.max(np.abs(run.u[:, 0])) == pytest.approx(m["peak_tau_1"])

    (tmp_path / "huge.csv").write_text("t,tau_1,tau_2\n0,1e7,1e7\n1,1e7,1e7\n")
    bad = sweep.resolve("simulate", {**base, "input": {"torque_table": str(tmp_path / "huge.csv")}})
    rec = sweep.run_point(bad)
    assert rec["status"] == "failed" and rec["error"].startswith("SimulationStalled: simulation stalled at t =")  # final


def test_paper_point_on_a_small_arm(tmp_path):
    s = study_of(
        tmp_path,
        '[study]\nrun = "paper"\ncase = "linear"\ncheck = true\n[base]\narm = { links = [{ segments = 4 }, { segments = 4 }] }\n'
        "trajectory = { t_f = 0.6, extension = 0.1 }\npaper = { max_evaluations = 1, degree = 2, max_torque = [60.0, 20.0] }\n"
        '[parameters]\n"control.kp[1]" = [25.0]\n',
    )
    (point,) = s.points()
    assert point.spec.inputs["control"] == {"kp": [25.0, 22.0], "kd": [0.42, 0.22], "kd_pd": [4.2, 2.2]}
    assert point.spec.inputs["disturbances"]["friction"] and point.spec.inputs["disturbances"]["cogging"]
    rec = sweep.run_point(point.spec, runs_dir=str(tmp_path / "runs"))
    assert rec["status"] == "ok", rec["error"]
    m = rec["metrics"]
    # every metric recomputed from the point's saved runs, and the overridden gain in them
    case = tmp_path / "runs" / point.spec.key
    summary = json.loads((case / "summary.json").read_text())
    for run in ("preshaped_pd", "pd", "open_loop"):
        saved = RunResult.load(case / f"{run}.npz")
        assert m[f"max_rel_tip_error_{run}"] == pytest.approx(np.max(saved.relative_tip_error()), rel=1e-12)
        for i in (1, 2):
            assert m[f"peak_tau_{run}_{i}"] == pytest.approx(np.max(np.abs(saved.u[:, i - 1])), rel=1e-12)
    assert RunResult.load(case / "preshaped_pd.npz").meta["kp"] == [25.0, 22.0]
    assert m["cost"] == pytest.approx(summary["cost"], rel=1e-12) and m["cost"] > 0
    assert m["optimizer_simulations"] == summary["optimization"]["simulations"] >= 1
    assert point.spec.paper["max_torque"] == [60.0, 20.0] and m["peak_tau_open_loop_1"] <= 60.0 + 1e-9
    assert m["converged"] is False and "did not converge" in m["warnings"] and m["max_rel_tip_error_rigid_open_loop"] > 0
    for run in ("preshaped_pd", "pd", "zvd_pd"):  # check = true: each closed loop's estimate, as its run file holds it
        estimate = RunResult.load(case / f"{run}.npz").meta["accuracy_estimate_m"]
        assert m[f"accuracy_estimate_m_{run}"] == summary["accuracy_estimate_m"][run] == estimate > 0.0


def _back_and_forth(tmp_path: Path) -> str:
    """Scenario tables of 0.1 s on 2 x 10 rods, friction and cogging on, motor 2 driven back and forth at 60 Hz
    with 0.3 N m against its 0.2 N m static friction: its rate changes sign about every 8 ms, 12 of them
    counted as repeated (7 or more within 50 ms)."""
    from flexarm_pin.control.controllers import TorqueTable

    t = np.linspace(0.0, 0.1, 1001)
    TorqueTable(t, np.column_stack([0.0 * t, 0.3 * np.sin(2 * np.pi * 60.0 * t)])).to_csv(tmp_path / "tau.csv")
    return (
        "[arm]\n[[arm.links]]\nsegments = 10\n[[arm.links]]\nsegments = 10\n"
        '[simulation]\nduration = 0.1\noutput_dt = 0.01\n[input]\ntorque_table = "tau.csv"\n'
        "[disturbances]\nfriction = true\ncogging = true\n"
    )


def test_a_checked_stick_slip_point_has_the_estimate_counts_and_warning_of_flexarm_simulate(tmp_path):
    """``check = true``: a point's row has ``accuracy_estimate_m``, ``stick_slip_<i>`` and ``warnings``, each
    what ``flexarm simulate --check`` gives for the same scenario; at ``simulation.dt = 1e-4`` the breakaways
    are still counted but not warned of; the check is part of the key and changes no other figure."""
    (tmp_path / "base.toml").write_text(_back_and_forth(tmp_path))
    text = '[study]\nscenario = "base.toml"\ncheck = true\n[parameters]\n"simulation.dt" = [1e-3, 1e-4]\n'
    study = study_of(tmp_path, text)
    points = study.points()
    records = {p.key: sweep.run_point(p.spec) for p in points}
    default, fine = (records[p.key]["metrics"] for p in points)
    assert all(r["status"] == "ok" for r in records.values())

    assert main(["simulate", str(tmp_path / "base.toml"), "-o", str(tmp_path / "run.npz"), "--quiet", "--check"]) == 0
    alone = RunResult.load(tmp_path / "run.npz")
    motors = {m["motor"]: m["count"] for m in alone.meta["stick_slip"]["motors"]}
    assert default["accuracy_estimate_m"] == alone.meta["accuracy_estimate_m"] > 0.0
    assert (default["stick_slip_1"], default["stick_slip_2"]) == (motors[1], motors[2]) and motors[2] >= 7
    assert default["steps"] == alone.n_steps
    assert default["warnings"].startswith("stick-slip: motor ") and "dt = 1e-4" in default["warnings"]
    assert f"motor 2 {motors[2]} times between" in default["warnings"]
    assert fine["stick_slip_2"] >= 7 and fine["warnings"] == "" and fine["accuracy_estimate_m"] > 0.0

    unchecked = study_of(tmp_path, text.replace("check = true\n", "")).points()
    assert {p.key for p in unchecked}.isdisjoint(records)
    plain = sweep.run_point(unchecked[0].spec)["metrics"]
    assert "accuracy_estimate_m" not in plain
    same = [k for k in default if k not in ("accuracy_estimate_m", "simulation_wall_time_s")]
    assert {k: plain[k] for k in same} == {k: default[k] for k in same}

    columns, rows = sweep.table_rows(study, points, records)
    assert {"accuracy_estimate_m", "stick_slip_1", "stick_slip_2", "warnings"} <= set(columns)
    assert rows[0]["warnings"] == default["warnings"] and rows[1]["accuracy_estimate_m"] == fine["accuracy_estimate_m"]


# --- a study on Dask: killed midway, resumed ------------------------------------------------


@pytest.mark.slow  # five interpreters (the sweep, its 2 workers, a 2-worker cluster): 25 s, and it crowds the test workers
def test_study_killed_midway_resumes_without_recomputing_and_records_bad_points(tmp_path):
    # 10 points: 4 run ~1 s each; a negative payload mass (2 points) is invalid, and a
    # 1e7 N m torque table (4 points) diverges on the worker.
    (tmp_path / "pulse.csv").write_text("t,tau_1,tau_2\n0,1.0,0.2\n0.3,1.0,0.2\n0.301,0,0\n")
    (tmp_path / "huge.csv").write_text("t,tau_1,tau_2\n0,1e7,1e7\n1,1e7,1e7\n")
    path = write_study(
        tmp_path,
        '[study]\nname = "resume"\n[base]\nsimulation = { duration = 12.0, tol = 0.0, dt = 5e-4, output_dt = 0.01 }\n'
        'input = { after_end = "zero" }\n'
        + SMALL_ARM
        + '[parameters]\n"arm.payload.mass" = [-0.1, 0.0, 0.1, 0.2, 0.3]\n"input.torque_table" = ["pulse.csv", "huge.csv"]\n',
    )
    out = tmp_path / "out"
    points_dir = out / "points"
    cmd = [sys.executable, "-m", "flexarm_pin.cli", "sweep", str(path), "-o", str(out), "--workers", "2"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 40
        while time.monotonic() < deadline and proc.poll() is None:
            ok = [f for f in points_dir.glob("*.json") if json.loads(f.read_text())["status"] == "ok"]
            if ok:
                break
            time.sleep(0.05)
        assert proc.poll() is None, proc.stderr.read().decode()
        os.kill(proc.pid, signal.SIGKILL)  # a crash: no cleanup, no table
        proc.wait(10)
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # any worker of the killed run still alive
        except ProcessLookupError:
            pass
    before = {f.name: (f.stat().st_mtime_ns, f.read_bytes()) for f in points_dir.glob("*.json")}
    assert 3 <= len(before) < 10 and not (out / "results.csv").exists()

    # resume on an existing 2-worker cluster, by its scheduler's address (flexarm sweep --scheduler)
    from distributed import LocalCluster

    lines = []
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        report = sweep.run_study(sweep.load_study(path), out, scheduler=cluster.scheduler_address, progress=lines.append)
    assert report.workers == 2 and report.total == report.distinct == 10
    assert report.reused == len(before) and report.computed == 10 - len(before)
    after = {f.name: (f.stat().st_mtime_ns, f.read_bytes()) for f in points_dir.glob("*.json")}
    assert len(after) == 10 and all(after[name] == before[name] for name in before)  # not rewritten
    assert {json.loads(b)["code_fingerprint"] for _, b in after.values()} == {sweep.code_fingerprint()}
    records = [json.loads(b) for _, b in after.values()]
    assert all(r["provenance"]["code_fingerprint"] == sweep.code_fingerprint() for r in records)
    fixed_steps = {"method": "imex-bdf2", "stepping": "Fixed", "dt": 5e-4, "order": 2}  # tol = 0, dt = 5e-4, resolved
    assert all(r["provenance"]["integrator"] == fixed_steps for r in records if r["status"] == "ok")
    assert lines[-2].startswith("[10/10]")

    import csv

    rows = list(csv.DictReader((out / "results.csv").open()))
    assert [int(r["point"]) for r in rows] == list(range(10))
    status = {(float(r["arm.payload.mass"]), Path(r["input.torque_table"]).name): r for r in rows}
    for mass in (0.0, 0.1, 0.2, 0.3):
        good, bad = status[(mass, "pulse.csv")], status[(mass, "huge.csv")]
        assert good["status"] == "ok" and float(good["peak_tau_1"]) == pytest.approx(1.0, rel=1e-6)
        assert float(good["arm.payload.mass"]) == mass and good["arm.links[2].segments"] == "6"
        assert bad["status"] == "failed" and bad["error"].startswith("SimulationDiverged")
    for table in ("pulse.csv", "huge.csv"):
        r = status[(-0.1, table)]
        assert r["status"] == "failed" and r["error"] == "ValueError: arm.payload.mass must be non-negative, got -0.1"
    assert (out / "results.parquet").exists() == _has_pyarrow()
    assert (out / "plots" / "heatmap_arm.payload.mass__input.torque_table.png").exists()

    again = sweep.run_study(sweep.load_study(path), out, workers=2)  # finished: nothing to do, no cluster
    assert again.computed == 0 and again.workers == 0 and again.reused == 10


def _has_pyarrow() -> bool:
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return False
    return True


# --- the rig's keys: instruments, end bodies, pairs, prescribed motion, [initial], a controller file ----

RIG_BASE = """
[[base.arm.links]]
segments = 4
end_body = { mass = 0.05, inertia = 1e-5 }
[base.arm.payload]
mass = 0.0
inertia = 0.0
[base.arm.sensors.acc]
kind = "accelerometer"
link = 1
at = "tip"
[base.initial]
theta = [0.1]
"""


def test_rig_keys_vary_end_bodies_pairs_gravity_instruments_and_initial_items(tmp_path):
    s = study_of(
        tmp_path,
        "[base.arm]\ngravity = [0.0, -9.81]\n"
        + RIG_BASE
        + '[parameters]\n"arm.links[1].end_body.mass" = [0.04]\n"arm.links[1].end_body.offset[2]" = [0.01]\n'
        '"arm.payload.offset[1]" = [0.02]\n"arm.gravity[1]" = [0.5]\n"arm.sensors.acc.offset" = [0.003]\n'
        '"initial.theta[1]" = [-0.2]\n"arm.links.EI" = [2.0]\n',
    )
    (point,) = s.points()
    assert point.spec is not None, point.error
    arm = point.spec.arm
    assert arm.links[0].end_body.mass == 0.04 and arm.links[0].end_body.offset == (0.0, 0.01) and arm.links[0].EI == 2.0
    assert arm.payload.offset == (0.02, 0.0) and arm.gravity == (0.5, -9.81) and arm.sensors[0].offset == 0.003
    assert point.spec.scenario.initial.theta == (-0.2,)
    assert point.spec.inputs["initial"]["theta"] == (-0.2,)


@pytest.mark.parametrize(
    "parameters, message",
    [
        ('"arm.links[1].end_body.colour" = [1.0]', "parameters.arm.links[1].end_body.colour: unknown end_body key 'colour'"),
        ('"arm.links[1].end_body.offset" = [0.1]', "parameters.arm.links[1].end_body.offset: offset is a pair; vary one item"),
        ('"arm.gravity[2]" = [-9.0]', "parameters.arm.gravity[2]: the base arm gives no gravity to vary"),
        ('"arm.sensors.gauge.position" = [0.1]', "parameters.arm.sensors.gauge.position: the base arm has no instrument 'gauge'"),
        ('"arm.sensors.acc.half_thickness" = [0.1]', "unknown key 'half_thickness' of a accelerometer"),
        ('"arm.sensors.acc.axes" = ["x"]', "parameters.arm.sensors.acc.axes: not supported in studies"),
        ('"initial.theta[2]" = [0.1]', "parameters.initial.theta[2]: initial.theta has items [1] to [1]"),
        ('"initial.speed" = [0.1]', "parameters.initial.speed: unknown key 'speed' in [initial]"),
    ],
)
def test_a_bad_rig_key_is_a_one_line_error_naming_it(tmp_path, parameters, message):
    with pytest.raises(ValueError) as e:
        study_of(tmp_path, f"{RIG_BASE}[parameters]\n{parameters}\n")
    assert message in str(e.value) and "\n" not in str(e.value)


def test_an_end_body_key_needs_the_base_end_body(tmp_path):
    with pytest.raises(ValueError, match=r"arm.links.end_body.mass: the base arm's link has no end_body"):
        study_of(tmp_path, '[[base.arm.links]]\nsegments = 4\n[parameters]\n"arm.links.end_body.mass" = [0.1]\n')


def test_point_keys_follow_the_motor_angles_and_the_controller_file(tmp_path):
    (tmp_path / "a.csv").write_text("t,theta_1\n0,0\n1,0.1\n")
    (tmp_path / "c.py").write_text("def make(arm, scenario):\n    return lambda t, q, v: [0.0]\n")
    text = (
        '[study]\ncontroller = "c.py:make"\n[[base.arm.links]]\nsegments = 4\n'
        '[base.input]\nmotor_angles = "a.csv"\n[base.simulation]\nduration = 1.0\n[parameters]\n"arm.links.EI" = [2.0]\n'
    )
    s = study_of(tmp_path, text)
    (point,) = s.points()
    assert point.spec is not None, point.error
    assert s.controller == f"{(tmp_path / 'c.py').resolve()}:make" and point.spec.controller == s.controller
    assert point.spec.prescribed is not None and point.spec.prescribed.motors == (0,)
    assert set(point.spec.inputs["input"]) == {"motor_angles_sha256", "after_end"}
    keys = [point.key]
    (tmp_path / "a.csv").write_text("t,theta_1\n0,0\n1,0.2\n")
    keys.append(study_of(tmp_path, text).points()[0].key)
    (tmp_path / "c.py").write_text("def make(arm, scenario):\n    return lambda t, q, v: [0.1]\n")
    keys.append(study_of(tmp_path, text).points()[0].key)
    assert len(set(keys)) == 3
    # a table that ends before the run makes the point invalid, named as flexarm simulate names it
    (tmp_path / "a.csv").write_text("t,theta_1\n0,0\n0.5,0.1\n")
    with pytest.raises(ValueError, match=re.escape("motor angle table covers t = 0 .. 0.5 s, the run needs 0 .. 1 s")):
        study_of(tmp_path, text).points()


def test_sweep_notes_the_rig_keys_that_fell_back_to_the_paper_values(tmp_path, capsys):
    text = '[[base.arm.links]]\nsegments = 4\nlength = 0.3\n[parameters]\n"arm.links.EI" = [2.0]\n"arm.payload.mass" = [0.0]\n'
    path = write_study(tmp_path, text)
    assert main(["sweep", str(path), "-o", str(tmp_path / "out"), "--dry-run"]) == 0
    notes = [line for line in capsys.readouterr().err.splitlines() if line.startswith("note:")]
    # EI and the payload's mass are swept: they do not fall back
    assert notes == [
        "note: study study: the arm's links[1].mass, links[1].damping, links[1].hub_mass, links[1].hub_inertia, "
        "payload.inertia fell back to the paper's values (flexarm show lists an arm file's)"
    ]
    path.write_text('[parameters]\n"arm.links.EI" = [2.0]\n')  # no arm keys in the base: the paper's arm, asked for
    assert main(["sweep", str(path), "-o", str(tmp_path / "out"), "--dry-run"]) == 0
    assert "note:" not in capsys.readouterr().err


def test_motor_angle_files_vary_relative_to_the_study(tmp_path):
    (tmp_path / "tables").mkdir()
    for name, end in (("slow.csv", 0.1), ("fast.csv", 0.3)):
        (tmp_path / "tables" / name).write_text(f"t,theta_1\n0,0\n1,{end}\n")
    s = study_of(
        tmp_path,
        "[[base.arm.links]]\nsegments = 4\n[base.simulation]\nduration = 1.0\n"
        '[parameters]\n"input.motor_angles" = ["tables/slow.csv", "tables/fast.csv"]\n',
    )
    slow, fast = s.points()
    assert slow.spec is not None and fast.spec is not None
    assert slow.spec.scenario.motor_angles == tmp_path / "tables" / "slow.csv"
    assert slow.spec.prescribed(1.0)[0] == pytest.approx([0.1]) and fast.spec.prescribed(1.0)[0] == pytest.approx([0.3])
    assert slow.key != fast.key
