"""What the 3D view reads from the server: a trajectory's scene (GET /api/scene), Baxter's model
for the browser (/robot/...: read-only, an allow-list, no way out of it), and the vendored
browser modules (complete, unmodified, licensed, nothing from a CDN)."""

from __future__ import annotations

import hashlib
import json
import posixpath
import re

import numpy as np
import pytest
from fastapi.testclient import TestClient

from coactive.datasets.dataset import Dataset
from coactive.errors import DatasetError
from coactive.labeling.service.app import STATIC_DIR, create_app
from coactive.labeling.service.auth import add_labeller
from coactive.labeling.service.scene import RobotModel
from coactive.simulation.catalogue import get_task
from coactive.simulation.robot import rest_pose
from tests.datasets.fakes import make_trajectory
from tests.labeling.service.conftest import bearer

VENDOR = STATIC_DIR / "vendor"
TASK = "h01-knife"  # objects, a person and a sharp item: every part of the scene


@pytest.fixture
def scene_dataset(tmp_path):
    """One task's trajectories (hand-made, no planner) with renders, and one task with renders
    but no trajectories table (as the other service tests' datasets are)."""
    ds = Dataset.create(tmp_path / "ds")
    rng = np.random.default_rng(3)
    trajs = [make_trajectory(rng, TASK, i, n=12) for i in range(2)]
    ds.write_trajectories(TASK, trajs)
    rows = [{"trajectory_id": t.trajectory_id, "task_id": TASK, "video_path": f"v/{i}.webm",
             "width": 64, "height": 48, "fps": 10.0, "frame_count": 20, "codec": "vp9"}
            for i, t in enumerate(trajs)]
    ds.write_renders(TASK, rows)
    ds.write_renders("m01-cereal", [{**rows[0], "trajectory_id": "m01-cereal/000",
                                     "task_id": "m01-cereal"}])
    token = add_labeller(ds.path, "alice")
    return ds.path, trajs, token


def test_the_scene_of_a_trajectory_is_its_world_and_its_motion(scene_dataset):
    root, trajs, token = scene_dataset
    traj = trajs[1]
    with TestClient(create_app(root)) as c:
        r = c.get("/api/scene", params={"trajectory_id": traj.trajectory_id},
                  headers=bearer(token))
    assert r.status_code == 200, r.text
    s = r.json()
    task = get_task(TASK)
    assert (s["trajectory_id"], s["task_id"]) == (traj.trajectory_id, TASK)
    assert "z up" in s["frame"] and "w, x, y, z" in s["frame"]
    # the motion, per time step, exactly as stored (joint order of robot.joints)
    np.testing.assert_allclose(s["times"], traj.times, atol=1e-6)
    np.testing.assert_allclose(s["joint_angles"], traj.waypoints, atol=1e-6)
    np.testing.assert_allclose(s["item_positions"], traj.item_poses[:, :3], atol=1e-6)
    np.testing.assert_allclose(s["item_orientations"], traj.item_poses[:, 3:], atol=1e-6)
    assert s["robot"]["joints"] == list(traj.joint_names)
    assert s["robot"]["fixed_joints"] == pytest.approx(rest_pose(traj.arm))
    assert s["robot"]["urdf"] == "/robot/baxter.urdf"
    # the world: the task's objects with their attributes, the person, the item's shape
    assert [o["name"] for o in s["objects"]] == [o.name for o in task.objects]
    assert s["objects"][0]["attributes"] == list(task.objects[0].attributes)
    np.testing.assert_allclose(s["objects"][0]["position"], task.objects[0].pose.position)
    assert s["item"] == {"name": task.item.name, "attributes": list(task.item.attributes),
                         "shape": {"kind": task.item.shape.kind,
                                   "size": list(task.item.shape.size)},
                         "color": pytest.approx(list(task.item.color))}
    assert s["counter"]["top_z"] == pytest.approx(task.counter.top_z)
    assert [p["name"] for p in s["person"]["parts"]] == ["legs", "torso", "head"]
    assert s["floor_z"] == pytest.approx(task.person.position[2])
    assert s["camera"]["fovy_deg"] == pytest.approx(42.0)


@pytest.mark.parametrize(
    ("params", "status", "says"),
    [({"trajectory_id": "h01-knife/999"}, 404, "no joint angles"),
     ({"trajectory_id": "m01-cereal/000"}, 404, "no joint angles"),  # rendered, no record
     ({"trajectory_id": "nope/000"}, 404, "unknown trajectory"),
     ({"trajectory_id": "../../etc/000"}, 404, "unknown trajectory"),
     ({}, 422, "trajectory_id")],
)
def test_a_scene_that_is_not_here_is_a_4xx_that_says_why(scene_dataset, params, status, says):
    root, _, token = scene_dataset
    with TestClient(create_app(root)) as c:
        r = c.get("/api/scene", params=params, headers=bearer(token))
        assert r.status_code == status, r.text
        assert says in r.text
        assert c.get("/api/scene", params={"trajectory_id": "h01-knife/0"}).status_code == 401


def test_robot_model_is_rewritten_for_the_browser(tmp_path):
    home = tmp_path / "cache" / "baxter"
    (home / "meshes").mkdir(parents=True)
    (home / "meshes" / "a.glb").write_bytes(b"glTF-a")
    urdf = home / "robot.urdf"
    urdf.write_text(f"""<robot name="r"><link name="l">
      <visual><geometry><mesh filename="{home}/meshes/a.glb"/></geometry></visual>
      <collision><geometry><mesh filename="/elsewhere/a_collision.DAE"/></geometry></collision>
      </link><link name="m"><visual><geometry><box size="1 1 1"/></geometry></visual></link>
      <joint name="j" type="revolute"><parent link="l"/><child link="m"/></joint></robot>""")
    m = RobotModel.build(urdf)
    assert m.meshes == {"a.glb": (home / "meshes" / "a.glb").resolve()}
    assert 'filename="meshes/a.glb"' in m.urdf
    assert "<collision" not in m.urdf and str(tmp_path) not in m.urdf and "elsewhere" not in m.urdf
    assert '<box size="1 1 1"' in m.urdf and '<joint name="j"' in m.urdf
    # a visual mesh outside the URDF's own directory (a symlink out, or a path) is refused
    outside = tmp_path / "secret.glb"
    outside.write_bytes(b"x")
    (home / "meshes" / "link.glb").symlink_to(outside)
    urdf.write_text(urdf.read_text().replace("a.glb", "link.glb"))
    with pytest.raises(DatasetError, match="not a file under"):
        RobotModel.build(urdf)


@pytest.mark.sim
def test_robot_routes_serve_the_allow_list_and_nothing_else(scene_dataset):
    root, _, _ = scene_dataset
    with TestClient(create_app(root)) as c:
        r = c.get("/robot/baxter.urdf")  # public: the browser's loaders send no token
        assert r.status_code == 200 and r.headers["content-type"].startswith("application/xml")
        names = re.findall(r'filename="meshes/([^"]+)"', r.text)
        assert len(set(names)) >= 10 and "<collision" not in r.text
        assert "/root" not in r.text and "site-packages" not in r.text  # no server paths
        for name in sorted(set(names)):
            m = c.get(f"/robot/meshes/{name}")
            assert m.status_code == 200 and m.content[:4] == b"glTF", name
            assert m.headers["content-type"] == "model/gltf-binary"
        cache = c.app.state.service.robot.get().meshes[names[0]].parent
        assert (cache.parent / "baxter_visual.urdf").is_file()  # a file that is there...
        for bad in ["../baxter_visual.urdf", "..%2Fbaxter_visual.urdf", "%2Fetc%2Fpasswd",
                    "..%5Cbaxter_visual.urdf", "baxter_visual.urdf", "nope.glb", ".", "%00"]:
            assert c.get(f"/robot/meshes/{bad}").status_code == 404, bad  # ...is not served
        assert c.post("/robot/baxter.urdf").status_code == 405  # read-only


# -- the vendored browser modules -------------------------------------------------------------

IMPORT_RE = re.compile(r"""(?:^|[\s;}])(?:import|export)\s[^'"]*?from\s*['"]([^'"]+)['"]"""
                       r"""|(?:^|[\s;])import\s*['"]([^'"]+)['"]""", re.M)


def import_map(html: str) -> dict[str, str]:
    m = re.search(r'<script type="importmap">(.*?)</script>', html, re.S)
    assert m, "no import map"
    return json.loads(m.group(1))["imports"]


def resolve(spec: str, importer: str, imports: dict[str, str]) -> str:
    """The URL path a browser loads for ``spec`` imported by the module at URL ``importer``."""
    if spec.startswith("/"):
        return spec
    if spec.startswith(("./", "../")):
        return posixpath.normpath(posixpath.join(posixpath.dirname(importer), spec))
    if spec in imports:
        return imports[spec]
    prefix = max((k for k in imports if k.endswith("/") and spec.startswith(k)), key=len,
                 default=None)
    assert prefix is not None, f"{importer}: bare import {spec!r} is not in the import map"
    return imports[prefix] + spec[len(prefix):]


def test_vendored_files_are_the_recorded_versions_with_their_licences():
    record = json.loads((VENDOR / "VENDOR.json").read_text())
    assert record["three"]["version"] == "0.187.0"
    assert record["urdf-loader"]["version"] == "0.13.1"
    for pkg, info in record.items():
        assert "LICENSE" in info["files"], pkg
        for rel, digest in info["files"].items():
            got = hashlib.sha256((VENDOR / pkg / rel).read_bytes()).hexdigest()
            assert got == digest, f"{pkg}/{rel} differs from what scripts/vendor_static.py copied"
    on_disk = {p.relative_to(VENDOR).as_posix() for p in VENDOR.rglob("*") if p.is_file()}
    recorded = {f"{pkg}/{rel}" for pkg, info in record.items() for rel in info["files"]}
    assert on_disk - {"VENDOR.json"} == recorded  # nothing unrecorded


def test_every_module_the_3d_view_imports_is_served_from_the_package():
    pages = {name: (STATIC_DIR / name).read_text() for name in ("index.html", "scene3d.html")}
    maps = {name: import_map(html) for name, html in pages.items()}
    assert maps["index.html"] == maps["scene3d.html"]
    imports = maps["scene3d.html"]
    seen, todo = set(), ["/static/scene3d.js"]
    while todo:
        url = todo.pop()
        if url in seen:
            continue
        seen.add(url)
        assert url.startswith("/static/"), url
        path = STATIC_DIR / url.removeprefix("/static/")
        assert path.is_file(), f"{url} is imported but not in the package"
        for m in IMPORT_RE.finditer(path.read_text()):
            todo.append(resolve(m.group(1) or m.group(2), url, imports))
    assert "/static/vendor/three/three.core.js" in seen
    assert "/static/vendor/urdf-loader/src/URDFClasses.js" in seen
    # nothing is fetched from another host: no absolute URLs in our pages and modules
    for path in [*STATIC_DIR.glob("*.js"), *STATIC_DIR.glob("*.html"), *STATIC_DIR.glob("*.css")]:
        text = path.read_text()
        assert not re.search(r"""(src|href|from|import\(|fetch\()\s*=?\s*['"]?(https?:)?//""",
                             text), path.name
