"""``flexarm fmu``: the FMU, simulated by FMPy, against ``flexarm simulate`` of the same scenario;
its modelDescription.xml through FMPy's validation; its bad input (docs/fmu.md, docs/commands/fmu.md)."""

from __future__ import annotations

import os
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest

from flexarm_pin.config.files import read_arm_file
from flexarm_pin.control.controllers import TorqueTable
from flexarm_pin.control.rigid import RigidFeedforward
from flexarm_pin.control.trajectories import linear_path
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.report.fmu import held_torque_table

pytest.importorskip("pythonfmu", reason="flexarm fmu needs pythonfmu: pip install '.[fmu]'")
fmpy = pytest.importorskip("fmpy", reason="the FMU is simulated by FMPy: pip install '.[test]'")

H = 1e-3  # s, the communication step
DURATION = 1.5  # s, the paper's straight-line task: t_f = 1 s, held 0.5 s
ARM_2X20 = """\
[[links]]
segments = 20
[[links]]
segments = 20

[sensors.tip_acc]
kind = "accelerometer"
link = 2
at = "tip"
[sensors.root_gauge]
kind = "strain_gauge"
link = 1
position = 0.05
half_thickness = 0.0005
[sensors.motor1]
kind = "encoder"
motor = 1
"""
ONE_LINK = """\
gravity = [0.0, -9.81]
[[links]]
segments = 20
"""


def flexarm(*args, cwd):
    return subprocess.run([sys.executable, "-m", "flexarm_pin.cli", *args], cwd=cwd, capture_output=True, text=True)


def fmu_run(fmu, signals: np.ndarray, start_values: dict, outputs: list[str]):
    return fmpy.simulate_fmu(
        str(fmu), stop_time=DURATION, output_interval=H, input=signals, start_values=start_values, output=outputs
    )


def fmu_variables(fmu) -> dict[str, ET.Element]:
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    return {v.get("name"): v for v in root.iter("ScalarVariable")}


@pytest.fixture(scope="module")
def paper_task(tmp_path_factory):
    """The 2 x 20 arm with three instruments, its FMU, and the paper's straight-line rigid torques tau_0
    sampled at the communication points."""
    work = tmp_path_factory.mktemp("paper_task")
    (work / "arm.toml").write_text(ARM_2X20)
    res = flexarm("fmu", "arm.toml", "-o", "arm.fmu", cwd=work)
    assert res.returncode == 0, res.stderr
    arm = ArmModel.from_params(read_arm_file(work / "arm.toml").arm)
    t = np.arange(round(DURATION / H) + 1) * H
    feedforward = RigidFeedforward(arm, linear_path.for_arm(arm), sample_dt=H)
    tau = np.array([feedforward(tk, None, None) for tk in t])
    return work, arm, t, tau


def test_fmu_held_torques_equal_simulate_of_the_held_table(paper_task):
    """FMPy runs the FMU over the paper's task with friction and cogging, 1 ms communication steps; every
    output equals ``flexarm simulate`` of the scenario whose torque table holds each torque over its step,
    both on fixed 1 ms steps (the steps of the two then end at the same instants: the FMU's adaptive
    steps end on every communication point, the command's do not).  The same table interpolated
    linearly, not held, differs by far more: the comparison resolves the hold."""
    work, arm, t, tau = paper_task
    held_torque_table(t, tau).to_csv(work / "held.csv")
    TorqueTable(t, tau).to_csv(work / "linear.csv")
    for name in ("held", "linear"):
        (work / f"{name}.toml").write_text(
            'arm = "arm.toml"\n[simulation]\nduration = 1.5\noutput_dt = 0.001\ntol = 0\ndt = 0.001\n'
            f'[input]\ntorque_table = "{name}.csv"\n[disturbances]\nfriction = true\ncogging = true\n'
        )
        res = flexarm("simulate", f"{name}.toml", "-o", f"{name}.npz", "--quiet", cwd=work)
        assert res.returncode == 0, res.stderr
    signals = np.zeros(len(t), dtype=[("time", float), ("tau_1", float), ("tau_2", float)])
    signals["time"], signals["tau_1"], signals["tau_2"] = t, tau[:, 0], tau[:, 1]
    names = list(fmu_variables(work / "arm.fmu"))
    outputs = [n for n in names if n.split("_")[0] in ("theta", "omega", "root", "drive", "end", "tip", "sensor")]
    result = fmu_run(work / "arm.fmu", signals, {"friction": True, "cogging": True, "tol": 0.0, "dt": 1e-3}, outputs)
    np.testing.assert_allclose(result["time"], t, rtol=0, atol=1e-12)
    with np.load(work / "held.npz") as run, np.load(work / "linear.npz") as linear:
        q, v = run["q"], run["v"]
        expected = {
            **{f"theta_{i + 1}": q[:, j] for i, j in enumerate(arm.motor_v)},
            **{f"omega_{i + 1}": v[:, j] for i, j in enumerate(arm.motor_v)},
            **{f"root_moment_{i}": run["root_moment"][:, i - 1] for i in (1, 2)},
            **{f"drive_torque_{i}": run["drive_torque"][:, i - 1] for i in (1, 2)},
            **{f"end_{a}_{i}": run["ends"][:, i - 1, k] for i in (1, 2) for k, a in enumerate("xy")},
            "tip_x": run["ends"][:, -1, 0],
            "tip_y": run["ends"][:, -1, 1],
            "sensor_tip_acc_x": run["sensor_tip_acc"][:, 0],
            "sensor_tip_acc_y": run["sensor_tip_acc"][:, 1],
            "sensor_root_gauge": run["sensor_root_gauge"],
            "sensor_motor1": run["sensor_motor1"],
        }
        assert sorted(expected) == sorted(outputs)
        tip = np.column_stack([result["tip_x"], result["tip_y"]])
        positions = [n for n in outputs if n.startswith(("end_", "tip_"))]
        worst = max(np.max(np.abs(result[n] - expected[n])) for n in positions)
        assert worst < 1e-9  # m
        for name in outputs:  # every other output to 1e-9 of its own peak
            scale = np.max(np.abs(expected[name]))
            assert np.max(np.abs(result[name] - expected[name])) <= 1e-9 * scale, name
        assert np.max(np.abs(linear["ends"][:, -1] - tip)) > 1e-6  # m


def test_fmu_angle_inputs_give_the_root_moment_of_simulate_with_motor_angles(tmp_path):
    """A one-link arm under gravity, its motor held at -0.4 rad by the FMU's angle input: the link sags
    and rings, and the FMU's root moment and drive torque equal those of ``flexarm simulate`` with a
    motor angle table holding the same angle, to 1e-9 of their peaks."""
    (tmp_path / "arm.toml").write_text(ONE_LINK)
    res = flexarm("fmu", "arm.toml", "-o", "arm.fmu", "--inputs", "motor_angles", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    variables = fmu_variables(tmp_path / "arm.fmu")
    assert variables["theta_1"].get("causality") == "input" and variables["omega_1"].get("causality") == "output"
    theta = -0.4  # rad
    (tmp_path / "angles.csv").write_text(f"t,theta_1\n0,{theta}\n{DURATION},{theta}\n")
    (tmp_path / "sc.toml").write_text(
        'arm = "arm.toml"\n[simulation]\nduration = 1.5\noutput_dt = 0.001\ntol = 0\ndt = 0.001\n'
        '[input]\nmotor_angles = "angles.csv"\n'
    )
    res = flexarm("simulate", "sc.toml", "-o", "run.npz", "--quiet", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    t = np.arange(round(DURATION / H) + 1) * H
    signals = np.zeros(len(t), dtype=[("time", float), ("theta_1", float)])
    signals["time"], signals["theta_1"] = t, theta
    outputs = ["root_moment_1", "drive_torque_1", "omega_1", "tip_y"]
    result = fmu_run(tmp_path / "arm.fmu", signals, {"tol": 0.0, "dt": 1e-3}, outputs)
    with np.load(tmp_path / "run.npz") as run:
        for name, expected in (("root_moment_1", run["root_moment"][:, 0]), ("drive_torque_1", run["drive_torque"][:, 0])):
            peak = np.max(np.abs(expected))
            assert np.max(np.abs(result[name] - expected)) <= 1e-9 * peak, name
        moment = run["root_moment"][:, 0]
        assert np.ptp(moment[len(moment) // 2 :]) > 0.01 * np.max(np.abs(moment))  # still ringing: not a static check
        np.testing.assert_allclose(result["omega_1"], 0.0, atol=1e-12)  # rad/s: the motor held
        np.testing.assert_allclose(result["tip_y"], run["ends"][:, -1, 1], rtol=0, atol=1e-9)  # m


def test_model_descriptions_pass_fmpy_validation(paper_task, tmp_path):
    """FMPy's validation of modelDescription.xml (schema, variable and model-structure rules) finds nothing,
    for torque and angle inputs; the parameters are there, fixed, with the integrator's defaults."""
    from fmpy.validation import validate_fmu

    work = paper_task[0]
    (tmp_path / "arm.toml").write_text(ONE_LINK)
    res = flexarm("fmu", "arm.toml", "-o", "angles.fmu", "--inputs", "motor_angles", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    for fmu in (work / "arm.fmu", tmp_path / "angles.fmu"):
        assert validate_fmu(str(fmu)) == []
        variables = fmu_variables(fmu)
        for name in ("friction", "cogging", "friction_stiffness", "static_torque", "coulomb_torque", "stribeck_velocity",
                     "cogging_amplitude", "cogging_poles", "cogging_coefficients_1", "tol", "dt", "order",
                     "restart_at_jumps"):  # fmt: skip
            assert variables[name].get("causality") == "parameter" and variables[name].get("variability") == "fixed", name
    assert fmu_variables(work / "arm.fmu")["tol"].find("Real").get("start") == "5e-06"
    assert fmu_variables(work / "arm.fmu")["friction"].find("Boolean").get("start") == "false"


def test_outputs_chosen_and_in_the_order_asked(paper_task, tmp_path):
    work = paper_task[0]
    res = flexarm("fmu", "arm.toml", "-o", str(tmp_path / "few.fmu"), "--outputs", "tip_y,sensor_root_gauge,theta_2", cwd=work)
    assert res.returncode == 0, res.stderr
    outputs = [n for n, v in fmu_variables(tmp_path / "few.fmu").items() if v.get("causality") == "output"]
    assert outputs == ["tip_y", "sensor_root_gauge", "theta_2"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["arm.toml", "-o", "x.fmu", "--outputs", "tip_x,tip_z"], "unknown output 'tip_z'"),
        (["arm.toml", "-o", "x.fmu", "--outputs", "tip_x,tip_x"], "output 'tip_x' asked for twice"),
        (["arm.toml", "-o", "x.fmu", "--inputs", "motor_angles", "--outputs", "theta_1"], "unknown output 'theta_1'"),
        (["missing.toml", "-o", "x.fmu"], "arm file missing.toml does not exist"),
        (["bad.toml", "-o", "x.fmu"], "links[1].segments"),
        (["arm.toml", "-o", "x.zip"], "must end in .fmu"),
    ],
)
def test_bad_input_is_one_line_and_no_file(args, message, tmp_path):
    (tmp_path / "arm.toml").write_text(ONE_LINK)
    (tmp_path / "bad.toml").write_text("[[links]]\nsegments = 0\n")
    res = flexarm("fmu", *args, cwd=tmp_path)
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr.startswith("flexarm fmu: error: ") and res.stderr.count("\n") == 1 and message in res.stderr, res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["arm.toml", "bad.toml"]


def test_an_fmu_runs_again_in_the_same_process(paper_task):
    """A host runs an FMU many times in one process (a Simulink model simulated again; two FMUs side by
    side): each run gives the same outputs (pythonfmu's binary releases a reference it does not own at
    every instantiation, ``report.fmu_slave.NAMESPACES``)."""
    work, _, t, tau = paper_task
    k = 21  # 20 ms
    signals = np.zeros(k, dtype=[("time", float), ("tau_1", float), ("tau_2", float)])
    signals["time"], signals["tau_1"], signals["tau_2"] = t[:k], tau[:k, 0], tau[:k, 1]
    runs = [
        fmpy.simulate_fmu(str(work / "arm.fmu"), stop_time=0.02, output_interval=H, input=signals, output=["tip_y"])["tip_y"]
        for _ in range(4)
    ]
    assert np.any(runs[0] != 0.0)
    for run in runs[1:]:
        np.testing.assert_array_equal(run, runs[0])


def test_a_bad_parameter_fails_the_initialization_naming_it(paper_task):
    work = paper_task[0]
    messages = []
    with pytest.raises(Exception, match="fmi2ExitInitializationMode failed"):
        fmpy.simulate_fmu(
            str(work / "arm.fmu"), stop_time=0.01, start_values={"friction": True, "friction_stiffness": -1.0},
            debug_logging=True, logger=lambda *record: messages.append(record[-1].decode()),
        )  # fmt: skip
    assert "parameter: friction.stiffness must be positive, got -1.0" in messages


def test_a_host_without_python_runs_the_fmu(paper_task, tmp_path):
    """A C host (tests/fmu_host.c: the FMI calls Simulink or OpenModelica make, no Python of its own),
    started outside any environment with what docs/fmu.md says such a host needs (the Python library
    preloaded, PYTHONHOME), runs the FMU: the FMU finds flexarm_pin through the site directories it
    recorded, and its tip after 0.1 s equals FMPy's.  The process may abort at its exit, after the FMU
    is freed: numpy's, at the embedded interpreter's finalization (a bare pythonfmu FMU importing numpy
    does the same); the host prints "freed" before."""
    import shutil
    import sysconfig

    library = Path(sysconfig.get_config_var("LIBDIR") or "") / (sysconfig.get_config_var("INSTSONAME") or "")
    headers = Path(fmpy.__file__).parent / "c-code"
    if shutil.which("gcc") is None or not library.is_file() or not (headers / "fmi2Functions.h").is_file():
        pytest.skip("needs gcc, a shared libpython and FMPy's FMI headers")
    host = tmp_path / "host"
    subprocess.run(["gcc", "-o", str(host), str(Path(__file__).parent / "fmu_host.c"), f"-I{headers}", "-ldl"], check=True)
    work = paper_task[0]
    unpacked = tmp_path / "arm"
    with zipfile.ZipFile(work / "arm.fmu") as z:
        z.extractall(unpacked)
    root = ET.parse(unpacked / "modelDescription.xml").getroot()
    refs = {v.get("name"): v.get("valueReference") for v in root.iter("ScalarVariable")}
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path), "PYTHONHOME": sys.base_prefix, "LD_PRELOAD": str(library)}
    binary = unpacked / "binaries" / "linux64" / "FlexarmArm.so"
    args = [str(host), str(binary), (unpacked / "resources").as_uri(), root.get("guid"), refs["tau_1"], refs["tip_y"]]
    res = subprocess.run(args, env=env, capture_output=True, text=True, cwd=tmp_path)
    lines = res.stdout.splitlines()
    assert lines[-2:] == ["terminated", "freed"], res.stdout + res.stderr
    assert res.returncode in (0, -6), res.stderr  # -6: SIGABRT at exit, after "freed"
    tip_y = float(next(line.split()[1] for line in lines if line.startswith("tip_y")))
    signals = np.zeros(2, dtype=[("time", float), ("tau_1", float), ("tau_2", float)])
    signals["time"], signals["tau_1"] = [0.0, 1.0], 0.5
    expected = fmpy.simulate_fmu(str(work / "arm.fmu"), stop_time=0.1, output_interval=H, input=signals, output=["tip_y"])
    assert tip_y == expected["tip_y"][-1] and tip_y != 0.0


def test_the_command_offers_the_inputs_the_library_knows():
    from flexarm_pin.cli import build_parser
    from flexarm_pin.simulation.cosim import INPUT_KINDS

    sub = next(a for a in build_parser()._actions if a.dest == "command").choices["fmu"]
    inputs = next(a for a in sub._actions if a.dest == "inputs")
    assert tuple(inputs.choices) == INPUT_KINDS and inputs.default == "torques"


def test_without_pythonfmu_the_command_says_how_to_install_it(tmp_path):
    """pythonfmu hidden (a package of that name whose import fails, first on the path): one line naming
    the extra, exit 2, no file."""
    (tmp_path / "hide" / "pythonfmu").mkdir(parents=True)
    (tmp_path / "hide" / "pythonfmu" / "__init__.py").write_text("raise ImportError('hidden')\n")
    (tmp_path / "arm.toml").write_text(ONE_LINK)
    env = {**os.environ, "PYTHONPATH": str(tmp_path / "hide")}
    res = subprocess.run(
        [sys.executable, "-m", "flexarm_pin.cli", "fmu", "arm.toml", "-o", "arm.fmu"], cwd=tmp_path, env=env,
        capture_output=True, text=True,
    )  # fmt: skip
    assert res.returncode == 2
    assert res.stderr == "flexarm fmu: error: pythonfmu is not installed: pip install 'flexarm-pin[fmu]'\n"
    assert not (tmp_path / "arm.fmu").exists()
