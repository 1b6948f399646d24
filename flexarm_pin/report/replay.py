"""Replay: results -> a meshcat scene in the browser (last stage of the data flow, beside the report).

The replay reads a :class:`~flexarm_pin.simulation.results.RunResult` and never simulates.
The arm's visual geometry comes from the URDF recorded with the run, loaded in
memory and drawn by Pinocchio's ``MeshcatVisualizer``.  Its motion is one
meshcat ``Animation``: keyframes of every visual's placement, computed with
Pinocchio's forward kinematics from ``run.q``, which the browser plays and
interpolates itself (play, pause, time slider), with no Python loop.

Paths, markers and stroboscopic ghosts are flat ribbons in the x-y plane
(WebGL draws a ``Line`` one pixel wide whatever its ``linewidth``).  The scene
is drawn for a top view, like the paper's figures: layers are stacked in z so
that the arm hides ghosts and paths, and the markers stay on top.
"""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import tempfile
from collections.abc import Iterator
from concurrent.futures import Executor, Future
from pathlib import Path

import numpy as np
import pinocchio as pin

from flexarm_pin.errors import ConfigError
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.simulation.results import RunResult
from flexarm_pin.simulation.stepping import GRID_ROUNDING

FRAME_RATE = 60.0  # keyframes per simulated second, at most; the browser interpolates between them
CAMERA_FOV = 30.0  # deg, vertical; narrow, so that the top view is nearly a plan view
MARGIN = 1.15  # the camera frames the motion's bounding box enlarged by this factor, plus 5 cm
MAX_PATH_POINTS = 4000  # longer paths are decimated before they are drawn
BACKGROUND = "white"  # a colour preset of Pinocchio's MeshcatVisualizer
STRIP_DISPLAY_THICKNESS = 0.02  # m: the 2 mm strip seen from above is a hairline; drawn this thick in the plane

# Height of each layer, m: the strip spans +-1 mm, hubs and payload +-20 mm.
Z_GRID = -0.021
Z_GHOSTS = -0.006  # ghost j at Z_GHOSTS + j * 0.1 mm: later ghosts over earlier ones
Z_PATHS = -0.004
Z_DESIRED = -0.003
Z_MARKERS = 0.021

# Widths and sizes, as fractions of the framed radius.
PATH_WIDTH = 0.006
GHOST_WIDTH = 0.015
MARKER_RADIUS = 0.03

GHOST_COLOR = 0x3373CC  # the strip's colour in urdf_templates/robot.xml
GHOST_OPACITY = (0.12, 0.5)  # of the first and the last ghost
TIP_COLOR = 0xD62728
ELBOW_COLOR = 0x2CA02C
DESIRED_COLOR = 0x222222
MARKER_COLOR = 0x222222


def _meshcat():
    try:
        import meshcat
        import meshcat.animation
        import meshcat.geometry
        import meshcat.transformations
    except ImportError as e:
        raise ImportError("the replay needs meshcat: pip install meshcat") from e
    return meshcat


def _checked_arm(run: RunResult, *, strobe: int, speed: float, arm: ArmModel | None = None) -> ArmModel:
    """The run's arm (``arm`` if given: it must be that arm), once the options and the run's shapes are checked."""
    if isinstance(strobe, bool) or not isinstance(strobe, (int, np.integer)) or strobe < 0:
        raise ConfigError(f"strobe must be a non-negative integer, got {strobe!r}")
    if isinstance(speed, bool) or not isinstance(speed, (int, float)) or not (np.isfinite(speed) and speed > 0):
        raise ConfigError(f"speed must be a positive number, got {speed!r}")
    run.joint_states("the replay")  # it poses every rod: a file without every joint cannot be replayed
    arm = ArmModel.from_urdf(run.urdf) if arm is None else arm
    if arm.urdf != run.urdf:
        raise ConfigError("arm is not the run's arm (their URDFs differ)")
    if not arm.end_frames:
        raise ConfigError("the run's URDF has no link{i}_end frames: nothing marks where the links end")
    t = np.asarray(run.t)
    if t.ndim != 1 or t.size < 1:
        raise ConfigError(f"run's t must be (K,) with K >= 1, got {t.shape}")
    if np.any(np.diff(t) <= 0):
        raise ConfigError("run's times must be strictly increasing")
    k, n = t.size, len(arm.end_frames)
    shapes = {"q": (k, arm.model.nq), "ends": (k, n, 2), "ends_desired": (k, n, 2)}
    for name, shape in shapes.items():
        a = getattr(run, name)
        if a is not None and np.shape(a) != shape:
            raise ConfigError(f"run's {name} must be {shape} to match its t and URDF, got {np.shape(a)}")
    return arm


def _keyframes(t: np.ndarray) -> np.ndarray:
    """Indices of the samples played: at most FRAME_RATE per simulated second, first and last included."""
    if len(t) < 2:
        return np.arange(len(t))
    stride = max(1, int(np.ceil((len(t) - 1) / ((t[-1] - t[0]) * FRAME_RATE) - GRID_ROUNDING)))
    idx = np.arange(0, len(t), stride)
    return idx if idx[-1] == len(t) - 1 else np.append(idx, len(t) - 1)


def _ribbon(points: np.ndarray, *, width: float, z: float):
    """Flat strip ``width`` (m) wide along the polyline ``points`` (n, 2), at height z (m).

    Returns a ``TriangularMeshGeometry``, or None for a polyline of no length.
    """
    p = np.asarray(points, dtype=float)
    keep = np.ones(len(p), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-9  # a repeated point has no tangent
    p = p[keep]
    stride = -(-len(p) // MAX_PATH_POINTS)
    if stride > 1:
        p = np.vstack([p[::stride], p[-1:]])
    if len(p) < 2:
        return None
    tangent = np.gradient(p, axis=0)
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    sides = np.stack([p + 0.5 * width * normal, p - 0.5 * width * normal], axis=1).reshape(-1, 2)
    i = 2 * np.arange(len(p) - 1)[:, None]
    faces = np.vstack([i + np.array([0, 1, 2]), i + np.array([1, 3, 2])])
    return _meshcat().geometry.TriangularMeshGeometry(np.column_stack([sides, np.full(len(sides), z)]), faces)


def _star(center: np.ndarray, *, radius: float, z: float):
    """Filled five-pointed star of outer ``radius`` (m), one point up."""
    radii = np.tile([radius, 0.4 * radius], 5)
    angle = np.pi / 2 + np.pi * np.arange(10) / 5
    rim = center + radii[:, None] * np.column_stack([np.cos(angle), np.sin(angle)])
    vertices = np.column_stack([np.vstack([center, rim]), np.full(11, z)])
    k = np.arange(1, 11)
    return _meshcat().geometry.TriangularMeshGeometry(vertices, np.column_stack([np.zeros_like(k), k, k % 10 + 1]))


def _circle(center: np.ndarray, *, radius: float, z: float):
    """Ring of mean ``radius`` (m): an open circle marker."""
    angle = np.linspace(0.0, 2 * np.pi, 65)
    return _ribbon(center + radius * np.column_stack([np.cos(angle), np.sin(angle)]), width=0.4 * radius, z=z)


def _put(vis, name: str, geometry, color: int, opacity: float = 1.0) -> None:
    """Add ``geometry`` (skipped if None) at ``name`` in an unlit colour, unchanged by the lights."""
    if geometry is not None:
        vis[name].set_object(geometry, _meshcat().geometry.MeshBasicMaterial(color=color, opacity=opacity))


def _animate(vis, viz, arm: ArmModel, visual_model, t: np.ndarray, q: np.ndarray, *, speed: float):
    """The meshcat Animation of every visual along ``q``, and the arm's centerline at each keyframe."""
    meshcat = _meshcat()
    data, geom_data = viz.data, viz.visual_data
    nodes = [viz.getViewerNodeName(g, pin.GeometryType.VISUAL) for g in visual_model.geometryObjects]
    # A keyframe's "frame" is its simulated time, s: a clip frame rate equal to ``speed`` plays it at that speed.
    animation = meshcat.animation.Animation(default_framerate=speed)
    shapes = []
    for k in _keyframes(t):
        pin.forwardKinematics(arm.model, data, q[k])
        pin.updateGeometryPlacements(arm.model, data, visual_model, geom_data)
        frame = animation.at_frame(vis, float(t[k] - t[0]))
        for node, placement in zip(nodes, geom_data.oMg, strict=True):
            xyzquat = pin.SE3ToXYZQUAT(placement)  # x y z qx qy qz qw, three.js's order
            frame[node].set_property("position", "vector3", xyzquat[:3].tolist())
            frame[node].set_property("quaternion", "quaternion", xyzquat[3:].tolist())
        shapes.append(arm.nodes(q[k], data)[:, :2])
    return animation, shapes


def _frame_camera(vis, points: np.ndarray) -> float:
    """Look straight down on the bounding box of ``points`` (n, 2), m, so that it fits; return the framed radius, m.

    meshcat's orbit controls turn about the world origin, so the scene (``vis``
    and the grid) is shifted to bring the box's centre there.
    """
    tf = _meshcat().transformations
    lo, hi = points.min(axis=0), points.max(axis=0)
    radius = MARGIN * 0.5 * float(np.max(hi - lo)) + 0.05
    cx, cy = 0.5 * (lo + hi)
    vis.set_transform(tf.translation_matrix([-cx, -cy, 0.0]))
    vis["/Grid"].set_transform(tf.translation_matrix([-cx, -cy, Z_GRID]))
    camera = vis["/Cameras/default/rotated/<object>"]
    camera.set_property("fov", CAMERA_FOV)
    # The camera's parent frame is y-up: this is straight above the origin, screen up = +y.
    camera.set_property("position", [0.0, radius / np.tan(np.radians(CAMERA_FOV) / 2), 0.0])
    return radius


def _thicken_strips(visual_model) -> None:
    """Draw each box (a rod's strip) at least STRIP_DISPLAY_THICKNESS thick in the x-y plane: display only."""
    import coal

    for g in visual_model.geometryObjects:
        if isinstance(g.geometry, coal.Box):
            x, y, z = 2.0 * np.asarray(g.geometry.halfSide)
            g.geometry = coal.Box(x, max(y, STRIP_DISPLAY_THICKNESS), z)


def build_scene(run: RunResult, vis, *, strobe: int = 0, speed: float = 1.0, arm: ArmModel | None = None, data=None) -> None:
    """Draw ``run`` into a meshcat visualizer, animated in the browser.

    Parameters
    ----------
    run : RunResult
        Read only: its URDF gives the geometry, its ``q`` the motion.
    vis : meshcat.Visualizer
        The scene replaces whatever is under ``vis``'s path.
    strobe : int
        Number of ghost configurations, evenly spaced in time from the first
        sample to the last, more opaque the later they are.
    speed : float
        Playback rate: 1 is real time, 0.25 four times slower.
    arm : ArmModel, optional
        The run's arm (it must be), to save building it again.
    data : pinocchio.Data, optional
        Scratch Data of that arm, to save building a large one.

    Notes
    -----
    Scene tree under ``vis``: ``arm/visuals/<geometry>`` (animated; the
    animation loops), ``paths/link{i}_end`` (traced), ``paths/link{N}_end_desired``,
    ``markers/start`` (circle) and ``markers/end`` (star) at the start and the
    end of the tip's desired path (of the traced one if the run has none),
    ``ghosts/{j}``.  The camera looks down on the x-y plane (x right, y up)
    and frames the whole motion; orbit controls are meshcat's.
    """
    _meshcat()  # fails early, with the install hint, if meshcat is missing
    from pinocchio.visualize import MeshcatVisualizer

    arm = _checked_arm(run, strobe=strobe, speed=speed, arm=arm)
    try:
        visual_model = pin.buildGeomFromUrdfString(arm.model, run.urdf, pin.GeometryType.VISUAL)
    except (RuntimeError, ValueError) as e:
        raise ConfigError(f"cannot read the run's visual geometry: {e}") from e
    _thicken_strips(visual_model)
    t = np.asarray(run.t, dtype=float)
    q = np.asarray(run.joint_states("the replay")[0], dtype=float)
    ends = np.asarray(run.ends, dtype=float)
    desired = None if run.ends_desired is None else np.asarray(run.ends_desired, dtype=float)

    vis.delete()
    data = arm.create_data() if data is None else data  # the one pin.Data of the scene: it is large
    viz = MeshcatVisualizer(arm.model, visual_model=visual_model, data=data)
    viz.initViewer(viewer=vis)
    viz.loadViewerModel(rootNodeName="arm")
    viz.display(q[0])
    viz.setBackgroundColor(BACKGROUND)
    vis["/Axes"].set_property("visible", False)
    animation, shapes = _animate(vis, viz, arm, visual_model, t, q, speed=speed)

    seen = [np.zeros((1, 2)), ends.reshape(-1, 2), *shapes] + ([] if desired is None else [desired.reshape(-1, 2)])
    radius = _frame_camera(vis, np.vstack(seen))

    for j, k in enumerate(np.linspace(0, len(t) - 1, strobe).round().astype(int)):
        ghost = _ribbon(arm.nodes(q[k], viz.data)[:, :2], width=GHOST_WIDTH * radius, z=Z_GHOSTS + 1e-4 * j)
        _put(vis, f"ghosts/{j}", ghost, GHOST_COLOR, float(np.interp(j, [0, max(strobe - 1, 1)], GHOST_OPACITY)))

    n = ends.shape[1]
    for i in range(n):
        path = _ribbon(ends[:, i], width=PATH_WIDTH * radius, z=Z_PATHS)
        _put(vis, f"paths/link{i + 1}_end", path, TIP_COLOR if i == n - 1 else ELBOW_COLOR)
    if desired is not None:
        path = _ribbon(desired[:, -1], width=0.5 * PATH_WIDTH * radius, z=Z_DESIRED)
        _put(vis, f"paths/link{n}_end_desired", path, DESIRED_COLOR)
    tip = ends[:, -1] if desired is None else desired[:, -1]
    _put(vis, "markers/start", _circle(tip[0], radius=MARKER_RADIUS * radius, z=Z_MARKERS), MARKER_COLOR)
    _put(vis, "markers/end", _star(tip[-1], radius=1.3 * MARKER_RADIUS * radius, z=Z_MARKERS), MARKER_COLOR)
    vis.set_animation(animation, play=True, repetitions=np.inf)


def start_server(pool: Executor) -> Future:
    """Start a meshcat server process of our own on ``pool``: a future of (process, ZMQ URL).

    The server takes about a second to come up, in its own process: a thread of
    ``pool`` waits for it while this one goes on.  Hand the result to
    ``meshcat_server`` or ``write_html`` (which stop it).  meshcat is imported here,
    in the caller's thread (an import inside the thread would race the caller's own).
    """
    _meshcat()
    from meshcat.servers.zmqserver import start_zmq_server_as_subprocess

    def start() -> tuple[subprocess.Popen, str]:
        process, zmq_url, _ = start_zmq_server_as_subprocess()
        return process, zmq_url

    return pool.submit(start)


@contextlib.contextmanager
def meshcat_server(server: tuple[subprocess.Popen, str] | None = None) -> Iterator:
    """A meshcat server of our own, in a subprocess, stopped on exit.

    Parameters
    ----------
    server : (process, ZMQ URL), optional
        One from ``start_server`` to connect to; a new one is started if omitted.

    Yields
    ------
    meshcat.Visualizer
        Connected to the server; ``vis.url()`` is the page to open.
    """
    meshcat = _meshcat()
    with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints its URL; the caller decides whether to
        if server is None:
            vis = meshcat.Visualizer()
        else:
            try:
                vis = meshcat.Visualizer(zmq_url=server[1])
            except BaseException:
                server[0].kill()
                server[0].wait()
                raise
            vis.window.server_proc = server[0]
    try:
        yield vis
    finally:
        vis.window.zmq_socket.close(linger=0)
        vis.window.server_proc.kill()
        vis.window.server_proc.wait()


def write_html(
    run: RunResult,
    path: str | Path,
    *,
    strobe: int = 0,
    speed: float = 1.0,
    arm: ArmModel | None = None,
    data=None,
    server: tuple[subprocess.Popen, str] | None = None,
) -> None:
    """Write the replay of ``run`` as one self-contained HTML page that opens offline.

    The page is meshcat's static HTML (the viewer's JavaScript inlined) of the
    scene of :func:`build_scene`.  Written atomically: on error no file is left.

    Parameters
    ----------
    run : RunResult
    path : str or Path
        The page to write, e.g. ``replay.html``.
    strobe, speed, arm, data
        As for :func:`build_scene`.
    server : (process, ZMQ URL), optional
        A server from ``start_server`` (stopped when done, also on error); a new one otherwise.
    """
    path = Path(path)
    try:
        arm = _checked_arm(run, strobe=strobe, speed=speed, arm=arm)  # before starting a server
    except BaseException:
        if server is not None:
            server[0].kill()
            server[0].wait()
        raise
    with meshcat_server(server) as vis:
        build_scene(run, vis, strobe=strobe, speed=speed, arm=arm, data=data)
        html = vis.static_html()
    path.parent.mkdir(parents=True, exist_ok=True)
    umask = os.umask(0)
    os.umask(umask)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".html")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            os.fchmod(f.fileno(), 0o666 & ~umask)  # a page to share: the usual mode, not mkstemp's 0600
            f.write(html)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
