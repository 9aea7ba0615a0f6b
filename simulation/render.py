"""Render candidate trajectories of a checkout task in SAPIEN, to frames and to video files.

:class:`CheckoutRenderer` builds one SAPIEN scene per task: the counter, every surrounding
object (primitive shapes in their colours), the person as two capsules (torso and head) when
the task has one, Baxter from :func:`coactive.simulation.assets.baxter_urdf` with a fixed base at
the world origin (Baxter's ``base`` frame: x forward, y left, z up) and the carried item as a
visual body whose pose is set each frame from the trajectory's ``item_poses``. Building the
scene is the slow part, so one renderer renders many trajectories of its task;
:func:`get_renderer` keeps a small cache of them.

The world is the collision scene's (:func:`coactive.simulation.scene.world_primitives`) and the
joints the trajectory does not move sit at :func:`coactive.simulation.robot.rest_pose` (the other
arm aside, head straight, fingers open), so the picture shows the world the planner checked.

The camera (:data:`DEFAULT_CAMERA`) stands in front of the robot and to its left, beyond the
counter's left end and above head height, at (1.4, 1.7, 1.3), looking down at
(0.45, 0.1, 0.0): a point between the item's start (y ~ +0.45) and goal (y ~ -0.10), 15 cm
above the counter top (z = -0.15). Its vertical field of view is 42 degrees. From there the carrying
(left) arm, the item's whole path, the objects on the counter and a person standing across it
(x ~ 1.35) are all in view; being high, the camera looks over the person rather than through
them. The robot's right (-y) is on the picture's left.

Lighting: an ambient term plus two directional lights (a key from above and in front, a weak
fill from the other side); without ambient light lavapipe's pictures are nearly black.

By default Baxter's visual meshes are decimated (:mod:`coactive.simulation.meshes`): on lavapipe the
full DAE meshes, not the pixels, dominate a frame's cost. Collision geometry is never touched
here; the planner's collision model lives in pinocchio and coal.

Videos are WebM/VP9 or MP4/H.264 (yuv420p), written with PyAV to a temporary file and renamed
into place; Chromium plays both.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from coactive.errors import ConfigError, RenderingUnavailableError
from coactive.simulation.meshes import DecimationSpec, visual_urdf
from coactive.simulation.robot import rest_pose
from coactive.simulation.rotations import as_rotation, rotation_to_quat
from coactive.simulation.scene import world_primitives
from coactive.simulation.tasks import Pose, Shape, Task
from coactive.simulation.trajectory import ARM_JOINTS, Trajectory

INSTALL_HINT = (
    "SAPIEN found no Vulkan device. On a machine without a GPU it renders on the CPU through "
    "Mesa's lavapipe, which needs Mesa >= 24.3. On Debian 12, as root: add the "
    "'bookworm-backports' suite (same URI and keyring as /etc/apt/sources.list.d/debian.sources), "
    "then run 'apt-get update && apt-get install -y -t bookworm-backports mesa-vulkan-drivers "
    "libvulkan1' (or run 'make setup', which does this). Check with "
    "'python -c \"import sapien; print(sapien.render.get_device_summary())\"'."
)

CODECS: dict[str, tuple[str, str]] = {"vp9": ("libvpx-vp9", ".webm"), "h264": ("libx264", ".mp4")}
"""Codec name -> (FFmpeg encoder, file suffix)."""

FLOOR_Z = -0.93
"""Height of the floor in the world frame: the bottom of Baxter's pedestal mesh (-0.924)."""

COUNTER_RGB = (0.55, 0.45, 0.35)
PERSON_RGB = {"legs": (0.2, 0.2, 0.25), "torso": (0.25, 0.35, 0.6), "head": (0.85, 0.7, 0.55)}


@dataclass(frozen=True)
class CameraSpec:
    """A fixed pinhole camera, placed by a position and a point to look at."""

    position: tuple[float, float, float]
    """Camera centre in the world (Baxter ``base``) frame, metres."""
    look_at: tuple[float, float, float]
    """The world point at the centre of the picture."""
    fovy: float = math.radians(50.0)
    """Vertical field of view, radians."""
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    """World direction that appears upwards in the picture."""
    near: float = 0.05
    """Near clipping distance, metres."""
    far: float = 20.0
    """Far clipping distance, metres."""

    def __post_init__(self) -> None:
        if len(self.position) != 3 or len(self.look_at) != 3 or len(self.up) != 3:
            raise ConfigError("camera position, look_at and up need 3 numbers each")
        if not 0.0 < self.fovy < math.pi:
            raise ConfigError(f"fovy must be in (0, pi) radians, got {self.fovy}")
        if not 0.0 < self.near < self.far:
            raise ConfigError(f"need 0 < near < far, got near={self.near}, far={self.far}")
        fwd = np.subtract(self.look_at, self.position)
        if np.linalg.norm(fwd) < 1e-9:
            raise ConfigError("camera look_at must differ from its position")
        if np.linalg.norm(np.cross(fwd, self.up)) < 1e-9 * np.linalg.norm(fwd):
            raise ConfigError("camera up must not be parallel to the viewing direction")

    def matrix(self) -> np.ndarray:
        """4x4 camera-to-world transform in SAPIEN's camera convention (x forward, y left,
        z up)."""
        pos = np.asarray(self.position, dtype=float)
        fwd = np.asarray(self.look_at, dtype=float) - pos
        fwd /= np.linalg.norm(fwd)
        left = np.cross(np.asarray(self.up, dtype=float), fwd)
        left /= np.linalg.norm(left)
        up = np.cross(fwd, left)
        m = np.eye(4)
        m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = fwd, left, up, pos
        return m


DEFAULT_CAMERA = CameraSpec(
    position=(1.4, 1.7, 1.3), look_at=(0.45, 0.1, 0.0), fovy=math.radians(42.0)
)


@dataclass(frozen=True)
class RenderInfo:
    """What :meth:`CheckoutRenderer.render_video` wrote."""

    path: Path
    """The video file."""
    width: int
    """Frame width, pixels."""
    height: int
    """Frame height, pixels."""
    fps: int
    """Frames per second."""
    frame_count: int
    """Number of frames in the file."""
    codec: str
    """``vp9`` or ``h264``."""


def frame_times(duration: float, fps: int) -> np.ndarray:
    """Frame times for a motion of ``duration`` seconds: ``i / fps`` from 0, plus a last frame
    exactly at ``duration`` so the video ends on the goal; ``ceil(duration * fps) + 1``
    frames."""
    if fps <= 0:
        raise ConfigError(f"fps must be positive, got {fps}")
    if duration < 0:
        raise ConfigError(f"duration must be >= 0, got {duration}")
    n = math.ceil(duration * fps - 1e-9) + 1
    return np.minimum(np.arange(n) / fps, duration)


def interpolate(trajectory: Trajectory, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The arm configuration (F, 7) and item pose (F, 7) at ``times``: joints linearly, item
    positions linearly and item orientations by spherical interpolation between waypoints."""
    from scipy.spatial.transform import Slerp

    t = np.clip(np.asarray(times, dtype=float), 0.0, trajectory.duration)
    q = np.stack(
        [np.interp(t, trajectory.times, trajectory.waypoints[:, j]) for j in range(7)], axis=1
    )
    pos = np.stack(
        [np.interp(t, trajectory.times, trajectory.item_poses[:, j]) for j in range(3)], axis=1
    )
    rot = Slerp(trajectory.times, as_rotation(trajectory.item_poses[:, 3:]))(t)
    return q, np.concatenate([pos, rotation_to_quat(rot)], axis=1)


# z-axis-aligned task shapes -> SAPIEN's x-axis-aligned cylinders and capsules.
_Z_FROM_X = (math.sqrt(0.5), 0.0, math.sqrt(0.5), 0.0)


def _add_shape_visual(builder, shape: Shape, rgba) -> None:
    import sapien

    mat = sapien.render.RenderMaterial(base_color=list(rgba), roughness=0.7)
    if shape.kind == "box":
        builder.add_box_visual(half_size=[s / 2 for s in shape.size], material=mat)
    elif shape.kind == "sphere":
        builder.add_sphere_visual(radius=shape.size[0], material=mat)
    elif shape.kind == "cylinder":
        builder.add_cylinder_visual(
            sapien.Pose(q=list(_Z_FROM_X)), radius=shape.size[0], half_length=shape.size[1] / 2,
            material=mat,
        )
    else:  # capsule
        builder.add_capsule_visual(
            sapien.Pose(q=list(_Z_FROM_X)), radius=shape.size[0], half_length=shape.size[1] / 2,
            material=mat,
        )


def _sapien_pose(pose: Pose | np.ndarray):
    import sapien

    arr = np.asarray(pose.as_array() if isinstance(pose, Pose) else pose, dtype=np.float32)
    return sapien.Pose(arr[:3], arr[3:])


class CheckoutRenderer:
    """One task's scene in SAPIEN, with a fixed camera, ready to render its trajectories.

    ``width`` x ``height`` is the picture size in pixels; ``decimate`` picks Baxter's visual
    meshes (True: decimated with :data:`coactive.simulation.meshes.DEFAULT_DECIMATION`, False: the
    full DAE meshes, or a :class:`coactive.simulation.meshes.DecimationSpec`); ``camera`` is the
    fixed view; ``robot=False`` leaves Baxter out (the near-empty baseline of the render benchmark).
    Raises :class:`RenderingUnavailableError` where SAPIEN finds no Vulkan device.
    """

    def __init__(
        self,
        task: Task,
        *,
        width: int = 320,
        height: int = 240,
        decimate: bool | DecimationSpec = True,
        camera: CameraSpec = DEFAULT_CAMERA,
        robot: bool = True,
    ) -> None:
        if width <= 0 or height <= 0:
            raise ConfigError(f"width and height must be positive, got {width}x{height}")
        self.task = task
        self.width, self.height = int(width), int(height)
        self.decimate = decimate
        self.camera_spec = camera
        self.scene = make_scene()
        self._build_world()
        self.robot = self._load_robot() if robot else None
        self.item = self._build_item()
        self.camera = self.scene.add_camera(
            "main", self.width, self.height, camera.fovy, camera.near, camera.far
        )
        import sapien

        self.camera.set_local_pose(sapien.Pose(camera.matrix().astype(np.float32)))
        self.item.set_pose(_sapien_pose(task.start))

    # -- scene construction -------------------------------------------------------------
    def _build_world(self) -> None:
        scene, task = self.scene, self.task
        add_lights(scene)
        floor_z = task.person.position[2] if task.person is not None else FLOOR_Z
        self._static_box("floor", (0.5, 0.0, floor_z - 0.01), (6.0, 6.0, 0.02), (0.82, 0.82, 0.8))
        self.objects = {}
        self.person = []
        colors = {o.name: o.color for o in task.objects}
        # The collision scene's own list of primitives, so the picture shows what the planner
        # avoided (the person's capsules included).
        for prim in world_primitives(task):
            if prim.role == "counter":
                rgb = COUNTER_RGB
            elif prim.role == "person":
                rgb = PERSON_RGB.get(prim.name.split("/")[-1], PERSON_RGB["torso"])
            else:
                rgb = colors.get(prim.name, (0.5, 0.5, 0.5))
            b = scene.create_actor_builder()
            _add_shape_visual(b, prim.shape, (*rgb, 1.0))
            actor = b.build_kinematic(name=f"{prim.role}:{prim.name}")
            actor.set_pose(_sapien_pose(prim.pose))
            if prim.role == "object":
                self.objects[prim.name] = actor
            elif prim.role == "person":
                self.person.append(actor)

    def _static_box(self, name, center, size, rgb) -> None:
        import sapien

        b = self.scene.create_actor_builder()
        b.add_box_visual(
            half_size=[s / 2 for s in size],
            material=sapien.render.RenderMaterial(base_color=[*rgb, 1.0], roughness=0.9),
        )
        actor = b.build_kinematic(name=name)
        actor.set_pose(sapien.Pose(list(center)))

    def _load_robot(self):
        loader = self.scene.create_urdf_loader()
        loader.fix_root_link = True
        if isinstance(self.decimate, DecimationSpec):
            urdf = visual_urdf(True, self.decimate)
        else:
            urdf = visual_urdf(bool(self.decimate))
        robot = loader.load(str(urdf))
        if robot is None:
            raise ConfigError("SAPIEN's URDF loader returned no articulation for Baxter")
        robot.set_root_pose(_sapien_pose(np.array([0, 0, 0, 1, 0, 0, 0.0])))
        self._joint_index = {j.name: i for i, j in enumerate(robot.get_active_joints())}
        self._links = {link.name: link for link in robot.get_links()}
        q = np.zeros(robot.dof)
        for name, v in rest_pose(self.task.arm).items():
            q[self._joint_index[name]] = v
        robot.set_qpos(q)
        return robot

    def _build_item(self):
        b = self.scene.create_actor_builder()
        _add_shape_visual(b, self.task.item.shape, (*self.task.item.color, 1.0))
        return b.build_kinematic(name=f"item:{self.task.item.name}")

    # -- state --------------------------------------------------------------------------
    @property
    def joint_names(self) -> tuple[str, ...]:
        """The robot's active joints, in SAPIEN's order."""
        if self.robot is None:
            return ()
        return tuple(j.name for j in self.robot.get_active_joints())

    def set_arm(self, arm: str, q) -> None:
        """Set the 7 joints of ``arm`` (radians, :data:`ARM_JOINTS` order)."""
        if self.robot is None:
            return
        q = np.asarray(q, dtype=float)
        if q.shape != (7,):
            raise ConfigError(f"arm configuration must be (7,), got {q.shape}")
        full = self.robot.get_qpos().copy()
        for name, v in zip(ARM_JOINTS[arm], q, strict=True):
            full[self._joint_index[name]] = v
        self.robot.set_qpos(full)

    def link_pose(self, name: str) -> np.ndarray:
        """World pose of a robot link as (x, y, z, qw, qx, qy, qz), for the configuration last
        set."""
        if self.robot is None or name not in self._links:
            raise ConfigError(f"no robot link named {name!r}")
        p = self._links[name].entity_pose
        return np.concatenate([p.p, p.q]).astype(float)

    def set_item_pose(self, pose) -> None:
        """Place the carried item: a :class:`Pose` or (x, y, z, qw, qx, qy, qz)."""
        self.item.set_pose(_sapien_pose(pose))

    def set_robot_visible(self, visible: bool) -> None:
        """Show or hide every robot link (for pixel tests and masks)."""
        import sapien

        if self.robot is None:
            return
        for link in self._links.values():
            body = link.entity.find_component_by_type(sapien.render.RenderBodyComponent)
            if body is not None:
                body.visibility = 1.0 if visible else 0.0

    # -- pictures -----------------------------------------------------------------------
    def render(self) -> np.ndarray:
        """The current scene as an (H, W, 3) uint8 RGB picture."""
        self.scene.update_render()
        self.camera.take_picture()
        rgba = self.camera.get_picture("Color")
        return (np.clip(rgba[..., :3], 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)

    def segmentation(self) -> np.ndarray:
        """(H, W) int32 entity ids of the last picture (0 = background)."""
        return self.camera.get_picture("Segmentation")[..., 1].astype(np.int32)

    def robot_mask(self) -> np.ndarray:
        """(H, W) bool: pixels of the last picture that show a robot link."""
        if self.robot is None:
            return np.zeros((self.height, self.width), dtype=bool)
        ids = [link.entity.per_scene_id for link in self._links.values()]
        return np.isin(self.segmentation(), ids)

    def item_mask(self) -> np.ndarray:
        """(H, W) bool: pixels of the last picture that show the carried item."""
        return self.segmentation() == self.item.per_scene_id

    def project(self, points) -> np.ndarray:
        """(N, 2) pixel coordinates (column, row) of world points (N, 3) in this camera."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        world_to_cam = np.linalg.inv(self.camera_spec.matrix())
        pc = pts @ world_to_cam[:3, :3].T + world_to_cam[:3, 3]
        # SAPIEN camera frame: x forward, y left, z up.
        f = (self.height / 2) / math.tan(self.camera_spec.fovy / 2)
        u = self.width / 2 - f * pc[:, 1] / pc[:, 0]
        v = self.height / 2 - f * pc[:, 2] / pc[:, 0]
        return np.stack([u, v], axis=1)

    def _check(self, trajectory: Trajectory) -> None:
        if trajectory.task_id != self.task.task_id:
            raise ConfigError(
                f"trajectory {trajectory.trajectory_id} is for task {trajectory.task_id!r}, "
                f"this renderer shows {self.task.task_id!r}"
            )
        if trajectory.arm != self.task.arm:
            raise ConfigError(
                f"trajectory moves the {trajectory.arm} arm, task {self.task.task_id} "
                f"uses the {self.task.arm} arm"
            )

    def iter_frames(self, trajectory: Trajectory, *, fps: int = 15):
        """Yield the trajectory's frames one by one, (H, W, 3) uint8 each."""
        self._check(trajectory)
        qs, poses = interpolate(trajectory, frame_times(trajectory.duration, fps))
        for q, pose in zip(qs, poses, strict=True):
            self.set_arm(trajectory.arm, q)
            self.set_item_pose(pose)
            yield self.render()

    def render_frames(self, trajectory: Trajectory, *, fps: int = 15) -> np.ndarray:
        """All frames of ``trajectory`` at ``fps``: (F, H, W, 3) uint8, F from
        :func:`frame_times`."""
        return np.stack(list(self.iter_frames(trajectory, fps=fps)))

    def render_video(
        self, trajectory: Trajectory, path: str | os.PathLike, *, fps: int = 15,
        codec: str = "vp9",
    ) -> RenderInfo:
        """Render ``trajectory`` into a video file (atomically: temp file, then rename)."""
        return write_video(self.iter_frames(trajectory, fps=fps), path, fps=fps, codec=codec,
                           width=self.width, height=self.height)


def make_scene():
    """A ``sapien.Scene`` with rendering, or :class:`RenderingUnavailableError` with the fix."""
    import sapien

    try:
        return sapien.Scene()
    except RuntimeError as exc:
        if "render" in str(exc).lower() or "vulkan" in str(exc).lower():
            raise RenderingUnavailableError(f"{exc}. {INSTALL_HINT}") from exc
        raise


def add_lights(scene) -> None:
    """Ambient light plus a key and a fill directional light, no shadows (cheap on CPU)."""
    scene.set_ambient_light([0.45, 0.45, 0.45])
    scene.add_directional_light([-0.4, -0.3, -1.0], [0.75, 0.75, 0.72], shadow=False)
    scene.add_directional_light([0.5, 0.6, -0.4], [0.25, 0.25, 0.28], shadow=False)


def write_video(
    frames, path: str | os.PathLike, *, fps: int, codec: str = "vp9", width: int, height: int
) -> RenderInfo:
    """Encode an iterable of (H, W, 3) uint8 frames into ``path`` with PyAV.

    ``vp9`` writes WebM, ``h264`` MP4; both yuv420p, which needs even width and height.
    """
    import av

    if codec not in CODECS:
        raise ConfigError(f"codec must be one of {sorted(CODECS)}, got {codec!r}")
    if width % 2 or height % 2:
        raise ConfigError(f"yuv420p video needs even width and height, got {width}x{height}")
    encoder, suffix = CODECS[codec]
    path = Path(path)
    if path.suffix.lower() != suffix:
        raise ConfigError(f"a {codec} video must be written to a '{suffix}' file, got {path.name}")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=suffix)
    os.close(fd)
    count = 0
    try:
        with av.open(tmp, mode="w") as container:
            stream = container.add_stream(encoder, rate=fps)
            stream.width, stream.height, stream.pix_fmt = width, height, "yuv420p"
            if codec == "vp9":
                # Realtime mode: libvpx's default "good" deadline is several times slower.
                stream.options = {"deadline": "realtime", "cpu-used": "8", "crf": "32",
                                  "b": "0", "row-mt": "1"}
            else:
                stream.options = {"preset": "veryfast", "crf": "23"}
            for img in frames:
                if img.shape != (height, width, 3) or img.dtype != np.uint8:
                    raise ConfigError(
                        f"frames must be ({height}, {width}, 3) uint8, got {img.shape} {img.dtype}"
                    )
                frame = av.VideoFrame.from_ndarray(img, format="rgb24")
                container.mux(stream.encode(frame))
                count += 1
            container.mux(stream.encode(None))
        if count == 0:
            raise ConfigError("no frames to write")
        os.chmod(tmp, 0o644)  # mkstemp makes it private; videos are served to browsers
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return RenderInfo(path=path, width=width, height=height, fps=fps, frame_count=count,
                      codec=codec)


_CACHE: OrderedDict[tuple, CheckoutRenderer] = OrderedDict()
_CACHE_SIZE = 2


def get_renderer(
    task: Task, *, width: int = 320, height: int = 240, decimate: bool = True,
    camera: CameraSpec = DEFAULT_CAMERA,
) -> CheckoutRenderer:
    """A cached :class:`CheckoutRenderer` (the last few built in this process are kept)."""
    key = (task, width, height, decimate, camera)
    r = _CACHE.get(key)
    if r is None:
        r = CheckoutRenderer(task, width=width, height=height, decimate=decimate, camera=camera)
        _CACHE[key] = r
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    else:
        _CACHE.move_to_end(key)
    return r


def render_frames(
    task: Task, trajectory: Trajectory, *, fps: int = 15, width: int = 320, height: int = 240,
    decimate: bool = True, camera: CameraSpec = DEFAULT_CAMERA,
) -> np.ndarray:
    """Frames of ``trajectory`` through a cached renderer of ``task``."""
    r = get_renderer(task, width=width, height=height, decimate=decimate, camera=camera)
    return r.render_frames(trajectory, fps=fps)


def render_video(
    task: Task, trajectory: Trajectory, path: str | os.PathLike, *, fps: int = 15,
    codec: str = "vp9", width: int = 320, height: int = 240, decimate: bool = True,
    camera: CameraSpec = DEFAULT_CAMERA,
) -> RenderInfo:
    """A video of ``trajectory`` through a cached renderer of ``task``."""
    r = get_renderer(task, width=width, height=height, decimate=decimate, camera=camera)
    return r.render_video(trajectory, path, fps=fps, codec=codec)


__all__ = [
    "CODECS",
    "DEFAULT_CAMERA",
    "FLOOR_Z",
    "COUNTER_RGB",
    "PERSON_RGB",
    "INSTALL_HINT",
    "CameraSpec",
    "CheckoutRenderer",
    "RenderInfo",
    "add_lights",
    "frame_times",
    "get_renderer",
    "interpolate",
    "make_scene",
    "render_frames",
    "render_video",
    "write_video",
]
