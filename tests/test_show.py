"""``flexarm show`` and the note on the rig keys an arm file leaves to the paper's values.

show's values are checked against the arm loaded in Python, its marks against the keys written
in the file, its derived quantities against hand sums of the file's numbers, and its frequencies
against ``flexarm modes``; the note is read off stderr of the commands that load an arm file.
"""

from __future__ import annotations

import json
import re

import pytest

from flexarm_pin.cli import main
from flexarm_pin.cli.commands import show
from flexarm_pin.config.files import arm_to_toml, load_arm
from flexarm_pin.model.params import ArmParams, LinkParams, PayloadParams

# a rig that gives its first link fully and its second without hubs, and no payload
PARTIAL = """
[[links]]
length = 0.6
segments = 8
mass = 0.5
EI = 4.0
damping = 0.1
hub_mass = 2.0
hub_inertia = 0.5

[[links]]
length = 0.4
segments = 6
mass = 0.3
EI = 2.0
damping = 0.05
"""
PARTIAL_ABSENT = ["links[2].hub_mass", "links[2].hub_inertia", "payload"]  # the note's words, in file order
PARTIAL_MARKED = {"links[2].hub_mass", "links[2].hub_inertia", "payload.mass", "payload.inertia"}

# EI from the material, damping from the viscous modulus, a rigid second link, a payload without inertia
MATERIAL = """
[[links]]
length = 0.5
segments = 5
mass = 0.4
youngs_modulus = 2e11
second_moment = 3.33e-11
viscous_modulus = 1e9
hub_mass = 1.5

[[links]]
rigid = true
length = 0.3
mass = 0.2
hub_mass = 0.5
hub_inertia = 0.01

[payload]
mass = 0.2
"""
MATERIAL_ABSENT = ["links[1].hub_inertia", "payload.inertia"]

GRAVITY = """
gravity = [0.0, -9.81]

[[links]]
length = 0.5
segments = 6
mass = 0.4
EI = 8.0
damping = 0.1
hub_mass = 1.0
hub_inertia = 0.05

[payload]
mass = 0.05
inertia = 0.001
"""


def complete_arm() -> ArmParams:
    link = LinkParams(length=0.45, segments=7, mass=0.35, EI=5.0, damping=0.12, hub_mass=0.8, hub_inertia=0.07)
    return ArmParams(links=(link, LinkParams(length=0.3, segments=5, mass=0.2, EI=3.0)), payload=PayloadParams(mass=0.05))


def write(tmp_path, text: str, name: str = "arm.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def run_cli(capsys, argv: list[str]) -> tuple[int, str, list[str]]:
    """Exit code, stdout and the lines of stderr of ``flexarm *argv``."""
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err.splitlines()


def show_json(capsys, argv: list[str]) -> dict:
    code, out, err = run_cli(capsys, ["show", *argv, "--json"])
    assert code == 0 and err == []
    return json.loads(out)


def noted_keys(line: str, path) -> list[str]:
    m = re.fullmatch(rf"note: {re.escape(str(path))}: (.+) fell back to the paper's values \(flexarm show .+ lists them\)", line)
    assert m, line
    return m.group(1).split(", ")


@pytest.mark.parametrize(
    "text, marked",
    [
        (PARTIAL, PARTIAL_MARKED),
        (MATERIAL, set(MATERIAL_ABSENT)),
        (GRAVITY, set()),
    ],
    ids=["partial", "material-rigid", "gravity"],
)
def test_show_gives_the_loaded_values_and_marks_exactly_the_absent_keys(capsys, tmp_path, text, marked):
    path = write(tmp_path, text)
    arm = load_arm(path)
    d = show_json(capsys, [str(path)])
    assert len(d["links"]) == arm.n_links
    for shown, link in zip(d["links"], arm.links, strict=True):
        for key in ("length", "segments", "mass", "EI", "damping", "hub_mass", "hub_inertia", "discretization", "rigid"):
            assert shown[key] == getattr(link, key), key
    assert d["payload"] == {"mass": arm.payload.mass, "inertia": arm.payload.inertia, "offset": list(arm.payload.offset)}
    assert d["gravity"] == (None if arm.gravity is None else list(arm.gravity))
    assert set(d["defaulted"]) == marked and len(d["defaulted"]) == len(marked)


def test_the_table_marks_the_same_lines(capsys, tmp_path):
    path = write(tmp_path, PARTIAL)
    code, out, err = run_cli(capsys, ["show", str(path)])
    assert code == 0 and err == []
    section, marked = "", []
    for line in out.splitlines():
        if not line.startswith(" "):
            section = line.split(":")[0]
        elif line.endswith(show.MARK):
            marked.append((section, line.split(":")[0].strip()))
    assert marked == [("link 2", "hub mass"), ("link 2", "hub inertia"), ("payload", "mass"), ("payload", "inertia")]
    assert out.splitlines()[-1] == f"4 values {show.MARK}"


def test_no_file_is_the_paper_arm_every_value_marked(capsys):
    d = show_json(capsys, [])
    assert d["file"] is None
    rig = ("length", "segments", "mass", "EI", "damping", "hub_mass", "hub_inertia")
    assert set(d["defaulted"]) == {f"links[{i}].{k}" for i in (1, 2) for k in rig} | {"payload.mass", "payload.inertia"}
    paper = ArmParams()
    assert [link["hub_inertia"] for link in d["links"]] == [l.hub_inertia for l in paper.links] == [0.1, 0.1]


def test_derived_quantities_against_hand_sums_of_the_file(capsys, tmp_path):
    d = show_json(capsys, [str(write(tmp_path, PARTIAL))])["derived"]
    # link 1: 0.6 m in 8 rods, link 2: 0.4 m in 6; masses 0.5 + 2.0 hub, 0.3 + 1.0 (the paper's hub), payload 0.1 (paper's)
    assert d["rod_length_m"] == pytest.approx([0.6 / 8, 0.4 / 6], rel=1e-15)
    assert d["total_mass_kg"] == pytest.approx(0.5 + 2.0 + 0.3 + 1.0 + 0.1, rel=1e-15)
    assert d["reach_m"] == pytest.approx(1.0, rel=1e-15)
    d = show_json(capsys, [str(write(tmp_path, MATERIAL))])["derived"]
    assert d["rod_length_m"] == pytest.approx([0.5 / 5, 0.3], rel=1e-15)  # a rigid link is one rod
    assert d["total_mass_kg"] == pytest.approx(0.4 + 1.5 + 0.2 + 0.5 + 0.2, rel=1e-15)
    assert d["reach_m"] == pytest.approx(0.8, rel=1e-15)


@pytest.mark.parametrize("text", [PARTIAL, GRAVITY], ids=["horizontal", "gravity"])
def test_frequencies_are_those_of_flexarm_modes(capsys, tmp_path, text):
    path = write(tmp_path, text)
    d = show_json(capsys, [str(path), "--count", "3"])
    assert d["derived"]["about"] == ("straight" if text is PARTIAL else "equilibrium")
    for motors in ("locked", "free"):
        argv = ["modes", str(path), "--count", "3", "--motors", motors]
        if text is GRAVITY:
            argv.append("--equilibrium")
        code, out, _ = run_cli(capsys, argv)
        assert code == 0
        expected = json.loads(out)["frequencies_hz"]
        assert len(expected) == 3 and d["derived"]["frequencies_hz"][motors] == expected


def test_show_motors_agree_with_the_library():
    from flexarm_pin.model.modes import MOTORS

    assert show.MOTORS == MOTORS


@pytest.mark.parametrize("command", ["modes", "linearize", "generate"])
def test_a_partial_file_gives_one_note_naming_exactly_the_absent_keys(capsys, tmp_path, command):
    path = write(tmp_path, PARTIAL)
    argv = {
        "modes": ["modes", str(path), "--count", "2"],
        "linearize": ["linearize", str(path), "-o", str(tmp_path / "lin.npz")],
        "generate": ["generate", str(path), "-o", str(tmp_path / "arm.urdf")],
    }[command]
    code, out, err = run_cli(capsys, argv)
    assert code == 0
    notes = [line for line in err if line.startswith("note:")]
    assert len(notes) == 1
    assert noted_keys(notes[0], path) == PARTIAL_ABSENT
    assert "note" not in out
    if command == "modes":
        json.loads(out)  # stdout stays the JSON


def test_the_note_names_material_and_rigid_keys_as_given(capsys, tmp_path):
    path = write(tmp_path, MATERIAL)
    code, _, err = run_cli(capsys, ["generate", str(path), "-o", str(tmp_path / "arm.urdf")])
    assert code == 0 and len(err) == 1
    assert noted_keys(err[0], path) == MATERIAL_ABSENT


@pytest.mark.parametrize("command", ["linearize", "simulate"])
def test_a_scenario_naming_a_partial_arm_file_notes_it_once(capsys, tmp_path, command):
    arm = write(tmp_path, PARTIAL)
    scenario = write(tmp_path, 'arm = "arm.toml"\n[simulation]\nduration = 0.01\noutput_dt = 0.005\n', "scenario.toml")
    output = tmp_path / ("lin.npz" if command == "linearize" else "run.npz")
    code, out, err = run_cli(capsys, [command, str(scenario), "-o", str(output)])
    assert code == 0 and "note" not in out
    notes = [line for line in err if line.startswith("note:")]
    assert len(notes) == 1 and noted_keys(notes[0], arm) == PARTIAL_ABSENT


@pytest.mark.parametrize("kind", ["complete", "empty", "none"])
def test_no_note_for_a_complete_or_empty_file_or_no_file(capsys, tmp_path, kind):
    if kind == "none":
        argv = ["modes", "--count", "1"]
    else:
        text = arm_to_toml(complete_arm()) if kind == "complete" else ""
        argv = ["modes", str(write(tmp_path, text)), "--count", "1"]
    code, out, err = run_cli(capsys, argv)
    assert code == 0 and err == []
    json.loads(out)
    if kind == "complete":
        assert show_json(capsys, [argv[1]])["defaulted"] == []


def test_a_file_giving_every_rig_key_but_no_options_prints_no_note(capsys, tmp_path):
    # width, thickness, discretization, rigid, payload.offset and gravity are not rig values of the paper's
    text = PARTIAL.replace("damping = 0.05\n", "damping = 0.05\nhub_mass = 1.0\nhub_inertia = 0.1\n")
    text += "\n[payload]\nmass = 0.1\ninertia = 0.005\n"
    code, _, err = run_cli(capsys, ["modes", str(write(tmp_path, text)), "--count", "1"])
    assert code == 0 and err == []


@pytest.mark.parametrize(
    "text, message",
    [
        (None, "file not found"),
        ("[[links]]\nhub_inertial = 0.1\n", "unknown key arm.toml.links[1].hub_inertial"),
        ("[[links]]\nhub_inertia = -0.1\n", "arm.toml.links[1].hub_inertia must be non-negative"),
    ],
    ids=["missing", "unknown-key", "negative"],
)
@pytest.mark.parametrize("as_json", [False, True])
def test_bad_input_is_one_line_exit_2(capsys, tmp_path, text, message, as_json):
    path = tmp_path / "arm.toml"
    if text is not None:
        path.write_text(text)
    code, out, err = run_cli(capsys, ["show", str(path), *(["--json"] if as_json else [])])
    assert code == 2 and out == ""
    assert len(err) == 1 and err[0].startswith("flexarm show: error: ") and message in err[0]


def test_a_command_that_fails_after_reading_a_partial_file_prints_only_its_error(capsys, tmp_path):
    # under gravity the straight arm is no equilibrium: modes without --equilibrium refuses, in one line
    path = write(tmp_path, GRAVITY.replace("hub_inertia = 0.05\n", ""))
    code, out, err = run_cli(capsys, ["modes", str(path), "--count", "2"])
    assert code == 2 and out == ""
    assert len(err) == 1 and err[0].startswith("flexarm modes: error: ") and "--equilibrium" in err[0]
    code, out, err = run_cli(capsys, ["modes", str(path), "--count", "2", "--equilibrium"])
    assert code == 0 and len(err) == 1 and noted_keys(err[0], path) == ["links[1].hub_inertia"]


def test_an_identification_config_notes_its_start_arms_defaults(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    from flexarm_pin.identify.config import load_identify

    example = Path(__file__).resolve().parents[1] / "examples" / "identify"
    done = subprocess.run([sys.executable, str(example / "make_records.py"), str(tmp_path)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    (tmp_path / "identify.toml").write_text((example / "identify.toml").read_text())
    assert load_identify(tmp_path / "identify.toml").arm_note is None  # the example's arm file gives every rig key
    arm = tmp_path / "arm.toml"
    text = arm.read_text()
    second = text.index("[[links]]", text.index("[[links]]") + 1)
    arm.write_text(text[:second] + text[second:].replace("hub_inertia = 0.1\n", "", 1))
    note = load_identify(tmp_path / "identify.toml").arm_note
    assert note is not None and noted_keys(note, arm) == ["links[2].hub_inertia"]
