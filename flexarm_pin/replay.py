"""Deprecated: flexarm_pin.replay moved to flexarm_pin.report.replay; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.replay moved to flexarm_pin.report.replay; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.report.replay import (  # noqa: E402
    BACKGROUND,
    CAMERA_FOV,
    DESIRED_COLOR,
    ELBOW_COLOR,
    FRAME_RATE,
    GHOST_COLOR,
    GHOST_OPACITY,
    GHOST_WIDTH,
    MARGIN,
    MARKER_COLOR,
    MARKER_RADIUS,
    MAX_PATH_POINTS,
    PATH_WIDTH,
    STRIP_DISPLAY_THICKNESS,
    TIP_COLOR,
    Z_DESIRED,
    Z_GHOSTS,
    Z_GRID,
    Z_MARKERS,
    Z_PATHS,
    build_scene,
    meshcat_server,
    start_server,
    write_html,
)

__all__ = [
    "BACKGROUND",
    "CAMERA_FOV",
    "DESIRED_COLOR",
    "ELBOW_COLOR",
    "FRAME_RATE",
    "GHOST_COLOR",
    "GHOST_OPACITY",
    "GHOST_WIDTH",
    "MARGIN",
    "MARKER_COLOR",
    "MARKER_RADIUS",
    "MAX_PATH_POINTS",
    "PATH_WIDTH",
    "STRIP_DISPLAY_THICKNESS",
    "TIP_COLOR",
    "Z_DESIRED",
    "Z_GHOSTS",
    "Z_GRID",
    "Z_MARKERS",
    "Z_PATHS",
    "build_scene",
    "meshcat_server",
    "start_server",
    "write_html",
]
