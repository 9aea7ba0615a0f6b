"""The 3D view of the "Correct it" step (static/scene3d.js) in Debian's Chromium, WebGL on
SwiftShader: a real planned trajectory is shown, scrubbed with the mouse, and the item is moved
and turned by dragging the gizmo, as a labeller would; the reported pose is read back and
checked against the trajectory and the drags.

Screenshots go to ``$COACTIVE_SCREENSHOT_DIR`` (default: the test's tmp dir)."""

from __future__ import annotations

import base64
import io
import math
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from coactive.labeling.service.auth import add_labeller
from tests.browser import have_chromium, launch
from tests.labeling.service._util import ServerProcess, build_scene_dataset

pytestmark = [
    pytest.mark.browser,
    pytest.mark.sim,
    pytest.mark.skipif(not have_chromium(), reason="Debian chromium is not installed"),
]

TRAJ = "h01-knife/000"


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    root, ids = build_scene_dataset(tmp_path_factory.mktemp("scene") / "ds", ("h01-knife",))
    assert TRAJ in ids["h01-knife"]
    token = add_labeller(root, "alice")
    # Baxter's decimated meshes are built once per machine (coactive's cache) on first use:
    # here, not inside the page's load time
    from coactive.simulation.meshes import visual_urdf

    visual_urdf(decimate=True)
    srv = ServerProcess(root).start()
    yield srv, token
    srv.stop()
    shutil.rmtree(root, ignore_errors=True)


@pytest.fixture
def shots(tmp_path) -> Path:
    out = Path(os.environ.get("COACTIVE_SCREENSHOT_DIR", tmp_path))
    out.mkdir(parents=True, exist_ok=True)
    return out


def at_time(scene: dict, t: float) -> tuple[np.ndarray, np.ndarray]:
    """The item's position and orientation at t, interpolated as the page does (linear, slerp)."""
    times = np.asarray(scene["times"])
    pos = np.asarray(scene["item_positions"])
    i = int(np.clip(np.searchsorted(times, t) - 1, 0, len(times) - 2))
    a = (t - times[i]) / (times[i + 1] - times[i])
    q0, q1 = (np.asarray(scene["item_orientations"][k]) for k in (i, i + 1))
    if q0 @ q1 < 0:
        q1 = -q1
    theta = math.acos(min(1.0, abs(float(q0 @ q1))))
    if theta < 1e-9:
        q = q0
    else:
        q = (math.sin((1 - a) * theta) * q0 + math.sin(a * theta) * q1) / math.sin(theta)
    return pos[i] + a * (pos[i + 1] - pos[i]), q / np.linalg.norm(q)


def tilt_deg(wxyz) -> float:
    w, x, y, z = wxyz
    # the item's local z axis in the world: third column of its rotation matrix
    zz = 1 - 2 * (x * x + y * y)
    return math.degrees(math.acos(max(-1.0, min(1.0, zz))))


def drag(page, start: dict, pixels: float, steps: int = 12) -> None:
    page.mouse.move(start["x"], start["y"])
    page.mouse.down()
    for k in range(1, steps + 1):
        f = pixels * k / steps
        page.mouse.move(start["x"] + f * start["dx"], start["y"] + f * start["dy"])
    page.mouse.up()


def corr(page) -> dict:
    return page.evaluate("window.scene3dView.getCorrection()")


def test_scrub_drag_turn_and_upright_in_chromium(served, shots):
    import httpx
    from PIL import Image
    from playwright.sync_api import sync_playwright

    srv, token = served
    scene = httpx.get(srv.url + "/api/scene", params={"trajectory_id": TRAJ},
                      headers={"Authorization": f"Bearer {token}"}).json()
    duration = scene["times"][-1]
    with sync_playwright() as p:
        browser = launch(p)
        page = browser.new_page(viewport={"width": 1280, "height": 900})
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(srv.url + "/static/scene3d.html")
        page.evaluate(f"localStorage.setItem('coactive.token', {token!r})")
        page.goto(srv.url + f"/static/scene3d.html?trajectory_id={TRAJ}")
        page.wait_for_function("window.scene3dView || window.scene3dError", timeout=60000)
        assert page.evaluate("window.scene3dError || null") is None, errors

        # a WebGL canvas that drew the scene: Baxter's dark red arm among other colours
        gl = page.evaluate("""(() => { const c = document.querySelector('.s3d-stage canvas');
            const g = c.getContext('webgl2');
            const i = g.getExtension('WEBGL_debug_renderer_info');
            return {w: c.width, h: c.height, webgl2: !!g,
                    renderer: i ? g.getParameter(i.UNMASKED_RENDERER_WEBGL) : ''};
        })()""")
        assert gl["webgl2"] and gl["w"] >= 600 and gl["h"] >= 350, gl
        print("WebGL renderer:", gl["renderer"])  # SwiftShader here, a GPU elsewhere
        png = page.evaluate("document.querySelector('.s3d-stage canvas').toDataURL('image/png')")
        img = np.asarray(Image.open(io.BytesIO(base64.b64decode(png.split(",")[1]))).convert("RGB"),
                         dtype=int)
        red = (img[..., 0] > img[..., 1] + 50) & (img[..., 0] > img[..., 2] + 50)
        assert red.mean() > 0.02, f"no robot in the picture ({red.mean():.3%} red pixels)"
        assert len(np.unique(img.reshape(-1, 3), axis=0)) > 500  # shaded, not a flat fill
        page.screenshot(path=str(shots / "scene3d-start.png"))

        # scrub with the mouse: a click at 40% of the slider shows the moment 0.4 * duration,
        # and the item is where the trajectory has it then (no frame conversion on the way)
        box = page.locator(".s3d-bar input[type=range]").bounding_box()
        page.mouse.click(box["x"] + 0.4 * box["width"], box["y"] + box["height"] / 2)
        c = corr(page)
        assert c["time"] == pytest.approx(0.4 * duration, abs=0.03 * duration)
        pos, quat = at_time(scene, c["time"])
        np.testing.assert_allclose(c["item_position"], pos, atol=2e-4)
        assert abs(float(np.dot(c["item_orientation"], quat))) == pytest.approx(1, abs=1e-5)
        assert c["trajectory_id"] == TRAJ and not page.evaluate("window.scene3dView.edited")
        # the arm posed in the browser (urdf-loader's kinematics of the served URDF) holds the
        # item where coactive's own kinematics put it: its top at the gripper frame
        gap = page.evaluate("""(() => { const v = window.scene3dView;
            const gripper = v._robot.links[v.data.robot.arm + '_gripper'];
            const g = gripper.getWorldPosition(v._item.position.clone());
            const h = v.data.item.shape.size[2] / 2;  // the knife is a box: half its height
            const top = v._item.localToWorld(new v._item.position.constructor(0, 0, h));
            return g.distanceTo(top); })()""")
        assert gap < 0.01, f"the item's top is {gap:.3f} m from the gripper frame"
        t_edit = c["time"]
        start = np.asarray(c["item_position"])

        # drag the gizmo's blue (z) arrow upwards: only the height changes
        drag(page, page.evaluate("window.scene3dView.handleScreenPoint('Z')"), 60)
        c = corr(page)
        moved = np.asarray(c["item_position"]) - start
        assert moved[2] > 0.02, moved
        assert abs(moved[0]) < 1e-4 and abs(moved[1]) < 1e-4, moved
        assert page.evaluate("window.scene3dView.edited")
        assert c["time"] == t_edit

        # then the red (x) arrow: only x changes
        before = np.asarray(c["item_position"])
        drag(page, page.evaluate("window.scene3dView.handleScreenPoint('X')"), 50)
        c = corr(page)
        moved = np.asarray(c["item_position"]) - before
        assert abs(moved[0]) > 0.02 and abs(moved[1]) < 1e-4 and abs(moved[2]) < 1e-4, moved
        edited_at = np.asarray(c["item_position"])
        assert c["upright"] is True

        # turn it on the x ring (key R for the rotate gizmo): it tilts, it does not move
        page.locator(".s3d").focus()
        page.keyboard.press("r")
        drag(page, page.evaluate("window.scene3dView.handleScreenPoint('X')"), 40)
        c = corr(page)
        assert tilt_deg(c["item_orientation"]) > 10, c
        assert c["upright"] is False
        np.testing.assert_allclose(c["item_position"], edited_at, atol=1e-5)
        page.screenshot(path=str(shots / "scene3d-edited.png"))
        shown = page.text_content(".s3d-readout")
        assert "tilted" in shown and "moved" in shown, shown

        # "make upright": no tilt left, same place; the reported quaternion is a unit one
        page.click("button[data-action=make-upright]")
        c = corr(page)
        assert c["upright"] is True and tilt_deg(c["item_orientation"]) < 0.1
        assert np.linalg.norm(c["item_orientation"]) == pytest.approx(1, abs=1e-5)
        np.testing.assert_allclose(c["item_position"], edited_at, atol=1e-5)
        # what the page shows as the correction to send is this pose
        sent = page.evaluate("JSON.parse(document.getElementById('correction').textContent)")
        assert sent == c
        assert set(c) == {"trajectory_id", "time", "item_position", "item_orientation",
                          "upright"}
        page.screenshot(path=str(shots / "scene3d-upright.png"))

        # the other views, for a person judging heights (side) and places (top)
        for view in ("side", "top"):
            page.click(f"button[data-view={view}]")
            page.wait_for_timeout(300)
            page.locator(".s3d-stage").screenshot(path=str(shots / f"scene3d-{view}.png"))

        # put back: the item is on the robot's path again
        page.keyboard.press("Escape")
        c = corr(page)
        assert not page.evaluate("window.scene3dView.edited")
        np.testing.assert_allclose(c["item_position"], at_time(scene, c["time"])[0], atol=2e-4)
        assert not errors, errors
        browser.close()
