"""Helpers for the labelling-service tests: tiny datasets with real webm videos, and a real
server process on a free loopback port."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import numpy as np

from coactive.datasets.dataset import Dataset
from coactive.simulation.catalogue import catalogue

REPO = Path(__file__).resolve().parents[3]


def make_webm(path: Path, frames: int = 20, fps: int = 10, width: int = 64,
              height: int = 48) -> Path:
    """A small VP9 webm: a white bar sweeping across a dark background."""
    import av

    path.parent.mkdir(parents=True, exist_ok=True)
    with av.open(str(path), "w", format="webm") as c:
        s = c.add_stream("libvpx-vp9", rate=fps)
        s.width, s.height, s.pix_fmt = width, height, "yuv420p"
        for i in range(frames):
            img = np.full((height, width, 3), 30, np.uint8)
            x = int(i * (width - 8) / max(frames - 1, 1))
            img[:, x:x + 8] = 255
            for p in s.encode(av.VideoFrame.from_ndarray(img, format="rgb24")):
                c.mux(p)
        for p in s.encode():
            c.mux(p)
    return path


def build_dataset(root: Path, n_tasks: int = 3, per_task: int = 4, *,
                  distinct_videos: bool = True) -> tuple[Path, dict[str, list[str]]]:
    """A dataset with renders only: ``n_tasks`` catalogue tasks x ``per_task`` trajectories.
    Returns (dir, {task_id: [trajectory ids in planner order]})."""
    ds = Dataset.create(root)
    tasks = [t.task_id for t in catalogue()[:n_tasks]]
    shared = None if distinct_videos else make_webm(root / "videos" / "shared.webm")
    out: dict[str, list[str]] = {}
    for task in tasks:
        rows = []
        for i in range(per_task):
            tid = f"{task}-t{i:03d}"
            rel = f"videos/{task}/{i}.webm"
            if shared is None:
                make_webm(root / rel)
            else:
                rel = "videos/shared.webm"
            rows.append({"trajectory_id": tid, "task_id": task, "video_path": rel,
                         "width": 64, "height": 48, "fps": 10.0, "frame_count": 20,
                         "codec": "vp9"})
        ds.write_renders(task, rows)
        out[task] = [r["trajectory_id"] for r in rows]
    return root, out


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class ServerProcess:
    """``python -m coactive.labeling.service_cli label serve`` on 127.0.0.1, in its own process."""

    def __init__(self, dataset: Path, *args: str, port: int | None = None):
        self.dataset = dataset
        self.args = list(args)
        self.port = port or free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.proc: subprocess.Popen | None = None
        self.log = dataset / f"server-{self.port}.log"

    def start(self, timeout: float = 30.0) -> ServerProcess:
        # No unannounced repeats unless a test asks for them: most tests count ratings exactly.
        repeats = [] if "--repeat-fraction" in self.args else ["--repeat-fraction", "0"]
        cmd = [sys.executable, "-m", "coactive.labeling.service_cli", "label", "serve",
               "--dataset", str(self.dataset), "--port", str(self.port), *repeats, *self.args]
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        self._logfh = open(self.log, "ab")  # noqa: SIM115
        self.proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=self._logfh,
                                     stderr=subprocess.STDOUT)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"server exited with {self.proc.returncode}: "
                                   f"{self.log.read_text()[-3000:]}")
            try:
                if httpx.get(self.url + "/openapi.json", timeout=1.0).status_code == 200:
                    return self
            except httpx.HTTPError:
                pass
            time.sleep(0.1)
        self.kill()
        raise RuntimeError(f"server did not come up: {self.log.read_text()[-3000:]}")

    def stop(self, timeout: float = 30.0) -> int:
        """SIGTERM (uvicorn shuts down cleanly, the store flushes) and wait."""
        assert self.proc is not None
        self.proc.send_signal(signal.SIGTERM)
        rc = self.proc.wait(timeout)
        self._logfh.close()
        return rc

    def kill(self) -> None:
        """SIGKILL: no clean-up at all."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
            self.proc.wait(10)
        self._logfh.close()

    def __enter__(self) -> ServerProcess:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.stop()


def build_scene_dataset(root: Path, task_ids: tuple[str, ...] = ("h01-knife",), per_task: int = 2,
                        seed: int = 7) -> tuple[Path, dict[str, list[str]]]:
    """A dataset with real planned trajectories (OMPL, as ``coactive generate`` plans them)
    and a small webm per trajectory: what the 3D scene reads. Returns (dir, {task_id: ids})."""
    from coactive.simulation.catalogue import get_task
    from coactive.simulation.planner import sample_candidates

    ds = Dataset.create(root)
    out: dict[str, list[str]] = {}
    for task_id in task_ids:
        trajs = sample_candidates(get_task(task_id), per_task, seed)
        ds.write_trajectories(task_id, trajs)
        rows = []
        for i, t in enumerate(trajs):
            rel = f"videos/{task_id}/{i}.webm"
            make_webm(root / rel)
            rows.append({"trajectory_id": t.trajectory_id, "task_id": task_id, "video_path": rel,
                         "width": 64, "height": 48, "fps": 10.0, "frame_count": 20,
                         "codec": "vp9"})
        ds.write_renders(task_id, rows)
        out[task_id] = [t.trajectory_id for t in trajs]
    return root, out
