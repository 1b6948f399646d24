"""Tests of flexarm_pin.report.replay and ``flexarm view``.

The scene is checked as the browser receives it: the meshcat commands that the
exported page replays, decoded from its HTML.  The run is synthetic (a swing
with bending, no simulation), so these tests depend on no other stage.
"""

from __future__ import annotations

import base64
import re

import numpy as np
import pinocchio as pin
import pytest
import umsgpack

from flexarm_pin.cli import main
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams, LinkParams
from flexarm_pin.report import replay
from flexarm_pin.simulation.results import RunResult

SPEED = 0.5
STROBE = 4


def bending_run(*, segments: int = 6, duration: float = 1.0, samples: int = 201, desired: bool = True) -> RunResult:
    """Two links swinging by 1.2 and 0.8 rad while every pseudo-joint bends and unbends."""
    arm = ArmModel.from_params(ArmParams(links=(LinkParams(segments=segments), LinkParams(segments=segments))))
    t = np.linspace(0.0, duration, samples)
    s = 0.5 * (1.0 - np.cos(np.pi * t / duration))
    q = np.zeros((samples, arm.nv))
    q[:, arm.spring_v] = 0.1 * np.sin(2 * np.pi * t / duration)[:, None]
    q[:, arm.motor_v] = np.outer(s, [1.2, 0.8])
    ends = arm.ends_trajectory(q)
    return RunResult(
        t=t,
        q=q,
        v=np.gradient(q, t, axis=0),
        z=np.zeros((samples, 2)),
        u=np.zeros((samples, 2)),
        ends=ends,
        urdf=arm.urdf,
        reach=arm.reach,
        ends_desired=ends + np.array([0.01, 0.0]) if desired else None,
    )


def scene_commands(html: str) -> list[dict]:
    """The meshcat commands that a static page replays, decoded, in page order."""
    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([^"]*)"\)', html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def _objects(commands: list[dict]) -> dict[str, dict]:
    return {c["path"]: c["object"] for c in commands if c["type"] == "set_object"}


def _vertices(obj: dict) -> np.ndarray:
    """(n, 3) vertices of a set_object command's first (buffer) geometry."""
    packed = obj["geometries"][0]["data"]["attributes"]["position"]
    return np.frombuffer(packed["array"].data, dtype=np.float32).reshape(-1, 3)


def _property(commands: list[dict], path: str, name: str):
    (value,) = [c["value"] for c in commands if c["type"] == "set_property" and c["path"] == path and c["property"] == name]
    return value


@pytest.fixture(scope="module")
def run() -> RunResult:
    return bending_run()


@pytest.fixture(scope="module")
def page(run, tmp_path_factory) -> tuple[str, list[dict]]:
    path = tmp_path_factory.mktemp("replay") / "replay.html"
    replay.write_html(run, path, strobe=STROBE, speed=SPEED)
    html = path.read_text()
    return html, scene_commands(html)


def test_page_is_self_contained(page):
    html, commands = page
    assert "new MeshCat.Viewer" in html
    assert "<script src" not in html  # the viewer's JavaScript is inlined
    assert commands


def test_scene_holds_arm_paths_markers_and_fading_ghosts(run, page):
    _, commands = page
    objects = _objects(commands)
    arm = ArmModel.from_urdf(run.urdf)
    visuals = pin.buildGeomFromUrdfString(arm.model, run.urdf, pin.GeometryType.VISUAL)
    for g in visuals.geometryObjects:
        assert f"/meshcat/arm/visuals/{g.name}" in objects
    for name in ("paths/link1_end", "paths/link2_end", "paths/link2_end_desired", "markers/start", "markers/end"):
        assert f"/meshcat/{name}" in objects
    opacity = [objects[f"/meshcat/ghosts/{j}"]["materials"][0]["opacity"] for j in range(STROBE)]
    assert "/meshcat/ghosts/4" not in objects
    assert np.all(np.diff(opacity) > 0) and 0 < opacity[0] and opacity[-1] < 1


def test_paths_and_markers_follow_the_run(run, page):
    _, commands = page
    objects = _objects(commands)
    tip = _vertices(objects["/meshcat/paths/link2_end"])[:, :2]
    # A ribbon's vertices come in pairs either side of the path.
    np.testing.assert_allclose(0.5 * (tip[0::2] + tip[1::2]), run.ends[:, -1], atol=1e-6)
    desired = _vertices(objects["/meshcat/paths/link2_end_desired"])[:, :2]
    np.testing.assert_allclose(0.5 * (desired[0::2] + desired[1::2]), run.ends_desired[:, -1], atol=1e-6)
    start = _vertices(objects["/meshcat/markers/start"])[:-2, :2]  # a closed ring: drop the repeated pair
    np.testing.assert_allclose(start.mean(axis=0), run.ends_desired[0, -1], atol=1e-6)
    end = _vertices(objects["/meshcat/markers/end"])
    np.testing.assert_allclose(end[0, :2], run.ends_desired[-1, -1], atol=1e-6)  # the star's centre


def test_animation_is_the_runs_forward_kinematics(run, page):
    _, commands = page
    (command,) = [c for c in commands if c["type"] == "set_animation"]
    clips = {a["path"]: a["clip"] for a in command["animations"]}
    assert command["options"]["play"] and command["options"]["repetitions"] == np.inf
    arm = ArmModel.from_urdf(run.urdf)
    n_visuals = len(pin.buildGeomFromUrdfString(arm.model, run.urdf, pin.GeometryType.VISUAL).geometryObjects)
    assert len(clips) == n_visuals
    assert all(c["fps"] == SPEED for c in clips.values())  # keyframe times are simulated seconds

    clip = clips["/meshcat/arm/visuals/link2_rod6_1"]  # the payload sphere, centred on the tip
    tracks = {tr["name"]: tr["keys"] for tr in clip["tracks"]}
    times = np.array([key["time"] for key in tracks[".position"]])
    k = np.searchsorted(run.t, times + run.t[0] - 1e-12)
    np.testing.assert_allclose(run.t[k] - run.t[0], times, atol=1e-12)
    assert k[0] == 0 and k[-1] == len(run.t) - 1
    assert np.diff(times)[:-1].min() >= 1.0 / replay.FRAME_RATE - 1e-9
    position = np.array([key["value"] for key in tracks[".position"]])
    np.testing.assert_allclose(position[:, :2], run.ends[k, -1], atol=1e-9)
    np.testing.assert_allclose(position[:, 2], 0.0, atol=1e-12)
    # The last rod turns about z by the sum of all relative joint angles.
    theta = run.q[k].sum(axis=1)
    quaternion = np.array([key["value"] for key in tracks[".quaternion"]])  # x y z w
    expected = np.column_stack([np.zeros((len(k), 2)), np.sin(theta / 2), np.cos(theta / 2)])
    np.testing.assert_allclose(np.abs(np.sum(quaternion * expected, axis=1)), 1.0, atol=1e-9)


def test_camera_looks_down_on_the_whole_motion(run, page):
    _, commands = page
    camera = "/Cameras/default/rotated/<object>"
    fov = _property(commands, camera, "fov")
    position = np.array(_property(commands, camera, "position"))
    assert position[0] == 0 and position[2] == 0 and position[1] > 0  # straight above, in the y-up camera frame
    (shift,) = [c["matrix"] for c in commands if c["type"] == "set_transform" and c["path"] == "/meshcat"]
    center = -np.array(shift[12:14])  # column-major 4x4: the translation is last
    half_view = position[1] * np.tan(np.radians(fov) / 2)
    for points in (run.ends, run.ends_desired):
        assert np.all(np.abs(points.reshape(-1, 2) - center) < half_view)


def test_without_desired_path_the_markers_sit_on_the_traced_tip(tmp_path):
    run = bending_run(desired=False)
    path = tmp_path / "replay.html"
    replay.write_html(run, path)
    objects = _objects(scene_commands(path.read_text()))
    assert "/meshcat/paths/link2_end_desired" not in objects
    assert not any(p.startswith("/meshcat/ghosts") for p in objects)
    np.testing.assert_allclose(_vertices(objects["/meshcat/markers/end"])[0, :2], run.ends[-1, -1], atol=1e-6)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"strobe": -1}, "strobe"),
        ({"strobe": 1.5}, "strobe"),
        ({"strobe": True}, "strobe"),
        ({"speed": 0.0}, "speed"),
        ({"speed": float("nan")}, "speed"),
    ],
)
def test_bad_options_leave_no_file(run, tmp_path, kwargs, message):
    with pytest.raises(ValueError, match=message):
        replay.write_html(run, tmp_path / "replay.html", **kwargs)
    assert list(tmp_path.iterdir()) == []


def test_run_not_matching_its_urdf_is_rejected(run, tmp_path):
    bad = run.replace(q=run.q[:, :-1])
    with pytest.raises(ValueError, match=r"run's q must be \(201, 12\)"):
        replay.write_html(bad, tmp_path / "replay.html")
    assert list(tmp_path.iterdir()) == []


def test_server_stops_with_its_context():
    with replay.meshcat_server() as vis:
        server = vis.window.server_proc
        assert server.poll() is None
        assert vis.url().startswith("http://127.0.0.1:")
    assert server.poll() is not None


def test_keyframes_at_most_frame_rate_first_and_last_kept():
    fine = np.linspace(0.0, 1.0, 1001)
    k = replay._keyframes(fine)
    assert k[0] == 0 and k[-1] == 1000
    assert np.diff(fine[k])[:-1].min() >= 1.0 / replay.FRAME_RATE - 1e-12  # the last interval may be shorter
    coarse = np.linspace(0.0, 1.0, 11)
    np.testing.assert_array_equal(replay._keyframes(coarse), np.arange(11))


def test_ribbon_has_its_width_and_skips_a_point():
    angle = np.linspace(0.0, np.pi, 50)
    arc = np.column_stack([np.cos(angle), np.sin(angle)])
    v = replay._ribbon(arc, width=0.02, z=0.1).vertices
    np.testing.assert_allclose(np.linalg.norm(v[0::2, :2] - v[1::2, :2], axis=1), 0.02, rtol=1e-5)
    np.testing.assert_allclose(v[:, 2], 0.1, rtol=1e-6)
    assert replay._ribbon(np.zeros((5, 2)), width=0.02, z=0.0) is None


def test_cli_writes_html(run, tmp_path, capsys):
    npz = tmp_path / "run.npz"
    run.save(npz)
    out = tmp_path / "out" / "replay.html"
    assert main(["view", str(npz), "--html", str(out), "--strobe", "2", "--speed", "0.25"]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    objects = _objects(scene_commands(out.read_text()))
    assert "/meshcat/ghosts/1" in objects


def test_cli_serves_and_returns_with_no_wait(run, tmp_path, capsys):
    npz = tmp_path / "run.npz"
    run.save(npz)
    assert main(["view", str(npz), "--no-wait"]) == 0
    assert re.search(r"at http://127\.0\.0\.1:\d+/static/", capsys.readouterr().out)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["missing.npz"], "cannot read run file"),
        (["RUN", "--strobe", "-1"], "strobe must be a non-negative integer"),
        (["RUN", "--speed", "0"], "speed must be a positive number"),
    ],
)
def test_cli_bad_input_is_one_line_and_no_file(run, tmp_path, capsys, argv, message):
    npz = tmp_path / "run.npz"
    run.save(npz)
    out = tmp_path / "replay.html"
    argv = [str(npz) if a == "RUN" else str(tmp_path / a) if a.endswith(".npz") else a for a in argv]
    assert main(["view", *argv, "--html", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_run_of_a_urdf_without_link_ends_is_rejected(tmp_path):
    urdf = """<robot name="pendulum"><link name="base"/>
      <link name="rod"><inertial><mass value="1"/>
        <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0.1"/></inertial></link>
      <joint name="swing" type="revolute"><parent link="base"/><child link="rod"/><axis xyz="0 0 1"/>
        <limit lower="-3" upper="3" effort="1" velocity="1"/></joint></robot>"""
    zeros = np.zeros((2, 1))
    run = RunResult(t=np.array([0.0, 1.0]), q=zeros, v=zeros, z=zeros, u=zeros, ends=np.zeros((2, 0, 2)), urdf=urdf, reach=1.0)
    with pytest.raises(ValueError, match="no link"):
        replay.write_html(run, tmp_path / "replay.html")
    assert list(tmp_path.iterdir()) == []


def test_a_server_started_beforehand_draws_the_same_scene_and_is_stopped(run, page, tmp_path):
    from concurrent.futures import ThreadPoolExecutor

    path = tmp_path / "replay.html"
    with ThreadPoolExecutor(max_workers=1) as pool:
        server = replay.start_server(pool)
        process, _ = server.result()
        assert process.poll() is None  # up before the page is written
        replay.write_html(run, path, strobe=STROBE, speed=SPEED, arm=ArmModel.from_urdf(run.urdf))
        replay.write_html(run, path, strobe=STROBE, speed=SPEED, server=server.result())
    assert process.poll() is not None  # stopped with the page written

    def without_ids(x):  # meshcat gives every object a new uuid
        if isinstance(x, dict):
            return {k: without_ids(v) for k, v in x.items() if k not in ("uuid", "geometry", "material")}
        return [without_ids(v) for v in x] if isinstance(x, list) else x

    assert without_ids(scene_commands(path.read_text())) == without_ids(page[1])
