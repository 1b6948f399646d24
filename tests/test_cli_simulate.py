"""``flexarm simulate`` and ``flexarm generate`` driven from outside, as docs/commands/ describe them."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from flexarm_pin.control.controllers import TorqueTable


def flexarm(*args, cwd):
    return subprocess.run([sys.executable, "-m", "flexarm_pin.cli", *args], cwd=cwd, capture_output=True, text=True)


@pytest.fixture(scope="module")
def generated_urdf(tmp_path_factory):
    """``flexarm generate`` of a 5 + 4 rod arm, once for the module (each test copies it)."""
    folder = tmp_path_factory.mktemp("generated")
    (folder / "arm.toml").write_text("[[links]]\nsegments = 5\n[[links]]\nsegments = 4\n")
    assert flexarm("generate", "arm.toml", "-o", "arm.urdf", cwd=folder).returncode == 0
    return (folder / "arm.urdf").read_text()


@pytest.mark.parametrize(
    "arm_file",
    [
        None,  # the paper's 2 x 99 arm
        "[[links]]\nrigid = true\nlength = 0.3\n",
        '[[links]]\nrigid = true\nlength = 0.3\n[[links]]\nlength = 0.45\nsegments = 6\ndiscretization = "second_order"\n',
    ],
)
def test_generate_closes_with_the_links_joints_and_reach_of_the_file(arm_file, tmp_path):
    """The one line on stdout agrees with Pinocchio's reading of the file written: its nv, and the x of the
    last link's end frame on the straight arm (the second-order link adds its hub and end clamps)."""
    import pinocchio as pin

    args = ["generate", "-o", "arm.urdf"]
    if arm_file is not None:
        (tmp_path / "arm.toml").write_text(arm_file)
        args.insert(1, "arm.toml")
    res = flexarm(*args, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    model = pin.buildModelFromUrdf(str(tmp_path / "arm.urdf"))
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    links = sum(f.name.endswith("_end") and f.name.startswith("link") for f in model.frames)
    reach = data.oMf[model.getFrameId(f"link{links}_end")].translation[0]
    counts = ", ".join(f"{n} {noun}{'' if n == 1 else 's'}" for n, noun in ((links, "link"), (model.nv, "revolute joint")))
    assert res.stdout == f"wrote arm.urdf: {counts}, reach {reach:.6g} m\n"
    # these files leave rig keys to the paper's values: one note line on stderr (tests/test_show.py)
    assert res.stderr == "" if arm_file is None else res.stderr.startswith("note: arm.toml: ") and res.stderr.count("\n") == 1


@pytest.fixture
def scenario(tmp_path, generated_urdf):
    t = np.linspace(0.0, 0.5, 51)
    TorqueTable(t, np.column_stack([np.sin(2 * np.pi * t), 0.3 * np.sin(2 * np.pi * t)])).to_csv(tmp_path / "tau.csv")
    (tmp_path / "arm.urdf").write_text(generated_urdf)
    (tmp_path / "sc.toml").write_text(
        '[arm]\nurdf = "arm.urdf"\n[simulation]\nduration = 0.6\noutput_dt = 0.01\n'
        '[input]\ntorque_table = "tau.csv"\nafter_end = "zero"\n[disturbances]\nfriction = true\ncogging = true\n'
        '[trajectory]\nkind = "linear"\n'
    )
    return tmp_path


def test_simulate_writes_the_contract_keys(scenario):
    res = flexarm("simulate", "sc.toml", "-o", "run.npz", "--quiet", cwd=scenario)
    assert res.returncode == 0, res.stderr
    with np.load(scenario / "run.npz") as run:
        assert run["t"].shape == (61,)
        assert run["q"].shape == run["v"].shape == (61, 9)
        assert run["tau"].shape == (61, 2) and run["ends"].shape == run["ends_desired"].shape == (61, 2, 2)
        np.testing.assert_allclose(run["tau"][10], [np.sin(0.2 * np.pi), 0.3 * np.sin(0.2 * np.pi)], rtol=1e-12)
        assert "flexarm:spring" in str(run["urdf"])


@pytest.mark.parametrize(
    "edit, word",
    [
        (lambda s: s.replace("duration = 0.6", "duration = -1"), "duration"),
        (lambda s: s.replace("friction = true", "friction = true\nbogus = 1"), "bogus"),
        (lambda s: s.replace('"tau.csv"', '"missing.csv"'), "missing.csv"),
        (lambda s: s.replace("[simulation]", "[simulation"), "malformed"),
        (lambda s: s.replace("output_dt = 0.01", "output_dt = nan"), "output_dt"),
    ],
)
def test_bad_scenarios_fail_with_one_line_and_no_output(scenario, edit, word):
    path = scenario / "sc.toml"
    path.write_text(edit(path.read_text()))
    res = flexarm("simulate", "sc.toml", "-o", "run.npz", cwd=scenario)
    assert res.returncode == 2
    assert len(res.stderr.strip().splitlines()) == 1 and word in res.stderr, res.stderr
    assert not list(scenario.glob("run.npz*")) and not list(scenario.glob(".run.npz*"))


def test_a_table_that_ends_before_the_run_is_an_error_naming_both_times(scenario):
    path = scenario / "sc.toml"
    path.write_text(path.read_text().replace('after_end = "zero"\n', ""))
    res = flexarm("simulate", "sc.toml", "-o", "run.npz", cwd=scenario)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1
    assert "ends at t = 0.5 s" in res.stderr and "end at 0.6 s" in res.stderr and "after_end" in res.stderr
    assert not list(scenario.glob("*run.npz*"))


@pytest.mark.parametrize("after_end, expected", [("zero", [0.0, 0.0]), ("hold", [0.4, -0.1])])
def test_after_end_says_what_follows_the_table(scenario, after_end, expected):
    (scenario / "tau.csv").write_text("t,tau_1,tau_2\n0,0.2,0.1\n0.5,0.4,-0.1\n")
    path = scenario / "sc.toml"
    path.write_text(path.read_text().replace('after_end = "zero"', f'after_end = "{after_end}"'))
    res = flexarm("simulate", "sc.toml", "-o", "run.npz", "--quiet", cwd=scenario)
    assert res.returncode == 0, res.stderr
    with np.load(scenario / "run.npz") as run:
        np.testing.assert_allclose(run["tau"][-5:], np.tile(expected, (5, 1)), atol=1e-12)  # t = 0.56 .. 0.6 s


def test_closing_line_and_output_extension(scenario):
    res = flexarm("simulate", "sc.toml", "-o", "run.npz", "--quiet", cwd=scenario)
    assert res.returncode == 0, res.stderr
    (line,) = res.stdout.strip().splitlines()
    assert line.startswith("wrote run.npz: 0.6 s simulated in ") and " steps, " in line and "max tip error" in line
    res = flexarm("simulate", "sc.toml", "-o", "run.csv", cwd=scenario)
    assert res.returncode == 2 and ".npz" in res.stderr and not (scenario / "run.csv").exists()


FUZZ_SCENARIO = (
    "[arm]\n[[arm.links]]\nsegments = 5\n[[arm.links]]\nsegments = 5\n[simulation]\nduration = 0.05\noutput_dt = 0.01\n"
)
BAD_VALUES = ("0", "-1", "1e300", "inf", "nan", '"text"')
FUZZ = [(key, value) for key in ("dt", "output_dt", "duration", "tol", "order") for value in BAD_VALUES]
FUZZ.remove(("tol", "0"))  # valid: fixed steps of dt
FUZZ += [("order", value) for value in ("4", "2.5", "true")]


def _fuzz_scenario(directory, key, value):
    lines = [line for line in FUZZ_SCENARIO.splitlines() if not line.startswith(f"{key} = ")]
    (directory / "sc.toml").write_text("\n".join([*lines, f"{key} = {value}"]) + "\n")


@pytest.mark.parametrize("key, value", FUZZ)
def test_bad_settings_exit_2_with_one_line_naming_the_key_and_no_file(tmp_path, capsys, key, value):
    from flexarm_pin.cli import main

    _fuzz_scenario(tmp_path, key, value)
    assert main(["simulate", str(tmp_path / "sc.toml"), "-o", str(tmp_path / "run.npz")]) == 2
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and f"simulation.{key}" in lines[0] and out == "", err
    assert lines[0].startswith("flexarm simulate: error: ") and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sc.toml"]


def test_the_fuzz_scenario_itself_runs(tmp_path, capsys):
    from flexarm_pin.cli import main

    _fuzz_scenario(tmp_path, "tol", "0")  # fixed steps
    assert main(["simulate", str(tmp_path / "sc.toml"), "-o", str(tmp_path / "run.npz"), "--quiet"]) == 0
    assert (tmp_path / "run.npz").exists()


@pytest.mark.parametrize(
    "key, value, message",
    [
        ("dt", "1e300", "flexarm simulate: error: simulation.dt = 1e+300 s exceeds simulation.duration = 0.05 s"),
        ("tol", "nan", "flexarm simulate: error: simulation.tol must be finite, got nan"),
    ],
)
def test_bad_settings_in_a_real_process(tmp_path, key, value, message):
    _fuzz_scenario(tmp_path, key, value)
    res = flexarm("simulate", "sc.toml", "-o", "run.npz", cwd=tmp_path)
    assert res.returncode == 2 and res.stderr.strip() == message and res.stdout == "", res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sc.toml"]


def test_a_diverged_run_saves_its_finite_samples_says_so_and_exits_1(tmp_path, capsys):
    from flexarm_pin.cli import main
    from flexarm_pin.simulation.results import RunResult

    (tmp_path / "huge.csv").write_text("t,tau_1,tau_2\n0,1e12,0\n1,1e12,0\n")
    (tmp_path / "sc.toml").write_text(
        FUZZ_SCENARIO + 'tol = 0\nsave = "ends"\n[input]\ntorque_table = "huge.csv"\n'  # fixed steps cannot shrink
    )
    assert main(["simulate", str(tmp_path / "sc.toml"), "-o", str(tmp_path / "run.npz"), "--quiet"]) == 1
    out, err = capsys.readouterr()
    assert out.startswith(f"wrote {tmp_path / 'run.npz'} (partial: diverged at t = ")
    assert len(err.strip().splitlines()) == 1 and "simulation diverged at t = " in err and "saved the" in err
    run = RunResult.load(tmp_path / "run.npz")
    assert run.status == "diverged" and run.save_mode == "ends" and run.meta["diagnosis"].startswith("simulation diverged")
    assert run.t[-1] < 0.05 and all(np.all(np.isfinite(x)) for x in (run.theta, run.dtheta, run.z, run.u, run.ends))


RIG_ARM = """gravity = [0.0, -9.81]
[[links]]
length = 0.4
segments = 5
EI = 1.2
damping = 0.02
[payload]
mass = 0.05
inertia = 2e-5
"""
RIG_ARM_PASTED = RIG_ARM.replace("[[links]]", "[[arm.links]]").replace("[payload]", "[arm.payload]")
RIG_REST = "[simulation]\nduration = 0.05\noutput_dt = 0.005\n[initial]\nrates = [0.5]\n"


@pytest.fixture
def rig(tmp_path):
    """A scenario folder ``sc/`` beside the working directory: the rig's arm file and the same arm pasted."""
    (tmp_path / "sc").mkdir()
    (tmp_path / "sc" / "arm.toml").write_text(RIG_ARM)
    (tmp_path / "sc" / "named.toml").write_text(f'arm = "arm.toml"\n{RIG_REST}')
    (tmp_path / "sc" / "pasted.toml").write_text(f"[arm]\n{RIG_ARM_PASTED}{RIG_REST}")
    return tmp_path


def test_a_scenario_naming_its_arm_file_runs_as_the_arm_pasted(rig):
    """``arm = "arm.toml"``, relative to the scenario's folder (not the working directory): the run is
    bit-identical to the one with the file's tables pasted as [arm], and the arm swings under its gravity."""
    runs = {}
    for name in ("named", "pasted"):
        res = flexarm("simulate", f"sc/{name}.toml", "-o", f"{name}.npz", "--quiet", cwd=rig)
        assert res.returncode == 0, res.stderr
        with np.load(rig / f"{name}.npz") as run:
            runs[name] = {k: run[k] for k in run.files if k != "meta"}  # meta: wall time, paths
    named, pasted = runs["named"], runs["pasted"]
    assert named.keys() == pasted.keys() and {"t", "q", "v", "tau", "ends", "urdf"} <= named.keys()
    for key in named:
        np.testing.assert_array_equal(named[key], pasted[key], err_msg=key)
    (gravity,) = [line for line in str(named["urdf"]).splitlines() if "<flexarm:gravity" in line]
    assert 'y="-9.81"' in gravity
    lin = [flexarm("linearize", path, "-o", f"{i}.npz", "--motor-angles", repr(-np.pi / 2), cwd=rig) for i, path in
           enumerate(["sc/named.toml", "sc/arm.toml"])]  # fmt: skip
    assert [r.returncode for r in lin] == [0, 0], [r.stderr for r in lin]
    with np.load(rig / "0.npz") as a, np.load(rig / "1.npz") as b:
        np.testing.assert_array_equal(a["A"], b["A"])


@pytest.mark.parametrize(
    "text, words",
    [
        (f'arm = "arm.toml"\n[arm]\n{RIG_ARM_PASTED}{RIG_REST}', ['arm = "FILE"', "[arm] table", "not both"]),
        (f'arm = "arm.toml"\narm.gravity = [0.0, -9.81]\n{RIG_REST}', ['arm = "FILE"', "[arm] table", "not both"]),
        (f'arm = "missing.toml"\n{RIG_REST}', ["arm: file not found", "missing.toml"]),
        (f"arm = 3\n{RIG_REST}", ["arm must be an arm file name"]),
        (f'arm = "arm.toml"\n{RIG_REST}'.replace("[simulation]", "[simulation"), ["malformed TOML"]),
    ],
)
def test_a_bad_arm_file_name_is_one_line_exit_2_and_no_output(rig, text, words):
    (rig / "sc" / "bad.toml").write_text(text)
    for command in ("simulate", "linearize"):
        res = flexarm(command, "sc/bad.toml", "-o", "out.npz", cwd=rig)
        assert res.returncode == 2 and res.stderr.count("\n") == 1, res.stderr
        assert all(w in res.stderr for w in words), res.stderr
        assert not list(rig.glob("out*")) and res.stdout == ""
