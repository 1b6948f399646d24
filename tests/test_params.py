"""Parameter validation (flexarm_pin.model.params) and the arm TOML reader (flexarm_pin.config.files).

Every invalid value is a ValueError whose message names the field; a bad arm file
(unknown key, wrong type, malformed TOML, missing file) names the problem; through
``flexarm generate`` the same errors exit 2 with one line on stderr and no output file.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math

import pytest

from flexarm_pin.config.files import arm_from_dict, load_arm
from flexarm_pin.model.params import ArmParams, LinkParams, PayloadParams

NAN, INF = float("nan"), float("inf")

BAD_LINKS = [
    ("length", -0.5),
    ("length", 0.0),
    ("length", INF),
    ("length", NAN),
    ("length", "0.5"),
    ("segments", 0),
    ("segments", -3),
    ("segments", 2.5),
    ("segments", 3.0),
    ("segments", True),
    ("mass", NAN),
    ("mass", 0.0),
    ("mass", -1.0),
    ("EI", 0.0),
    ("EI", -6.66),
    ("damping", -0.15),
    ("damping", NAN),
    ("hub_mass", -1.0),
    ("hub_inertia", -0.1),
    ("width", 0.0),
    ("thickness", -0.002),
    ("discretization", "fourth_order"),
    ("discretization", None),
]


@pytest.mark.parametrize("name, value", BAD_LINKS, ids=[f"{n}={v!r}" for n, v in BAD_LINKS])
def test_invalid_link_parameter_names_the_field(name, value):
    with pytest.raises(ValueError, match=rf"\blink\.{name}\b"):
        LinkParams(**{name: value})


BAD_PAYLOADS = [("mass", -0.1), ("inertia", -0.005), ("mass", NAN), ("inertia", INF)]


@pytest.mark.parametrize("name, value", BAD_PAYLOADS, ids=[f"{n}={v!r}" for n, v in BAD_PAYLOADS])
def test_invalid_payload_names_the_field(name, value):
    with pytest.raises(ValueError, match=rf"\bpayload\.{name}\b"):
        PayloadParams(**{name: value})


def test_invalid_arm():
    with pytest.raises(ValueError, match=r"arm\.links"):
        ArmParams(links=())
    with pytest.raises(ValueError, match=r"arm\.links\[2\]"):
        ArmParams(links=(LinkParams(), "a link"))
    with pytest.raises(ValueError, match=r"arm\.payload"):
        ArmParams(payload=0.1)


def test_zero_damping_hub_and_payload_are_allowed():
    LinkParams(damping=0.0, hub_mass=0.0, hub_inertia=0.0)
    PayloadParams(mass=0.0, inertia=0.0)
    assert LinkParams(segments=1).segments == 1


def test_paper_defaults():
    link = LinkParams()
    assert (link.length, link.segments, link.mass, link.damping) == (0.5, 99, 0.3925, 0.15)
    assert (link.hub_mass, link.hub_inertia) == (1.0, 0.1)
    assert link.EI == pytest.approx(200e9 * 3.33e-11, rel=1e-15)
    assert link.spring_stiffness == pytest.approx(6.66 * 99 / 0.5, rel=1e-14)
    assert ArmParams().payload == PayloadParams(mass=0.1, inertia=0.005)
    assert ArmParams().n_links == 2
    assert ArmParams().total_mass == pytest.approx(2 * (0.3925 + 1.0) + 0.1, rel=1e-15)
    assert ArmParams().reach == 1.0


def test_node_masses_sum_to_the_link():
    link = LinkParams(segments=7, mass=0.47)
    m = link.node_masses
    assert len(m) == 8
    assert m[0] == m[-1] == pytest.approx(0.47 / 14, rel=1e-15)
    assert all(mi == pytest.approx(0.47 / 7, rel=1e-15) for mi in m[1:-1])
    assert m.sum() == pytest.approx(0.47, rel=1e-14)


def test_params_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        LinkParams().length = 1.0


# --------------------------------------------------------------------------------------
# The arm TOML (config.py)
# --------------------------------------------------------------------------------------


def write(tmp_path, text: str, name: str = "arm.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_empty_arm_file_is_the_paper_arm(tmp_path):
    assert load_arm(write(tmp_path, "")) == ArmParams()
    assert load_arm(None) == ArmParams()


def test_full_arm_file(tmp_path):
    text = """
[[links]]
length = 0.62
segments = 7
mass = 0.47
EI = 5.3
damping = 0.11
hub_mass = 1.3
hub_inertia = 0.085
[[links]]
length = 0.41
segments = 5
[payload]
mass = 0.16
inertia = 0.0043
"""
    arm = load_arm(write(tmp_path, text))
    assert arm.links[0] == LinkParams(length=0.62, segments=7, mass=0.47, EI=5.3, damping=0.11, hub_mass=1.3, hub_inertia=0.085)
    assert arm.links[1] == LinkParams(length=0.41, segments=5)
    assert arm.payload == PayloadParams(mass=0.16, inertia=0.0043)


def test_youngs_modulus_times_second_moment_is_EI(tmp_path):
    arm = load_arm(write(tmp_path, "[[links]]\nyoungs_modulus = 2e11\nsecond_moment = 3.33e-11\n"))
    assert arm.links[0].EI == 2e11 * 3.33e-11
    assert arm.links[0].EI == pytest.approx(LinkParams().EI, rel=1e-15)


def test_viscous_modulus_gives_the_lumped_damping(tmp_path):
    """c = C_v J_l / eta (paper, after eq. 10)."""
    text = "[[links]]\nlength = 0.4\nsegments = 8\nyoungs_modulus = 2e11\nviscous_modulus = 3e8\nsecond_moment = 2e-11\n"
    link = load_arm(write(tmp_path, text)).links[0]
    assert link.damping == pytest.approx(3e8 * 2e-11 / (0.4 / 8), rel=1e-14)
    assert link.EI == 2e11 * 2e-11


@pytest.mark.parametrize(
    "text, pattern",
    [
        ("[[links]]\nlenght = 0.5\n", r"unknown key .*lenght"),
        ("[[links]]\nlength = 0.5\ncolour = 'red'\n", r"unknown key .*colour"),
        ("[payload]\nmas = 0.1\n", r"unknown key .*payload\.mas"),
        ("[arm]\nlinks = 2\n", r"unknown key .*arm"),
        ("[[links]]\nlength = '0.5'\n", r"links\[1\]\.length must be a number"),
        ("[[links]]\nsegments = 5.0\n", r"links\[1\]\.segments must be an integer"),
        ("[[links]]\nsegments = true\n", r"links\[1\]\.segments must be an integer"),
        ("[[links]]\n[[links]]\nmass = [1]\n", r"links\[2\]\.mass must be a number"),
        ("[[links]]\ndiscretization = 2\n", r"links\[1\]\.discretization must be a string"),
        ("[payload]\nmass = 'heavy'\n", r"payload\.mass must be a number"),
        ("links = 3\n", r"links must be a non-empty array"),
        ("[[links]]\nlength = -0.5\n", r"links\[1\]\.length must be positive"),
        ("[[links]]\nsegments = 0\n", r"links\[1\]\.segments must be at least 1"),
        ("[[links]]\ndamping = -0.1\n", r"links\[1\]\.damping must be non-negative"),
        ("[[links]]\ndiscretization = 'exact'\n", r"links\[1\]\.discretization must be one of"),
        ("[payload]\nmass = -0.1\n", r"payload\.mass must be non-negative"),
        ("[[links]]\nEI = 1.0\nyoungs_modulus = 2e11\nsecond_moment = 1e-11\n", r"EI or youngs_modulus"),
        ("[[links]]\nyoungs_modulus = 2e11\n", r"youngs_modulus and second_moment go together"),
    ],
)
def test_bad_arm_file_names_the_problem(tmp_path, text, pattern):
    with pytest.raises(ValueError, match=pattern) as err:
        load_arm(write(tmp_path, text))
    assert "arm.toml" in str(err.value)


def test_malformed_toml(tmp_path):
    with pytest.raises(ValueError, match=r"malformed TOML in .*arm\.toml"):
        load_arm(write(tmp_path, "[[links]\nlength = 0.5\n"))
    with pytest.raises(ValueError, match=r"malformed TOML"):
        load_arm(write(tmp_path, "[[links]]\nlength = \n"))


def test_missing_file(tmp_path):
    with pytest.raises(ValueError, match=r"file not found: .*nowhere\.toml"):
        load_arm(tmp_path / "nowhere.toml")


def test_arm_from_dict_where_prefix():
    with pytest.raises(ValueError, match=r"^scenario_arm\.links\[1\]\.mass must be"):
        arm_from_dict({"links": [{"mass": math.nan}]}, where="scenario_arm")


# --------------------------------------------------------------------------------------
# Through the command line: a clear one-line error and no output file
# --------------------------------------------------------------------------------------


@pytest.mark.skipif(
    importlib.util.find_spec("flexarm_pin.cli.commands.generate") is None, reason="flexarm generate not registered yet"
)
@pytest.mark.parametrize(
    "text, pattern",
    [
        ("[[links]]\nlength = -0.5\n", "length"),
        ("[[links]]\nsegments = 0\n", "segments"),
        ("[[links]]\nmass = nan\n", "mass"),
        ("[[links]]\ndamping = -1.0\n", "damping"),
        ("[[links]]\nsegments = 2.5\n", "segments"),
        ("[[links]]\ndiscretization = 'exact'\n", "discretization"),
        ("[payload]\nmass = -0.1\n", "payload.mass"),
        ("[[links]]\nlenght = 0.5\n", "lenght"),
        ("[[links]\n", "malformed TOML"),
    ],
)
def test_generate_bad_input_exits_2_without_output(tmp_path, capsys, text, pattern):
    from flexarm_pin.cli import main

    out = tmp_path / "out.urdf"
    assert main(["generate", str(write(tmp_path, text)), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and pattern in err and "Traceback" not in err
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [tmp_path / "arm.toml"]  # no partial or temporary file
