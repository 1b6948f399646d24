"""The exported replay in a real headless browser: Debian's chromium, driven by playwright.

The page is opened from file:// with the network off, the animation is paused
and set to two times from JavaScript (through the page's ``viewer``), and the
screenshots have to show the arm's strip, at two different places.

Needs ``apt-get install -y chromium`` and ``pip install '.[test]'``; skipped
without them, except in CI (``CI=true``), where their absence is a failure.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from test_replay import bending_run, scene_commands

from flexarm_pin.report import replay

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",  # software WebGL
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-dev-shm-usage",
    "--disable-extensions",
    "--no-first-run",
    "--mute-audio",
]
VIEWPORT = {"width": 800, "height": 600}
TIMEOUT_MS = 60_000
STRIP_RGB = np.array([51, 115, 204])  # the "strip" material of urdf_templates/robot.xml, lit from above
TOLERANCE = 16  # per channel


def _sync_playwright():
    reason = None
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        reason = "playwright is not installed: pip install '.[test]'"
    if reason is None and not CHROMIUM.exists():
        reason = f"Debian's chromium is not installed at {CHROMIUM}: apt-get install -y chromium"
    if reason is not None:
        if os.environ.get("CI") == "true":
            pytest.fail(reason)
        pytest.skip(reason)
    return sync_playwright


def _screenshot(page, time: float) -> np.ndarray:
    """(H, W, 3) RGB of the page with the animation paused at ``time``, s."""
    page.evaluate("t => { viewer.animator.pause(); viewer.animator.seek(t); }", time)
    page.evaluate("() => new Promise(done => requestAnimationFrame(() => requestAnimationFrame(done)))")
    return np.asarray(Image.open(io.BytesIO(page.screenshot())).convert("RGB")).astype(int)


def _strip(image: np.ndarray) -> np.ndarray:
    """Pixels of the strip's colour, (H, W) bool."""
    return np.all(np.abs(image - STRIP_RGB) <= TOLERANCE, axis=-1)


def test_replay_page_draws_the_arm_and_moves_it(tmp_path):
    sync_playwright = _sync_playwright()
    run = bending_run()
    page_path = tmp_path / "replay.html"
    replay.write_html(run, page_path, strobe=3)
    n_objects = sum(c["type"] == "set_object" for c in scene_commands(page_path.read_text()))
    errors = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS, timeout=TIMEOUT_MS)
        try:
            page = browser.new_context(offline=True, viewport=VIEWPORT).new_page()
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(page_path.as_uri())
            page.wait_for_selector("canvas", timeout=TIMEOUT_MS)
            # Loaded: the animation is set and every object of the scene is a mesh in the page.
            page.wait_for_function(
                """n => { let meshes = 0; viewer.scene.traverse(o => { if (o.isMesh) meshes++; });
                          return viewer.animator.duration > 0 && meshes >= n; }""",
                arg=n_objects,
                timeout=TIMEOUT_MS,
            )
            start = _screenshot(page, 0.0)
            end = _screenshot(page, float(run.t[-1] - run.t[0]))
        finally:
            browser.close()
    assert errors == []
    area = start.shape[0] * start.shape[1]
    strip_start, strip_end = _strip(start), _strip(end)
    assert strip_start.sum() > 0.005 * area and strip_end.sum() > 0.005 * area, "the arm is not drawn"
    assert np.any(start != end, axis=-1).sum() > 0.005 * area, "the two times look the same"
    # The arm swings up and to the left (the motors turn by 1.2 and 0.8 rad): so does its strip.
    rows_start, cols_start = np.nonzero(strip_start)
    rows_end, cols_end = np.nonzero(strip_end)
    assert rows_end.mean() < rows_start.mean() - 50
    assert cols_end.mean() < cols_start.mean() - 50
