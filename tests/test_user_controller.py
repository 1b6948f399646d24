"""``flexarm simulate --controller FILE.py:FUNCTION``: the user's own controller, and the examples."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from flexarm_pin.cli import main
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.simulation.results import RunResult

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SCENARIO = (
    "[arm]\n[[arm.links]]\nsegments = 5\n[[arm.links]]\nsegments = 4\n"
    "[simulation]\nduration = 0.5\noutput_dt = 0.001\n"
    "[disturbances]\nfriction = true\ncogging = true\n"
    '[trajectory]\nkind = "linear"\nt_f = 0.4\nextension = 0.1\n'
)


@pytest.fixture
def work(tmp_path):
    (tmp_path / "sc.toml").write_text(SCENARIO)
    return tmp_path


def simulate(work, *args) -> int:
    return main(["simulate", str(work / "sc.toml"), "-o", str(work / "run.npz"), "--quiet", *args])


def test_example_pd_is_the_control_table_pd(work):
    """The example's plain-callable PD (gains estimated) against [control] kp, kd (gains declared)."""
    assert simulate(work, "--controller", f"{EXAMPLES / 'pd.py'}:make") == 0
    mine = RunResult.load(work / "run.npz")
    assert mine.meta["controller"]["spec"].endswith("pd.py:make") and len(mine.meta["controller"]["sha256"]) == 64
    (work / "sc.toml").write_text(SCENARIO + "[control]\nkp = [25.0, 22.0]\nkd = [4.2, 2.2]\n")
    assert simulate(work) == 0
    table = RunResult.load(work / "run.npz")
    assert np.max(np.linalg.norm(mine.ends - table.ends, axis=-1)) < 1e-9
    np.testing.assert_allclose(mine.u, table.u, rtol=0, atol=1e-7)


def test_example_with_root_moment_feedback_adds_the_moment_term(work):
    import importlib.util

    spec = importlib.util.spec_from_file_location("pd_root_moment", EXAMPLES / "pd_root_moment.py")
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    assert simulate(work, "--controller", f"{EXAMPLES / 'pd_root_moment.py'}:make") == 0
    run = RunResult.load(work / "run.npz")
    assert run.status == "ok"
    (work / "sc.toml").write_text(SCENARIO + "[control]\nkp = [25.0, 22.0]\nkd = [4.2, 2.2]\n")
    assert simulate(work) == 0
    pd = RunResult.load(work / "run.npz")  # the same PD from the scenario's [control], recorded on its own
    arm = ArmModel.from_urdf(run.urdf)
    # the recorded torque is that PD's law on this run's states plus K_M times the run file's root moments
    theta_err = run.q[:, arm.motor_v] - pd.q[:, arm.motor_v]
    rate_err = run.v[:, arm.motor_v] - pd.v[:, arm.motor_v]
    want = pd.u - np.array([25.0, 22.0]) * theta_err - np.array([4.2, 2.2]) * rate_err
    want += example.K_MOMENT * run.root_moment
    np.testing.assert_allclose(run.u, want, rtol=1e-9, atol=1e-9)
    assert np.max(np.abs(run.u - pd.u)) > 1e-3  # the moment feedback changed the motion


def test_user_controller_is_added_to_the_scenario_inputs(work):
    (work / "tau.csv").write_text("t,tau_1,tau_2\n0,0.5,0.25\n1,0.5,0.25\n")
    (work / "sc.toml").write_text(SCENARIO.split("[trajectory]")[0] + '[input]\ntorque_table = "tau.csv"\n')
    (work / "const.py").write_text("def make(arm, scenario):\n    return lambda t, q, v: [0.125, -1.0]\n")
    assert simulate(work, "--controller", f"{work / 'const.py'}:make") == 0
    np.testing.assert_allclose(RunResult.load(work / "run.npz").u, np.tile([0.625, -0.75], (501, 1)), rtol=1e-12)


def test_a_raising_controller_shows_the_users_traceback(work, capsys):
    (work / "bad.py").write_text(
        "import numpy as np\n\n"
        "def make(arm, scenario):\n"
        "    def controller(t, q, v):\n"
        "        if t > 0.01:\n"
        "            raise RuntimeError('sensor unplugged')\n"
        "        return np.zeros(2)\n"
        "    return controller\n"
    )
    assert simulate(work, "--controller", f"{work / 'bad.py'}:make") == 1
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and 'bad.py", line 6, in controller' in err
    assert "flexarm_pin" not in err.split("RuntimeError: sensor unplugged")[0]  # the user's frames only
    assert err.strip().splitlines()[-1].startswith("flexarm simulate: error: the controller of ")
    assert "RuntimeError: sensor unplugged" in err.strip().splitlines()[-1]
    assert not list(work.glob("*run.npz*"))


def test_a_raising_make_or_module_shows_the_traceback(work, capsys):
    (work / "broken.py").write_text("def make(arm, scenario):\n    return 1 / 0\n")
    assert simulate(work, "--controller", f"{work / 'broken.py'}:make") == 1
    assert "ZeroDivisionError" in capsys.readouterr().err
    (work / "syntax.py").write_text("def make(arm, scenario)\n")
    assert simulate(work, "--controller", f"{work / 'syntax.py'}:make") == 1
    assert "SyntaxError" in capsys.readouterr().err


@pytest.mark.parametrize(
    "spec, word",
    [
        ("missing.py:make", "not found"),
        ("ctrl.py", "FILE.py:FUNCTION"),
        ("ctrl.txt:make", ".py"),
        ("ctrl.py:other", "no function 'other'"),
        ("shape.py:make", "returned shape (3,)"),
        ("nan.py:make", "returned non-finite torques [nan, 0.0] at t = 0 s"),
    ],
)
def test_bad_controllers_are_one_line_errors(work, capsys, spec, word, monkeypatch):
    monkeypatch.chdir(work)
    (work / "ctrl.py").write_text("def make(arm, scenario):\n    return lambda t, q, v: [0.0, 0.0]\n")
    (work / "ctrl.txt").write_text("")
    (work / "shape.py").write_text("def make(arm, scenario):\n    return lambda t, q, v: [0.0, 0.0, 0.0]\n")
    (work / "nan.py").write_text("def make(arm, scenario):\n    return lambda t, q, v: [float('nan'), 0.0]\n")
    assert simulate(work, "--controller", spec) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and word in err[0], err
    assert not list(work.glob("*run.npz*"))


def test_a_scenario_cannot_name_code(work, capsys):
    (work / "sc.toml").write_text(SCENARIO + '[controller]\nfile = "ctrl.py:make"\n')
    assert simulate(work) == 2
    assert "unknown key scenario.controller" in capsys.readouterr().err


def test_a_trajectory_with_nothing_driving_the_arm_is_an_error(work, capsys):
    assert simulate(work) == 2
    err = capsys.readouterr().err
    assert "nothing drives the arm" in err and "--controller" in err
    assert not list(work.glob("*run.npz*"))


def test_a_stalled_run_saves_what_it_computed(work, capsys):
    (work / "stiff.py").write_text(
        "def make(arm, scenario):\n"
        "    j = arm.motor_v[1] - 1  # the pseudo-joint before the elbow: no estimate sees it\n"
        "    return lambda t, q, v: [1.0, -100.0 * v[j]]\n"
    )
    assert simulate(work, "--controller", f"{work / 'stiff.py'}:make") == 1  # a numerical failure
    out, err = capsys.readouterr()
    err = err.strip().splitlines()
    assert len(err) == 1 and "stalled" in err[0] and "feedback_gains()" in err[0] and "saved the" in err[0]
    assert "pseudo-joint link1_joint" in err[0]  # the likeliest cause, from the controller's slopes at the state
    assert "(partial: stalled at t = " in out  # the closing line says so too
    run = RunResult.load(work / "run.npz")
    assert run.status == "stalled" and run.t[-1] < 0.5 and "stalled" in run.meta["diagnosis"]
