"""Rendering checkout trajectories in SAPIEN: the robot, the item and the video, on pixels."""

from __future__ import annotations

import argparse
import math
import os
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from coactive.errors import ConfigError, RenderingUnavailableError
from coactive.simulation.render import (
    DEFAULT_CAMERA,
    CameraSpec,
    frame_times,
    interpolate,
)
from coactive.simulation.tasks import Item, Person, Pose, SceneObject, Shape, Task
from coactive.simulation.trajectory import ARM_JOINTS, Trajectory
from tests.browser import have_chromium, launch

# Two hand-made left-arm configurations (found once by least squares on SAPIEN's FK): the
# gripper at (0.62, 0.45, 0.0), pointing down over the item's start, and at (0.70, 0.20, 0.25).
Q_LOW = np.array([0.0, -0.847, -0.644, 1.736, 0.548, 0.869, -0.85])
Q_HIGH = np.array([0.0, -0.612, -1.589, 1.439, 0.964, 1.538, 2.988])
ARM_LINKS = [
    f"left_{n}" for n in ("upper_shoulder", "lower_shoulder", "upper_elbow", "lower_elbow",
                          "upper_forearm", "lower_forearm", "wrist", "gripper")
]


def _task() -> Task:
    """A task built here, so these tests depend on the renderer, not on the catalogue."""
    top = -0.15
    return Task(
        task_id="t-render",
        activity="human",
        description="carry a red box past a laptop and a vase, a person across the counter",
        item=Item("red box", Shape("box", (0.08, 0.08, 0.10)), ("fragile",), (0.9, 0.1, 0.1)),
        start=Pose((0.62, 0.45, top + 0.07)),
        goal=Pose((0.62, -0.10, top + 0.07)),
        objects=(
            SceneObject("laptop", Shape("box", (0.24, 0.32, 0.03)), Pose((0.75, 0.15, top + 0.015)),
                        ("electronic",), (0.15, 0.15, 0.18)),
            SceneObject("vase", Shape("cylinder", (0.05, 0.25)), Pose((0.55, 0.15, top + 0.125)),
                        ("fragile", "liquid"), (0.3, 0.5, 0.85)),
        ),
        person=Person((1.35, 0.15, -0.93)),
    )


@pytest.fixture(scope="module")
def task() -> Task:
    return _task()


@pytest.fixture(scope="module")
def renderer(task):
    from coactive.simulation.render import CheckoutRenderer

    return CheckoutRenderer(task)


def _trajectory(renderer, task, *, n=6, duration=1.0, task_id=None) -> Trajectory:
    """Straight joint-space interpolation from Q_LOW to Q_HIGH; the item at the gripper."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    q = (1 - s) * Q_LOW + s * Q_HIGH
    poses = []
    for qi in q:
        renderer.set_arm("left", qi)
        poses.append(renderer.link_pose("left_gripper"))
    return Trajectory(
        trajectory_id=f"{task.task_id}/000", task_id=task_id or task.task_id, arm="left",
        waypoints=q, times=np.linspace(0.0, duration, n), item_poses=np.array(poses),
        planner="RRTConnect", seed=1,
    )


def _changed(a: np.ndarray, b: np.ndarray, thresh: int = 20) -> np.ndarray:
    return np.abs(a.astype(np.int16) - b.astype(np.int16)).max(axis=2) > thresh


def _bbox(points_px: np.ndarray, w: int, h: int, pad: int = 6):
    u0, v0 = np.floor(points_px.min(axis=0)).astype(int) - pad
    u1, v1 = np.ceil(points_px.max(axis=0)).astype(int) + pad
    return max(u0, 0), min(u1, w), max(v0, 0), min(v1, h)


# -- no rendering needed -------------------------------------------------------------------
def test_frame_times_cover_the_motion_and_end_on_it():
    t = frame_times(1.95, 10)
    assert len(t) == math.ceil(19.5) + 1 == 21
    assert t[0] == 0.0 and t[-1] == pytest.approx(1.95)
    np.testing.assert_allclose(np.diff(t[:-1]), 0.1)
    assert len(frame_times(2.0, 10)) == 21  # exact multiple: no duplicate last frame
    with pytest.raises(ConfigError):
        frame_times(1.0, 0)


def test_interpolate_hits_waypoints_and_keeps_unit_quaternions():
    q = np.array([np.zeros(7), np.ones(7)])
    half = math.sqrt(0.5)
    poses = np.array([[0, 0, 0, 1, 0, 0, 0], [1, 2, 3, half, 0, 0, half]], dtype=float)
    traj = Trajectory("x/0", "x", "left", q, np.array([0.0, 2.0]), poses, "RRT", 0)
    qs, ps = interpolate(traj, np.array([0.0, 1.0, 2.0]))
    np.testing.assert_allclose(qs[1], 0.5)
    np.testing.assert_allclose(ps[1, :3], [0.5, 1.0, 1.5])
    np.testing.assert_allclose(np.linalg.norm(ps[:, 3:], axis=1), 1.0)
    # Halfway through a 90 degree turn about z is a 45 degree turn.
    np.testing.assert_allclose(ps[1, 3:], [math.cos(math.pi / 8), 0, 0, math.sin(math.pi / 8)],
                               atol=1e-9)
    np.testing.assert_allclose(ps[2], poses[1], atol=1e-12)


def test_camera_spec_validates_and_looks_at_its_target():
    with pytest.raises(ConfigError):
        CameraSpec((0, 0, 1), (0, 0, 1))
    with pytest.raises(ConfigError):
        CameraSpec((0, 0, 1), (0, 0, 0))  # looking straight down along "up"
    with pytest.raises(ConfigError):
        CameraSpec((1, 0, 0), (0, 0, 0), fovy=4.0)
    m = DEFAULT_CAMERA.matrix()
    fwd = np.subtract(DEFAULT_CAMERA.look_at, DEFAULT_CAMERA.position)
    np.testing.assert_allclose(m[:3, 0], fwd / np.linalg.norm(fwd))
    np.testing.assert_allclose(m[:3, :3].T @ m[:3, :3], np.eye(3), atol=1e-12)
    assert np.linalg.det(m[:3, :3]) == pytest.approx(1.0)


@pytest.mark.sim
def test_visual_urdf_leaves_collision_geometry_untouched():
    from coactive.simulation.assets import baxter_urdf
    from coactive.simulation.meshes import visual_urdf

    def collisions(path):
        root = ET.parse(path).getroot()
        return [
            (link.get("name"), ET.tostring(c))
            for link in root.findall("link") for c in link.findall("collision")
        ]

    dec = visual_urdf(True)
    assert visual_urdf(True) == dec  # cached
    assert collisions(dec) == collisions(baxter_urdf())
    visuals = ET.parse(dec).getroot().findall("link/visual/geometry/mesh")
    assert visuals and all(v.get("filename").endswith(".glb") for v in visuals)
    assert all(str(dec.parent) in v.get("filename") for v in visuals)


def test_make_scene_without_vulkan_raises_with_the_install_hint(monkeypatch):
    import sapien

    from coactive.simulation import render

    def no_device(*args, **kwargs):
        raise RuntimeError("failed to find a rendering device")

    monkeypatch.setattr(sapien, "Scene", no_device)
    with pytest.raises(RenderingUnavailableError, match="mesa-vulkan-drivers"):
        render.make_scene()


# -- rendering -----------------------------------------------------------------------------
@pytest.mark.render
def test_baxter_loads_with_its_19_active_joints(renderer):
    names = renderer.joint_names
    assert len(names) == 19
    for side in ("left", "right"):
        assert set(ARM_JOINTS[side]) <= set(names)
    assert "head_pan" in names
    assert sum("finger" in n for n in names) == 4


@pytest.mark.render
def test_a_rendered_frame_shows_the_robot(renderer):
    renderer.set_arm("left", Q_LOW)
    with_robot = renderer.render()
    mask = renderer.robot_mask()
    renderer.set_robot_visible(False)
    try:
        without = renderer.render()
        assert not renderer.robot_mask().any()
    finally:
        renderer.set_robot_visible(True)
    assert with_robot.shape == (240, 320, 3) and with_robot.dtype == np.uint8
    changed = _changed(with_robot, without)
    # Where the left arm's links project, removing the robot must change the picture.
    pts = []
    for name in ARM_LINKS:
        renderer.set_arm("left", Q_LOW)
        pts.append(renderer.link_pose(name)[:3])
    u0, u1, v0, v1 = _bbox(renderer.project(np.array(pts)), 320, 240)
    region = changed[v0:v1, u0:u1]
    assert region.size > 400
    assert region.mean() > 0.2, f"only {region.mean():.1%} of the arm's region changed"
    assert changed.sum() > 2000
    # The segmentation agrees with the pixels: robot pixels are (nearly all) changed ones.
    assert mask.sum() > 2000
    assert (changed & mask).sum() > 0.8 * mask.sum()


@pytest.mark.render
def test_frames_change_when_the_arm_moves(renderer):
    renderer.set_arm("left", Q_LOW)
    a = renderer.render()
    mask_a = renderer.robot_mask()
    renderer.set_arm("left", Q_HIGH)
    b = renderer.render()
    mask_b = renderer.robot_mask()
    renderer.set_arm("left", Q_LOW)
    a2 = renderer.render()
    assert _changed(a, b).sum() > 1000
    assert (mask_a ^ mask_b).sum() > 500
    assert _changed(a, a2).sum() == 0  # same state, same picture


@pytest.mark.render
def test_the_item_is_visible_where_its_pose_projects(renderer, task):
    renderer.set_arm("left", Q_HIGH)  # arm up and away from the counter
    spot = np.array([0.62, -0.10, -0.08, 1.0, 0.0, 0.0, 0.0])
    renderer.set_item_pose(spot)
    img = renderer.render()
    item = renderer.item_mask()
    u, v = np.round(renderer.project(spot[:3])[0]).astype(int)
    assert item[v - 2:v + 3, u - 2:u + 3].all(), "item not drawn where its pose projects"
    rgb = img[item].astype(float).mean(axis=0)
    assert rgb[0] > 1.5 * rgb[1] and rgb[0] > 1.5 * rgb[2], f"item should look red, got {rgb}"
    # Moved elsewhere, the item leaves that spot.
    renderer.set_item_pose(np.array([0.62, 0.45, 0.3, 1.0, 0.0, 0.0, 0.0]))
    renderer.render()
    moved = renderer.item_mask()
    assert not moved[v - 2:v + 3, u - 2:u + 3].any()
    u2, v2 = np.round(renderer.project([0.62, 0.45, 0.3])[0]).astype(int)
    assert moved[v2, u2]


@pytest.mark.render
def test_render_frames_resolution_count_and_endpoints(task):
    from coactive.simulation.render import CheckoutRenderer

    r = CheckoutRenderer(task, width=160, height=120)
    traj = _trajectory(r, task, n=5, duration=0.95)
    frames = r.render_frames(traj, fps=10)
    assert frames.shape == (11, 120, 160, 3) and frames.dtype == np.uint8
    # The last frame is the trajectory's end state, rendered directly.
    r.set_arm("left", traj.waypoints[-1])
    r.set_item_pose(traj.item_poses[-1])
    assert _changed(frames[-1], r.render(), thresh=2).sum() == 0
    assert _changed(frames[0], frames[-1]).sum() > 100
    with pytest.raises(ConfigError, match="task"):
        r.render_frames(_trajectory(r, task, task_id="other-task"))


@pytest.mark.render
@pytest.mark.parametrize("codec,suffix", [("vp9", ".webm"), ("h264", ".mp4")])
def test_video_file_opens_with_the_right_frames(renderer, task, tmp_path, codec, suffix):
    import av

    traj = _trajectory(renderer, task, n=4, duration=0.6)
    path = tmp_path / f"clip{suffix}"
    info = renderer.render_video(traj, path, fps=10, codec=codec)
    assert info.path == path and info.frame_count == len(frame_times(0.6, 10)) == 7
    assert (info.width, info.height, info.fps, info.codec) == (320, 240, 10, codec)
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no temp file left behind
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        decoded = [f.to_ndarray(format="rgb24") for f in container.decode(stream)]
    assert len(decoded) == 7
    assert decoded[0].shape == (240, 320, 3)
    # The decoded picture is the rendered one, up to lossy compression.
    first = renderer.render_frames(traj, fps=10)[0]
    assert np.abs(decoded[0].astype(float) - first).mean() < 8.0


@pytest.mark.render
def test_bad_video_requests_are_refused(renderer, task, tmp_path):
    traj = _trajectory(renderer, task, n=2)
    with pytest.raises(ConfigError, match="codec"):
        renderer.render_video(traj, tmp_path / "a.webm", codec="mpeg1")
    with pytest.raises(ConfigError, match="suffix|.webm"):
        renderer.render_video(traj, tmp_path / "a.mp4", codec="vp9")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.render
def test_decimated_meshes_keep_the_silhouette(renderer, task):
    from coactive.simulation.render import CheckoutRenderer

    full = CheckoutRenderer(task, decimate=False)
    for q in (Q_LOW, Q_HIGH):
        masks = []
        for r in (renderer, full):
            r.set_arm("left", q)
            r.render()
            masks.append(r.robot_mask())
        iou = (masks[0] & masks[1]).sum() / (masks[0] | masks[1]).sum()
        assert iou > 0.9, f"robot silhouette IoU decimated vs full = {iou:.3f}"


@pytest.mark.render
def test_render_cli_writes_the_videos(monkeypatch, tmp_path, capsys, renderer, task):
    from coactive.simulation import render_cli
    from coactive.simulation.render_cli import register

    traj = _trajectory(renderer, task, n=3, duration=0.4)
    calls = []

    def fake_sample(t, n, seed):
        calls.append((t.task_id, n, seed))
        return [traj] * n

    monkeypatch.setattr(render_cli, "get_task", lambda task_id: task)
    monkeypatch.setattr(render_cli, "sample_candidates", fake_sample)
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    args = parser.parse_args(["render", "--task", task.task_id, "--seed", "4", "-n", "1",
                              "--out", str(tmp_path), "--width", "160", "--height", "120",
                              "--fps", "10", "--codec", "h264"])
    assert args.func(args) == 0
    assert calls == [(task.task_id, 1, 4)]
    out = tmp_path / "t-render_000.mp4"
    assert out.is_file() and out.stat().st_size > 0
    assert str(out) in capsys.readouterr().out




@pytest.mark.render
@pytest.mark.browser
@pytest.mark.skipif(not have_chromium(), reason="Debian chromium is not installed")
def test_chromium_plays_both_video_formats(renderer, task, tmp_path):
    import functools
    import http.server
    import threading

    from playwright.sync_api import sync_playwright

    traj = _trajectory(renderer, task, n=4, duration=0.6)
    infos = [renderer.render_video(traj, tmp_path / f"clip{suffix}", fps=10, codec=codec)
             for codec, suffix in (("vp9", ".webm"), ("h264", ".mp4"))]
    (tmp_path / "index.html").write_text(
        "<!doctype html><body>"
        + "".join(f'<video id="v{i}" src="{info.path.name}" muted preload="auto"></video>'
                  for i, info in enumerate(infos))
        + "</body>"
    )
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(tmp_path))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        with sync_playwright() as p:
            browser = launch(p)
            try:
                page = browser.new_page()
                page.goto(f"http://127.0.0.1:{server.server_address[1]}/index.html")
                for i, info in enumerate(infos):
                    page.wait_for_function(f"document.getElementById('v{i}').readyState === 4",
                                           timeout=20_000)
                    size = page.evaluate(f"[v{i}.videoWidth, v{i}.videoHeight, v{i}.duration]")
                    assert size[:2] == [info.width, info.height]
                    assert size[2] == pytest.approx(info.frame_count / info.fps, abs=0.15)
                    page.evaluate(f"v{i}.play()")
                    page.wait_for_function(f"v{i}.ended", timeout=20_000)
                    assert page.evaluate(f"v{i}.error") is None
            finally:
                browser.close()
    finally:
        server.shutdown()
        server.server_close()


@pytest.mark.sim
def test_two_processes_building_the_mesh_cache_at_once_agree(tmp_path):
    import subprocess
    import sys

    code = ("from coactive.simulation.meshes import visual_urdf; p = visual_urdf(True); "
            "import xml.etree.ElementTree as ET, os; "
            "m = ET.parse(p).getroot().findall('link/visual/geometry/mesh'); "
            "assert m and all(os.path.getsize(e.get('filename')) > 0 for e in m); print(p)")
    env = {**os.environ, "COACTIVE_CACHE": str(tmp_path)}
    procs = [subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=120) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], [o[1][-500:] for o in outs]
    paths = {o[0].strip().splitlines()[-1] for o in outs}
    assert len(paths) == 1
    # Only finished directories remain: the loser's temporary build was removed.
    leftovers = [p.name for p in tmp_path.iterdir() if p.name.startswith(".baxter-visual")]
    assert leftovers == []
