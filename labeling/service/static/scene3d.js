// scene3d.js: the 3D view of the "Correct it" step. A labeller picks a moment of a trajectory
// on a scrubber, sees the scene at that moment (Baxter posed by the joint angles, the item, the
// objects on the counter, the person), orbits the camera, and moves the item with a gizmo
// (translate, rotate, "make upright"). The widget reports the edited pose; the page POSTs it.
//
// Use (an ES module; the page needs the import map below, before any module script):
//
//   import { createScene3D } from "/static/scene3d.js";
//   const view = await createScene3D(container, { trajectoryId, token, onChange });
//   view.getCorrection()  // {trajectory_id, time, item_position, item_orientation, upright}
//
//   <script type="importmap">{"imports": {
//     "three": "/static/vendor/three/three.module.js",
//     "three/addons/": "/static/vendor/three/examples/jsm/",
//     "urdf-loader": "/static/vendor/urdf-loader/src/URDFLoader.js",
//     "three/examples/jsm/loaders/STLLoader.js": "/static/no-loader.js",
//     "three/examples/jsm/loaders/ColladaLoader.js": "/static/no-loader.js"}}</script>
//
// The view object (everything else is private):
//   duration, time, edited      seconds; the moment shown; whether the item was moved
//   setTime(t)                  show the scene at t seconds (clamped to [0, duration])
//   setMode("translate"|"rotate")   what the gizmo does (keys T and R)
//   makeUpright()               remove the item's tilt, keep its heading (key U)
//   resetEdit()                 put the item back on the robot's path (key Esc)
//   getCorrection()             the correction: time (the scrubber's moment, s), item_position
//                               [x, y, z] (m) and item_orientation [w, x, y, z], world frame, and
//                               upright (true when the item's axis is vertical): the fields of
//                               POST /api/teach/{session}/corrections, trajectory_id included
//   project([x, y, z])          client pixel {x, y} of a world point (for tests and overlays)
//   handleScreenPoint(axis)     where a mouse grabs the gizmo's handle for "X", "Y" or "Z" in the
//                               current mode (arrow or ring): {x, y} client pixels, and {dx, dy}
//                               the screen direction that moves (or turns) the item positively
//   dispose()
// options.onChange(correction) is called after each drag, scrub, upright or reset.
//
// On screen: the scene (drag to orbit, wheel to zoom; Front / Side / Top views), a legend, the
// scrubber with Play, the gizmo's buttons, and a line saying where the item is (height above
// the counter, tilt, how far it was moved). Keys, while the view has focus: T move, R rotate,
// U make upright, Esc put back, Space play / pause, arrows step 0.1 s; they do not reach the
// page's own key handlers.
//
// Coordinates: the three.js scene *is* coactive's world frame (Baxter's base: x forward, y to
// the robot's left, z up, metres), so poses go in and come out unconverted. three.js assumes y
// up only in defaults, all adapted in the "z up" section below: the camera's up vector (which
// the orbit controls follow), the grid's plane, and cylinders and capsules (built along y,
// turned onto z). Quaternions: coactive [w, x, y, z], three.js (x, y, z, w): quatIn / quatOut.
import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";
import { TransformControls } from "three/addons/controls/TransformControls.js";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";
import { CSS2DObject, CSS2DRenderer } from "three/addons/renderers/CSS2DRenderer.js";
import { toCreasedNormals } from "three/addons/utils/BufferGeometryUtils.js";
import URDFLoader from "urdf-loader";

// ---- z up: every adaptation of three.js's y-up defaults is here ------------------------------
const UP = new THREE.Vector3(0, 0, 1);
const quatIn = ([w, x, y, z]) => new THREE.Quaternion(x, y, z, w);
const quatOut = (q) => [q.w, q.x, q.y, q.z];
function zUpCamera(fovDeg) {
  const camera = new THREE.PerspectiveCamera(fovDeg, 1, 0.03, 40);
  camera.up.copy(UP); // before OrbitControls is made: it orbits around camera.up
  return camera;
}
function zUpGrid(size, divisions, z) {
  const grid = new THREE.GridHelper(size, divisions, 0xa9b0b8, 0xc9ced4);
  grid.rotation.x = Math.PI / 2; // GridHelper lies in the x-z plane
  grid.position.z = z;
  return grid;
}
function alongZ(geometry) { return geometry.rotateX(Math.PI / 2); } // three builds these along y

// ---- look --------------------------------------------------------------------------------------
const STYLE = `
.s3d { position: relative; display: flex; flex-direction: column; gap: .5rem; outline: none; }
.s3d-stage { position: relative; width: 100%; aspect-ratio: 16 / 10; max-height: 62vh;
  border-radius: 8px; overflow: hidden; background: #e8ecf0; }
.s3d-stage canvas { display: block; }
.s3d:focus-visible .s3d-stage { box-shadow: 0 0 0 3px #2b6cb0; }
.s3d-labels { position: absolute; inset: 0; pointer-events: none; }
.s3d-label { font: 12px/1.2 system-ui, sans-serif; color: #1f2933; background: rgba(255,255,255,.85);
  border: 1px solid rgba(31,41,51,.15); border-radius: 999px; padding: 1px 7px; white-space: nowrap;
  transform: translateY(-14px); }
.s3d-label.item { background: #1f2933; color: #fff; font-weight: 600; }
.s3d-label.ghost { background: rgba(255,255,255,.6); color: #555; font-style: italic; }
.s3d-label .attr { color: #9b1c1c; font-weight: 600; }
.s3d-label.item .attr { color: #fbb; }
.s3d-readout { font: 14px/1.4 system-ui, sans-serif; color: #1f2933; min-height: 2.8em; }
.s3d-readout .hint { color: #666; }
.s3d-legend { position: absolute; left: .5rem; bottom: .4rem; font: 12px/1.3 system-ui, sans-serif;
  color: #1f2933; background: rgba(255,255,255,.8); border-radius: 6px; padding: .2rem .5rem;
  pointer-events: none; }
.s3d-legend i { display: inline-block; width: 1.4em; height: 0; vertical-align: middle;
  margin: 0 .3em 0 .6em; border-top: 2px solid; }
.s3d-legend i:first-child { margin-left: 0; }
.s3d-views { position: absolute; right: .5rem; top: .5rem; display: flex; gap: .3rem; }
.s3d-views button { font: 12px system-ui, sans-serif; padding: .2rem .55rem; border-radius: 999px;
  border: 1px solid rgba(31,41,51,.2); background: rgba(255,255,255,.85); cursor: pointer; }
.s3d-views button.on { background: #1f2933; color: #fff; }
.s3d-bar { display: flex; align-items: center; gap: .6rem; flex-wrap: wrap; }
.s3d-bar input[type=range] { flex: 1; min-width: 12rem; accent-color: #2b6cb0; }
.s3d-time { font-variant-numeric: tabular-nums; min-width: 8.5rem; }
.s3d-bar button { font: inherit; padding: .35rem .7rem; border-radius: 6px; border: 1px solid #bbb;
  background: #fff; cursor: pointer; }
.s3d-bar button.on { background: #2b6cb0; border-color: #2b6cb0; color: #fff; }
.s3d-bar button:disabled { opacity: .45; cursor: default; }
.s3d-bar kbd { font-size: .8em; opacity: .75; margin-left: .25rem; }
.s3d-error { color: #b00020; }
`;

function injectStyle() {
  if (document.getElementById("s3d-style")) return;
  const s = document.createElement("style");
  s.id = "s3d-style";
  s.textContent = STYLE;
  document.head.appendChild(s);
}

const rgb = (c) => new THREE.Color().setRGB(c[0], c[1], c[2], THREE.SRGBColorSpace);

function shapeGeometry(shape) {
  const s = shape.size;
  switch (shape.kind) {
    case "box": return new THREE.BoxGeometry(s[0], s[1], s[2]);
    case "sphere": return new THREE.SphereGeometry(s[0], 32, 16);
    case "cylinder": return alongZ(new THREE.CylinderGeometry(s[0], s[0], s[1], 40));
    case "capsule": return alongZ(new THREE.CapsuleGeometry(s[0], s[1], 8, 24));
    default: throw new Error(`unknown shape kind ${shape.kind}`);
  }
}

function solid(shape, color, { roughness = 0.65, edges = false } = {}) {
  const geometry = shapeGeometry(shape);
  const mesh = new THREE.Mesh(geometry, new THREE.MeshStandardMaterial({ color: rgb(color), roughness }));
  mesh.castShadow = true;
  mesh.receiveShadow = true;
  if (edges) {
    mesh.add(new THREE.LineSegments(new THREE.EdgesGeometry(geometry, 25),
                                    new THREE.LineBasicMaterial({ color: 0x1f2933 })));
  }
  return mesh;
}

function label(text, attributes = [], cls = "") {
  const el = document.createElement("div");
  el.className = "s3d-label " + cls;
  el.textContent = text;
  if (attributes.length) {
    const a = document.createElement("span");
    a.className = "attr";
    a.textContent = " · " + attributes.join(", ");
    el.appendChild(a);
  }
  return new CSS2DObject(el);
}

function halfHeight(shape) {
  const s = shape.size;
  return { box: s[2] / 2, sphere: s[0], cylinder: s[1] / 2, capsule: s[1] / 2 + s[0] }[shape.kind];
}

// per-axis scale that makes a shape `margin` metres larger overall (a halo of constant width)
function haloScale(shape, margin) {
  const s = shape.size;
  const grow = (len) => (len + margin) / len;
  switch (shape.kind) {
    case "box": return [grow(s[0]), grow(s[1]), grow(s[2])];
    case "sphere": return [grow(2 * s[0]), grow(2 * s[0]), grow(2 * s[0])];
    case "cylinder": return [grow(2 * s[0]), grow(2 * s[0]), grow(s[1])];
    default: return [grow(2 * s[0]), grow(2 * s[0]), grow(s[1] + 2 * s[0])];
  }
}

// ---- the trajectory at any time ---------------------------------------------------------------
function sampler(scene) {
  const t = scene.times;
  const pos = scene.item_positions.map((p) => new THREE.Vector3(...p));
  const rot = scene.item_orientations.map(quatIn);
  return (time) => {
    let i = 0;
    while (i < t.length - 2 && t[i + 1] < time) i++;
    const a = Math.min(Math.max((time - t[i]) / (t[i + 1] - t[i]), 0), 1);
    const q = scene.joint_angles[i].map((v, j) => v + a * (scene.joint_angles[i + 1][j] - v));
    return { joints: q, position: pos[i].clone().lerp(pos[i + 1], a),
             quaternion: rot[i].clone().slerp(rot[i + 1], a) };
  };
}

function tiltOf(quaternion) {
  const axis = new THREE.Vector3(0, 0, 1).applyQuaternion(quaternion);
  return axis.angleTo(UP);
}

async function loadRobot(urdfUrl) {
  const manager = new THREE.LoadingManager();
  const loaded = new Promise((resolve, reject) => {
    manager.onLoad = resolve;
    manager.onError = (url) => reject(new Error(`could not load ${url}`));
  });
  const gltf = new GLTFLoader(manager);
  const loader = new URDFLoader(manager);
  loader.loadMeshCb = (path, mgr, material, done) => {
    gltf.load(path, (g) => {
      // one matte material per link, coloured as the URDF (and the video) colour it
      const mat = new THREE.MeshStandardMaterial({ color: material.color, roughness: 0.5,
                                                   metalness: 0.15 });
      g.scene.traverse((m) => {
        if (!m.isMesh) return;
        // the decimated meshes carry no normals: smooth within 35 degrees, creased beyond
        if (!m.geometry.attributes.normal) m.geometry = toCreasedNormals(m.geometry, Math.PI * 35 / 180);
        m.material = mat;
        m.castShadow = true;
        m.receiveShadow = true;
      });
      done(g.scene);
    }, undefined, (err) => done(null, err));
  };
  const res = await fetch(urdfUrl);
  if (!res.ok) throw new Error(`robot model: ${res.status} ${await res.text()}`);
  manager.itemStart(urdfUrl); // keeps onLoad from firing before the meshes are even asked for
  const robot = loader.parse(await res.text(), urdfUrl.replace(/[^/]*$/, ""));
  manager.itemEnd(urdfUrl);
  await loaded;
  robot.traverse((m) => { if (m.isMesh && !m.castShadow) { m.castShadow = true; } });
  return robot;
}

/**
 * Build the 3D view of trajectory `trajectoryId` inside `container` (emptied first).
 * options: token (bearer token for /api/scene), onChange(correction), fetchScene (a function
 * returning the /api/scene JSON, instead of fetching it with the token).
 */
export async function createScene3D(container, options = {}) {
  injectStyle();
  const { trajectoryId, token, onChange } = options;
  let data;
  if (options.fetchScene) {
    data = await options.fetchScene(trajectoryId);
  } else {
    const res = await fetch(`/api/scene?trajectory_id=${encodeURIComponent(trajectoryId)}`,
                            { headers: { Authorization: `Bearer ${token}` } });
    const body = await res.json().catch(() => null);
    if (!res.ok) throw new Error(body && body.detail ? String(body.detail) : `scene: ${res.status}`);
    data = body;
  }
  return new Scene3D(container, data, onChange, await loadRobot(data.robot.urdf));
}

class Scene3D {
  constructor(container, data, onChange, robot) {
    this.data = data;
    this.duration = data.times[data.times.length - 1];
    this.time = 0;
    this.edited = false;
    this._onChange = onChange || (() => {});
    this._at = sampler(data);
    this._container = container;
    this._build(container, robot);
    this.setTime(0);
  }

  // -- construction ------------------------------------------------------------------------------
  _build(container, robot) {
    const d = this.data;
    container.replaceChildren();
    container.classList.add("s3d");
    container.tabIndex = 0;
    const stage = document.createElement("div");
    stage.className = "s3d-stage";
    container.appendChild(stage);
    this._stage = stage;

    const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    renderer.setPixelRatio(window.devicePixelRatio || 1);
    renderer.shadowMap.enabled = true;
    renderer.shadowMap.type = THREE.PCFShadowMap;
    renderer.toneMapping = THREE.NeutralToneMapping;
    stage.prepend(renderer.domElement);
    const labels = new CSS2DRenderer();
    labels.domElement.className = "s3d-labels";
    stage.appendChild(labels.domElement);
    this._renderer = renderer;
    this._labels = labels;

    const scene = new THREE.Scene();
    scene.background = new THREE.Color(0xe8ecf0);
    this._scene = scene;
    this._lights(scene, d);

    // the world: floor, counter, objects, person
    scene.add(zUpGrid(8, 32, d.floor_z + 0.001));
    const floor = new THREE.Mesh(new THREE.PlaneGeometry(8, 8),
                                 new THREE.MeshStandardMaterial({ color: 0xd5d8dc, roughness: 1 }));
    floor.position.z = d.floor_z;
    floor.receiveShadow = true;
    scene.add(floor);
    const place = (mesh, p) => {
      mesh.position.set(...p.position);
      mesh.quaternion.copy(quatIn(p.orientation));
      scene.add(mesh);
      return mesh;
    };
    place(solid(d.counter.shape, d.counter.color, { roughness: 0.85 }), d.counter);
    for (const o of d.objects) {
      const m = place(solid(o.shape, o.color, { edges: true }), o);
      const tag = label(o.name, o.attributes);
      tag.position.set(0, 0, halfHeight(o.shape) + 0.02);
      m.add(tag);
    }
    if (d.person) {
      for (const p of d.person.parts) place(solid(p.shape, p.color, { roughness: 0.8 }), p);
      // on the chest, which stays in view when the head does not
      const torso = d.person.parts.find((p) => p.name === "torso") || d.person.parts[0];
      const tag = label("person");
      tag.position.set(torso.position[0], torso.position[1],
                       torso.position[2] + 0.5 * halfHeight(torso.shape));
      scene.add(tag);
    }

    // the robot, with every joint the trajectory does not move held where the renderer holds it
    this._robot = robot;
    for (const [name, v] of Object.entries(d.robot.fixed_joints)) robot.setJointValue(name, v);
    scene.add(robot);

    // the item's path over the whole trajectory, the item, its ghost and its drop line
    const path = new THREE.BufferGeometry().setFromPoints(d.item_positions.map((p) => new THREE.Vector3(...p)));
    scene.add(new THREE.Line(path, new THREE.LineBasicMaterial({ color: 0x2b6cb0, transparent: true, opacity: 0.7 })));
    const goal = new THREE.Mesh(shapeGeometry(d.item.shape), new THREE.MeshBasicMaterial({
      color: 0x2f855a, wireframe: true, transparent: true, opacity: 0.35 }));
    goal.position.set(...d.goal.position);
    goal.quaternion.copy(quatIn(d.goal.orientation));
    scene.add(goal);
    const item = solid(d.item.shape, d.item.color, { roughness: 0.4, edges: true });
    item.name = "item";
    // a halo (the back faces of a slightly larger copy) so that a small item stands out
    const halo = new THREE.Mesh(shapeGeometry(d.item.shape), new THREE.MeshBasicMaterial({
      color: 0xf59e0b, side: THREE.BackSide, transparent: true, opacity: 0.55, depthWrite: false }));
    halo.scale.set(...haloScale(d.item.shape, 0.014));
    item.add(halo);
    const itemTag = label(d.item.name, d.item.attributes, "item");
    itemTag.position.set(0, 0, halfHeight(d.item.shape) + 0.05);
    item.add(itemTag);
    scene.add(item);
    this._item = item;
    this._itemTag = itemTag;
    const ghost = new THREE.Mesh(shapeGeometry(d.item.shape), new THREE.MeshBasicMaterial({
      color: rgb(d.item.color), transparent: true, opacity: 0.3, depthWrite: false }));
    ghost.add(new THREE.LineSegments(new THREE.EdgesGeometry(ghost.geometry, 25),
      new THREE.LineDashedMaterial({ color: 0x1f2933, dashSize: 0.01, gapSize: 0.008 })).computeLineDistances());
    const ghostTag = label("robot's path", [], "ghost");
    ghostTag.position.set(0, 0, -halfHeight(d.item.shape) - 0.035);
    ghost.add(ghostTag);
    ghost.visible = false;
    scene.add(ghost);
    this._ghost = ghost;
    this._drop = new THREE.Line(new THREE.BufferGeometry().setFromPoints([new THREE.Vector3(), new THREE.Vector3()]),
      new THREE.LineDashedMaterial({ color: 0x1f2933, dashSize: 0.02, gapSize: 0.015 }));
    scene.add(this._drop);
    this._dropDot = new THREE.Mesh(new THREE.CircleGeometry(0.018, 24),
      new THREE.MeshBasicMaterial({ color: 0x1f2933, transparent: true, opacity: 0.5 }));
    scene.add(this._dropDot);

    // camera: where the video's camera stands, orbiting what it looks at
    const camera = zUpCamera(d.camera.fovy_deg);
    camera.position.set(...d.camera.position);
    this._camera = camera;
    const orbit = new OrbitControls(camera, renderer.domElement);
    orbit.target.set(...d.camera.look_at);
    orbit.maxDistance = 6;
    orbit.minDistance = 0.3;
    orbit.update();
    orbit.addEventListener("change", () => this._render());
    this._orbit = orbit;

    const gizmo = new TransformControls(camera, renderer.domElement);
    gizmo.setSpace("world");
    gizmo.setSize(1.1);
    gizmo.attach(item);
    gizmo.addEventListener("change", () => this._render());
    gizmo.addEventListener("dragging-changed", (e) => {
      orbit.enabled = !e.value;
      if (e.value) this._startEdit();
      else this._changed();
    });
    gizmo.addEventListener("objectChange", () => this._afterItemMoved());
    scene.add(gizmo.getHelper());
    this._gizmo = gizmo;

    this._controls(container);
    this._viewButtons(stage);
    this._resize = new ResizeObserver(() => this._fit());
    this._resize.observe(stage);
    this._fit();
  }

  _viewButtons(stage) {
    const d = this.data;
    const c = d.counter.position, top = d.counter.top_z;
    const mid = d.item_positions[Math.floor(d.item_positions.length / 2)];
    // front: from the video camera's direction, close enough to frame the item's path and the
    // objects; side: from the robot's left, at the path's height; top: from above (a little in
    // front, so that the orbit controls keep their up direction)
    const pts = [...d.item_positions, d.goal.position, ...d.objects.map((o) => o.position)]
      .map((p) => new THREE.Vector3(...p));
    const sphere = new THREE.Box3().setFromPoints(pts).getBoundingSphere(new THREE.Sphere());
    const away = new THREE.Vector3(...d.camera.position).sub(new THREE.Vector3(...d.camera.look_at));
    const fit = (sphere.radius + 0.12) / Math.sin(THREE.MathUtils.degToRad(d.camera.fovy_deg) / 2);
    const front = sphere.center.clone().addScaledVector(away.clone().normalize(),
                                                          Math.min(Math.max(fit, 0.9), away.length()));
    this._views = {
      front: [front.toArray(), sphere.center.toArray()],
      side: [[mid[0] - 0.1, c[1] + 2.0, mid[2] + 0.25], [mid[0] - 0.1, c[1] + 0.1, mid[2] - 0.1]],
      top: [[mid[0] + 0.15, mid[1], top + 1.5], [mid[0], mid[1], top]],
    };
    const legend = document.createElement("div");
    legend.className = "s3d-legend";
    legend.innerHTML = '<i style="border-color:#2b6cb0"></i>the item\'s path'
      + '<i style="border-color:#2f855a;border-top-style:dotted"></i>where it is put down'
      + '<i style="border-color:#1f2933;border-top-style:dashed"></i>where the robot had it';
    stage.appendChild(legend);
    const box = document.createElement("div");
    box.className = "s3d-views";
    this._viewButtonsEls = {};
    for (const name of Object.keys(this._views)) {
      const b = document.createElement("button");
      b.type = "button";
      b.textContent = name[0].toUpperCase() + name.slice(1);
      b.dataset.view = name;
      b.addEventListener("click", () => this._setView(name));
      box.appendChild(b);
      this._viewButtonsEls[name] = b;
    }
    stage.appendChild(box);
    this._setView("front");
  }

  _setView(name) {
    const [pos, target] = this._views[name];
    this._camera.position.set(...pos);
    this._orbit.target.set(...target);
    this._orbit.update();
    for (const [n, b] of Object.entries(this._viewButtonsEls)) b.classList.toggle("on", n === name);
    this._render();
  }

  _lights(scene, d) {
    scene.add(new THREE.HemisphereLight(0xf4f7fb, 0x7a6a58, 1.6));
    const key = new THREE.DirectionalLight(0xffffff, 2.2);
    const c = d.counter.position;
    key.position.set(c[0] + 0.6, c[1] + 0.9, c[2] + 3.0);
    key.target.position.set(c[0], c[1], c[2]);
    key.castShadow = true;
    key.shadow.mapSize.set(1024, 1024);
    Object.assign(key.shadow.camera, { left: -1.6, right: 1.6, top: 1.6, bottom: -1.6, near: 0.5, far: 6 });
    key.shadow.bias = -0.0005;
    key.shadow.normalBias = 0.01;
    scene.add(key, key.target);
    const fill = new THREE.DirectionalLight(0xdfe8ff, 0.6);
    fill.position.set(c[0] + 2, c[1] - 2, c[2] + 1);
    scene.add(fill);
  }

  _controls(container) {
    const bar = document.createElement("div");
    bar.className = "s3d-bar";
    const play = this._button("Play", "Space", () => this._togglePlay());
    const slider = document.createElement("input");
    Object.assign(slider, { type: "range", min: 0, max: this.duration, step: 0.01, value: 0 });
    slider.setAttribute("aria-label", "moment along the motion (seconds)");
    slider.addEventListener("input", () => { this._stopPlay(); this.setTime(Number(slider.value)); });
    slider.addEventListener("change", () => this._changed());
    const time = document.createElement("span");
    time.className = "s3d-time";
    const move = this._button("Move", "T", () => this.setMode("translate"));
    const turn = this._button("Rotate", "R", () => this.setMode("rotate"));
    const up = this._button("Make upright", "U", () => this.makeUpright());
    const reset = this._button("Put back", "Esc", () => this.resetEdit());
    bar.append(play, slider, time, move, turn, up, reset);
    const readout = document.createElement("div");
    readout.className = "s3d-readout";
    readout.setAttribute("aria-live", "polite");
    container.append(bar, readout);
    this._readout = readout;
    Object.assign(this, { _play: play, _slider: slider, _timeText: time, _move: move, _turn: turn,
                          _reset: reset });
    move.classList.add("on");
    container.addEventListener("keydown", (ev) => this._key(ev));
  }

  _button(text, key, fn) {
    const b = document.createElement("button");
    b.type = "button";
    b.innerHTML = `${text}<kbd>${key}</kbd>`;
    b.dataset.action = text.toLowerCase().replace(/\s+/g, "-");
    b.addEventListener("click", fn);
    return b;
  }

  _key(ev) {
    if (ev.ctrlKey || ev.metaKey || ev.altKey) return;
    const k = ev.key;
    const tag = ev.target.tagName;
    if (tag === "BUTTON" && (k === " " || k === "Enter")) return; // the button's own click
    const step = (dt) => { this._stopPlay(); this.setTime(this.time + dt); this._changed(); };
    if (k === "t" || k === "T") this.setMode("translate");
    else if (k === "r" || k === "R") this.setMode("rotate");
    else if (k === "u" || k === "U") this.makeUpright();
    else if (k === "Escape") this.resetEdit();
    else if (k === " ") this._togglePlay();
    else if (k === "ArrowRight" && tag !== "INPUT") step(0.1); // the slider steps itself
    else if (k === "ArrowLeft" && tag !== "INPUT") step(-0.1);
    else return;
    ev.preventDefault();
    ev.stopPropagation(); // the page's own keys (rate, skip) do not fire while the view has focus
  }

  _fit() {
    const w = this._stage.clientWidth, h = this._stage.clientHeight;
    if (!w || !h) return;
    this._renderer.setSize(w, h);
    this._labels.setSize(w, h);
    this._camera.aspect = w / h;
    this._camera.updateProjectionMatrix();
    this._render(true);
  }

  _render(now = false) {
    const draw = () => {
      this._pending = false;
      this._renderer.render(this._scene, this._camera);
      this._labels.render(this._scene, this._camera);
    };
    if (now) { draw(); return; }
    if (this._pending) return;
    this._pending = true;
    requestAnimationFrame(draw);
  }

  // -- state -------------------------------------------------------------------------------------
  setTime(t) {
    this.time = Math.min(Math.max(Number(t) || 0, 0), this.duration);
    const s = this._at(this.time);
    this.data.robot.joints.forEach((name, j) => this._robot.setJointValue(name, s.joints[j]));
    const target = this.edited ? this._ghost : this._item;
    target.position.copy(s.position);
    target.quaternion.copy(s.quaternion);
    this._slider.value = String(this.time);
    this._timeText.textContent = `${this.time.toFixed(2)} s of ${this.duration.toFixed(2)} s`;
    this._afterItemMoved();
  }

  setMode(mode) {
    if (mode !== "translate" && mode !== "rotate") throw new Error(`mode must be translate or rotate, got ${mode}`);
    this._gizmo.setMode(mode);
    this._move.classList.toggle("on", mode === "translate");
    this._turn.classList.toggle("on", mode === "rotate");
    this._render();
  }

  makeUpright() {
    this._startEdit();
    const q = this._item.quaternion;
    const axis = new THREE.Vector3(0, 0, 1).applyQuaternion(q);
    q.premultiply(new THREE.Quaternion().setFromUnitVectors(axis, UP)).normalize();
    this._afterItemMoved();
    this._changed();
  }

  resetEdit() {
    this.edited = false;
    this._ghost.visible = false;
    this.setTime(this.time);
    this._changed();
  }

  getCorrection() {
    const q = this._item.quaternion.clone().normalize();
    const r = (v, k) => Math.round(v * k) / k;
    return {
      trajectory_id: this.data.trajectory_id,
      time: r(this.time, 1000),
      item_position: this._item.position.toArray().map((v) => r(v, 1e5)),
      item_orientation: quatOut(q).map((v) => r(v, 1e6)),
      upright: tiltOf(q) < 1e-3,
    };
  }

  project(xyz) {
    const v = new THREE.Vector3(...xyz).project(this._camera);
    const rect = this._renderer.domElement.getBoundingClientRect();
    return { x: rect.left + (v.x + 1) / 2 * rect.width, y: rect.top + (1 - v.y) / 2 * rect.height };
  }

  handleScreenPoint(axis) {
    const unit = { X: [1, 0, 0], Y: [0, 1, 0], Z: [0, 0, 1] }[axis];
    if (!unit) throw new Error(`axis must be X, Y or Z, got ${axis}`);
    const c = this._item.position;
    // the gizmo's world size, as TransformControls computes it for a perspective camera
    const cam = this._camera;
    const factor = c.distanceTo(cam.position) * Math.min(1.9 * Math.tan(Math.PI * cam.fov / 360) / cam.zoom, 7)
                   * this._gizmo.size / 4;
    const a = new THREE.Vector3(...unit);
    let grab, along;
    if (this._gizmo.mode === "rotate") {
      // on the ring where it is seen side-on; TransformControls turns by the drag along axis x eye
      const eye = cam.position.clone().sub(c).normalize();
      along = a.clone().cross(eye).normalize();
      grab = c.clone().addScaledVector(along, 0.5 * factor);
    } else {
      along = a;
      grab = c.clone().addScaledVector(a, 0.45 * factor);
    }
    const p = this.project(grab.toArray());
    const q = this.project(grab.clone().addScaledVector(along, 0.1 * factor).toArray());
    const n = Math.hypot(q.x - p.x, q.y - p.y) || 1;
    return { x: p.x, y: p.y, dx: (q.x - p.x) / n, dy: (q.y - p.y) / n };
  }

  dispose() {
    this._stopPlay();
    this._resize.disconnect();
    this._gizmo.dispose();
    this._orbit.dispose();
    this._renderer.dispose();
    this._container.replaceChildren();
  }

  // -- private -----------------------------------------------------------------------------------
  _startEdit() {
    if (this.edited) return;
    this.edited = true;
    this._ghost.position.copy(this._item.position);
    this._ghost.quaternion.copy(this._item.quaternion);
    this._ghost.visible = true;
  }

  _afterItemMoved() {
    const p = this._item.position;
    const c = this.data.counter;
    const size = c.shape.size;
    const over = Math.abs(p.x - c.position[0]) <= size[0] / 2 && Math.abs(p.y - c.position[1]) <= size[1] / 2;
    const base = over ? c.top_z : this.data.floor_z;
    const pts = this._drop.geometry.attributes.position;
    pts.setXYZ(0, p.x, p.y, p.z);
    pts.setXYZ(1, p.x, p.y, base);
    pts.needsUpdate = true;
    this._drop.computeLineDistances();
    this._dropDot.position.set(p.x, p.y, base + 0.002);
    const tilt = THREE.MathUtils.radToDeg(tiltOf(this._item.quaternion));
    const height = (p.z - halfHeight(this.data.item.shape) - base) * 100;
    const name = document.createElement("b");
    name.textContent = this.data.item.name;
    const line1 = document.createElement("div");
    line1.append(name, ` at x ${p.x.toFixed(2)}, y ${p.y.toFixed(2)}, z ${p.z.toFixed(2)} m · `
      + `${height.toFixed(0)} cm above the ${over ? "counter" : "floor"} · tilted ${tilt.toFixed(0)}°`);
    const line2 = document.createElement("div");
    line2.textContent = this.edited
      ? `moved ${(p.distanceTo(this._ghost.position) * 100).toFixed(1)} cm from the robot's path `
        + `at ${this.time.toFixed(2)} s`
      : "drag an arrow to move it, or a ring (Rotate) to turn it";
    line2.className = this.edited ? "" : "hint";
    this._readout.replaceChildren(line1, line2);
    this._reset.disabled = !this.edited;
    this._render();
  }

  _changed() { this._onChange(this.getCorrection()); }

  _togglePlay() { if (this._raf) this._stopPlay(); else this._startPlay(); }

  _startPlay() {
    if (this.time >= this.duration) this.setTime(0);
    let last = performance.now();
    const tick = (now) => {
      this.setTime(this.time + (now - last) / 1000);
      last = now;
      if (this.time >= this.duration) { this._stopPlay(); this._changed(); return; }
      this._raf = requestAnimationFrame(tick);
    };
    this._raf = requestAnimationFrame(tick);
    this._play.innerHTML = "Pause<kbd>Space</kbd>";
  }

  _stopPlay() {
    if (this._raf) cancelAnimationFrame(this._raf);
    this._raf = null;
    if (this._play) this._play.innerHTML = "Play<kbd>Space</kbd>";
  }
}
