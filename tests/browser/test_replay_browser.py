"""Replay pages in headless Chromium: offline, ready, drawn, animated; UR5 and Panda meshes."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

pytestmark = pytest.mark.browser

NEXT_FRAMES = "() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))"
SEEK = "t => { viewer.animator.play(); viewer.animator.pause(); viewer.animator.seek(t); }"
SHOW_REPLAY = """on => { viewer.scene_tree.find(['replay']).set_property('visible', on);
  viewer.set_dirty(); }"""
NODE_POSITION = """path => { const v = new MeshCat.THREE.Vector3();
  viewer.scene_tree.find(path).object.getWorldPosition(v); return v.toArray(); }"""


def load_replay(open_page, path):
    page, log = open_page(path)
    page.wait_for_function("window.replayReady === true", timeout=30_000)
    page.evaluate(NEXT_FRAMES)
    return page, log


def canvas(page) -> np.ndarray:
    """RGB pixels of meshcat's WebGL canvas, shape (h, w, 3), floats in [0, 255]."""
    png = page.locator("#meshcat-pane canvas").first.screenshot()
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.float64)


def seek(page, t: float) -> np.ndarray:
    page.evaluate(SEEK, t)
    page.evaluate(NEXT_FRAMES)
    return canvas(page)


def arm_pixel_fraction(page, before: np.ndarray) -> float:
    """Share of canvas pixels that change when the whole replay is hidden."""
    page.evaluate(SHOW_REPLAY, False)
    page.evaluate(NEXT_FRAMES)
    after = canvas(page)
    page.evaluate(SHOW_REPLAY, True)
    return float((np.abs(before - after).max(axis=2) > 24).mean())


def test_2r_replay_offline_ready_and_drawn(open_page, replays):
    page, log = load_replay(open_page, replays["2r"])
    assert page.evaluate("typeof viewer.animator.seek") == "function"
    assert page.evaluate("viewer.animator.actions.length") > 0, "animation not applied"
    img = seek(page, 0.75)
    assert img.std() > 10, "canvas is blank"
    assert arm_pixel_fraction(page, img) > 0.005, "arm, ghost and paths not visible"
    log.assert_clean()


def test_2r_seek_shows_the_arm_moving(open_page, replays):
    page, log = load_replay(open_page, replays["2r"])
    early = seek(page, 0.1)
    tip_early = page.evaluate(NODE_POSITION, ["replay", "executed", "ee_0"])
    late = seek(page, 1.4)
    tip_late = page.evaluate(NODE_POSITION, ["replay", "executed", "ee_0"])
    changed = (np.abs(early - late).max(axis=2) > 24).mean()
    assert changed > 0.002, f"only {changed:.4%} of pixels differ between t = 0.1 s and 1.4 s"
    assert np.linalg.norm(np.subtract(tip_late, tip_early)) > 0.5  # [m], tip moved
    assert np.array_equal(seek(page, 0.1), early), "seeking back does not restore the frame"
    log.assert_clean()


@pytest.mark.parametrize("arm", ["ur5", "panda"])
def test_mesh_arm_replay_renders(open_page, replays, arm):
    page, log = load_replay(open_page, replays[arm])
    counts = page.evaluate("""() => { const out = [];
        viewer.scene_tree.find(['replay', 'executed']).object.traverse(o => {
          if (o.isMesh) out.push(o.geometry.attributes.position.count); });
        return out; }""")
    assert counts and min(counts) > 100, f"empty mesh geometry: {counts}"
    img = seek(page, 0.5)
    assert img.std() > 10, "canvas is blank"
    assert arm_pixel_fraction(page, img) > 0.01, f"{arm} not visible"
    log.assert_clean()
