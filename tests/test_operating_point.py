"""The operating point of ``flexarm modes`` and ``flexarm linearize``: a vertical rig's link hanging down.

A lab rig: one flexible aluminium link (0.6 m, EI 1.4 N m^2, 0.097 kg) on a motor in a vertical
plane, a 0.05 kg accelerometer block at the tip whose centre of mass is 1 cm off the link's axis.
Found from the motor at -pi/2, the equilibrium is the hanging link; its frequencies are checked
against a finite-element Euler-Bernoulli beam with gravity tension (``analytical``), which shares no
code with the package.  Discretization of the chain (second-order layout, frequencies in Hz):

    rods    mode 1     mode 2      mode 3
    40      2.69718    21.9073     66.0649    (-0.03 %, -0.15 %, -0.37 %)
    80      2.69773    21.9335     66.2489    (-0.008 %, -0.03 %, -0.09 %)
    beam    2.69795    21.9404     66.3116    (400 elements; 200: equal to 1e-7)

so 80 rods are used here.
"""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest
from analytical import hanging_beam_frequencies

from flexarm_pin.cli import main
from flexarm_pin.config.files import load_arm
from flexarm_pin.model.arm import ArmModel

LENGTH, EI, MASS = 0.6, 1.4, 0.097  # m, N m^2, kg
BLOCK_MASS, BLOCK_INERTIA, BLOCK_OFFSET = 0.05, 3.3e-6, 0.01  # kg, kg m^2 (a 2 cm cube), m across the link
G = 9.81
SEGMENTS = 80
DOWN = "-1.5707963"  # rad, as a user types it

RIG = f"""\
gravity = [0.0, -{G}]

[[links]]
length = {LENGTH}
segments = {SEGMENTS}
mass = {MASS}
EI = {EI}
damping = 0.0
hub_mass = 0.2
hub_inertia = 0.001
discretization = "second_order"

[payload]
mass = {BLOCK_MASS}
inertia = {BLOCK_INERTIA}
offset = [0.0, {BLOCK_OFFSET}]
"""


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    path = tmp_path_factory.mktemp("rig") / "rig.toml"
    path.write_text(RIG)
    return path


def modes_json(capsys, *argv) -> dict:
    assert main(["modes", *map(str, argv)]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.fixture(scope="module")
def hanging(rig):
    # module-scoped, shared by three tests: capsys is function-scoped, so stdout is caught here
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["modes", str(rig), "--motor-angles", DOWN, "--equilibrium", "--count", "3"]) == 0
    return json.loads(buf.getvalue())


def test_hanging_link_frequencies_equal_the_tensioned_beam(hanging):
    beam = hanging_beam_frequencies(
        length=LENGTH, EI=EI, mass=MASS, tip_mass=BLOCK_MASS, tip_inertia=BLOCK_INERTIA, tip_offset=BLOCK_OFFSET, g=G,
        elements=400,
    )  # fmt: skip
    np.testing.assert_allclose(hanging["frequencies_hz"], beam, rtol=5e-3)
    # gravity's tension matters at this tolerance: the untensioned beam's first frequency is far off
    slack = hanging_beam_frequencies(
        length=LENGTH, EI=EI, mass=MASS, tip_mass=BLOCK_MASS, tip_inertia=BLOCK_INERTIA, tip_offset=BLOCK_OFFSET, g=0.0,
        elements=400,
    )  # fmt: skip
    assert abs(hanging["frequencies_hz"][0] / slack[0] - 1) > 0.03  # +3.9 %


def test_modes_json_names_the_configuration(hanging, rig):
    config = hanging["configuration"]
    assert config["motor_angles"] == [pytest.approx(-np.pi / 2, abs=1e-7)]
    assert config["equilibrium"] is True and config["held_motors"] == [1]
    assert config["equilibrium_residual"] < 1e-12  # N m
    arm = ArmModel.from_params(load_arm(rig))
    assert len(config["q"]) == arm.nv and config["q"][arm.motor_v[0]] == float(DOWN)


def test_the_equilibrium_is_the_hanging_link(hanging, rig, capsys):
    arm = ArmModel.from_params(load_arm(rig))
    tip = arm.ends(np.array(hanging["configuration"]["q"]), arm.create_data())[-1]
    # the block's weight m g, 1 cm to the left of the downward link (+x), bends it by at most the
    # untensioned cantilever's tip deflection under that couple, M L^2 / (2 EI), towards -x
    sag = BLOCK_MASS * G * BLOCK_OFFSET * LENGTH**2 / (2 * EI)
    assert -sag < tip[0] < 0.0
    assert tip[1] == pytest.approx(-LENGTH, abs=sag)
    # from the default motor angle the same search finds the sagged horizontal cantilever instead
    sagged = modes_json(capsys, rig, "--equilibrium", "--count", "1")["configuration"]
    assert sagged["motor_angles"] == [0.0] and sagged["equilibrium"] is True
    tip = arm.ends(np.array(sagged["q"]), arm.create_data())[-1]
    assert 0.9 * LENGTH < tip[0] < LENGTH and -0.1 * LENGTH < tip[1] < 0.0


def test_linearized_poles_are_the_modes_frequencies(rig, tmp_path, capsys):
    """Free motor: the hub swings as a pendulum, the block's couple turns it a little off -pi/2; the
    linear model made at the motor angle that modes settled to, with its equilibrium, has the modes'
    frequencies as the imaginary parts of its (undamped) poles."""
    free = modes_json(capsys, rig, "--motors", "free", "--motor-angles", DOWN, "--equilibrium", "--count", "4")
    config = free["configuration"]
    assert config["held_motors"] == [] and config["equilibrium"] is True and config["equilibrium_residual"] < 1e-12
    theta = config["motor_angles"][0]
    assert theta != float(DOWN) and abs(theta + np.pi / 2) < 1e-2
    out = tmp_path / "lin.npz"
    assert main(["linearize", str(rig), "-o", str(out), "--motor-angles", repr(theta), "--equilibrium"]) == 0
    with np.load(out) as f:
        A, lin_config = f["A"], json.loads(str(f["configuration"]))
    np.testing.assert_allclose(lin_config["q"], config["q"], atol=1e-9)
    assert lin_config["equilibrium"] is True and lin_config["held_motors"] == [1]
    assert lin_config["equilibrium_residual"] < 1e-12
    lam = np.linalg.eigvals(A)
    imag = np.sort(lam.imag[lam.imag > 0])[:4]
    np.testing.assert_allclose(imag / (2 * np.pi), free["frequencies_hz"], rtol=1e-6)


def test_linearize_at_the_locked_hanging_point(rig, tmp_path):
    """The locked search's point, held by the motor torque u0, is an equilibrium of the linear model."""
    out = tmp_path / "lin.npz"
    assert main(["linearize", str(rig), "-o", str(out), "--motor-angles", DOWN, "--equilibrium"]) == 0
    with np.load(out) as f:
        config = json.loads(str(f["configuration"]))
        assert config["motor_angles"] == [float(DOWN)] and config["equilibrium"] is True
        assert config["equilibrium_residual"] < 1e-12
        assert abs(f["u0"][0]) > 1e-4  # the motor holds the block's couple m g e (4.9e-3 N m) partly
    # without --equilibrium the straight hanging link is not one: the block's couple bends it
    assert main(["linearize", str(rig), "-o", str(tmp_path / "straight.npz"), "--motor-angles", DOWN]) == 2


def test_motor_angles_space_or_comma_separated(tmp_path, capsys):
    arm = tmp_path / "arm.toml"
    arm.write_text("[[links]]\nsegments = 3\n[[links]]\nsegments = 3\n")
    spaced = modes_json(capsys, arm, "--motor-angles", "0.2", "-0.4", "--count", "2")
    commas = modes_json(capsys, arm, "--motor-angles", "0.2,-0.4", "--count", "2")
    assert spaced == commas
    assert spaced["configuration"]["motor_angles"] == [0.2, -0.4] and spaced["configuration"]["equilibrium"] is False
    assert main(["modes", str(arm), "--motor-angles", "0.2"]) == 2
    assert "motor angles must be 2 finite numbers" in capsys.readouterr().err
    for words in (["0.2", "0.4"], ["0.2,0.4"]):
        out = tmp_path / "lin.npz"
        assert main(["linearize", str(arm), "-o", str(out), "--motor-angles", *words]) == 0
        with np.load(out) as f:
            assert json.loads(str(f["configuration"]))["motor_angles"] == [0.2, 0.4]
