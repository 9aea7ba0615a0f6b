"""The labelling service under load: 32 labellers rating at once against a real server.

Each simulated labeller is an HTTP/1.1 keep-alive connection that asks ``GET /api/next`` and
then ``POST /api/ratings``, over and over. Reported: durable ratings per second (a 201 is only
sent once the rating is fsynced) and the median and 99th-percentile latency of the POSTs.
Targets: >= 500 durable ratings/s and p99 <= 50 ms. The baseline, on the same server and
connections moments before, is ``GET /api/me`` (authenticated, no storage): the ratio says what
durability costs on top of a bare round trip.

:func:`run_load` is also what ``tests/labeling/service/test_load.py`` drives, in reduced size.
"""

from __future__ import annotations

import asyncio
import gc
import json
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from coactive.reports.bench import BenchResult

__all__ = ["LoadResult", "run", "run_load"]


@dataclass
class LoadResult:
    """What a load run saw from the client side."""

    acked: dict[str, tuple[str, str]] = field(default_factory=dict)
    """label_id -> (labeller, trajectory_id) of every 201."""
    latencies_s: list[float] = field(default_factory=list)
    """Latency of each acknowledged POST."""
    errors: list[str] = field(default_factory=list)
    """Non-201 answers and broken connections (expected only when the server is killed)."""
    wall_s: float = 0.0
    exhausted: int = 0
    """Labellers who got a 204 (nothing left) before their quota."""

    @property
    def throughput(self) -> float:
        return len(self.acked) / self.wall_s if self.wall_s else 0.0

    def quantile(self, q: float) -> float:
        xs = sorted(self.latencies_s)
        return xs[min(len(xs) - 1, int(q * len(xs)))] if xs else float("nan")

    def summary(self) -> str:
        return (f"{len(self.acked)} ratings in {self.wall_s:.2f} s: {self.throughput:.0f} "
                f"durable ratings/s, POST latency median {1e3 * self.quantile(0.5):.1f} ms, "
                f"p99 {1e3 * self.quantile(0.99):.1f} ms, {len(self.errors)} errors")


class _Conn:
    """A minimal HTTP/1.1 keep-alive client (the client must cost less than the server)."""

    def __init__(self, host: str, port: int, token: str):
        self.host, self.port = host, port
        self.auth = f"Bearer {token}"
        self.reader: asyncio.StreamReader | None = None
        self.writer: asyncio.StreamWriter | None = None

    async def open(self) -> None:
        self.reader, self.writer = await asyncio.open_connection(self.host, self.port)

    async def request(self, method: str, path: str, body: dict | None = None) -> tuple[int, bytes]:
        assert self.reader is not None and self.writer is not None
        data = b"" if body is None else json.dumps(body).encode()
        head = (f"{method} {path} HTTP/1.1\r\nHost: {self.host}\r\nAuthorization: {self.auth}\r\n"
                f"Content-Length: {len(data)}\r\n")
        if body is not None:
            head += "Content-Type: application/json\r\n"
        self.writer.write(head.encode() + b"\r\n" + data)
        status_line = await self.reader.readline()
        if not status_line:
            raise ConnectionError("server closed the connection")
        status = int(status_line.split()[1])
        length = 0
        while True:
            line = await self.reader.readline()
            if line in (b"\r\n", b""):
                break
            k, _, v = line.partition(b":")
            if k.strip().lower() == b"content-length":
                length = int(v.strip())
        payload = await self.reader.readexactly(length) if length else b""
        return status, payload

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


async def _labeller(url_host: str, port: int, name: str, token: str, n: int, res: LoadResult,
                    stop: asyncio.Event) -> None:
    conn = _Conn(url_host, port, token)
    try:
        await conn.open()
        for _ in range(n):
            if stop.is_set():
                return
            status, payload = await conn.request("GET", "/api/next?mode=likert")
            if status == 204:
                res.exhausted += 1
                return
            if status != 200:
                res.errors.append(f"next {status} {payload[:200]!r}")
                return
            tid = json.loads(payload)["trajectory_id"]
            rating = 1 + (hash((name, tid)) % 5)
            t0 = time.perf_counter()
            status, payload = await conn.request("POST", "/api/ratings",
                                                 {"trajectory_id": tid, "rating": rating})
            dt = time.perf_counter() - t0
            if status != 201:
                res.errors.append(f"rating {status} {payload[:200]!r}")
                continue
            out = json.loads(payload)
            res.acked[out["label_id"]] = (name, tid)
            res.latencies_s.append(dt)
    except (ConnectionError, OSError, asyncio.IncompleteReadError, ValueError, IndexError) as exc:
        res.errors.append(f"{name}: {type(exc).__name__}: {exc}")
    finally:
        conn.close()


async def _baseline(host: str, port: int, tokens: dict[str, str], n: int) -> float:
    """Requests/s of ``GET /api/me`` over the same kind of connections."""
    async def one(token: str) -> None:
        c = _Conn(host, port, token)
        await c.open()
        for _ in range(n):
            await c.request("GET", "/api/me")
        c.close()

    t0 = time.perf_counter()
    await asyncio.gather(*(one(t) for t in tokens.values()))
    return len(tokens) * n / (time.perf_counter() - t0)


def run_load(url: str, tokens: dict[str, str], per_labeller: int, *,
             stop_after_acks: int | None = None, on_stop=None) -> LoadResult:
    """All labellers in ``tokens`` rate ``per_labeller`` trajectories each, concurrently.
    With ``stop_after_acks``, ``on_stop()`` is called (for example to SIGKILL the server) once
    that many ratings are acknowledged, and the clients stop when their connections break."""
    host, port = url.removeprefix("http://").rstrip("/").split(":")
    res = LoadResult()

    async def main() -> None:
        stop = asyncio.Event()
        tasks = [asyncio.create_task(_labeller(host, int(port), n, t, per_labeller, res, stop))
                 for n, t in tokens.items()]
        if stop_after_acks is not None:
            while len(res.acked) < stop_after_acks and not all(t.done() for t in tasks):
                await asyncio.sleep(0.002)
            if on_stop is not None:
                await asyncio.get_running_loop().run_in_executor(None, on_stop)
            stop.set()
        await asyncio.gather(*tasks)

    # The client's own garbage-collector pauses would show up as server latency.
    gc.collect()
    gc.disable()
    try:
        t0 = time.perf_counter()
        asyncio.run(main())
        res.wall_s = time.perf_counter() - t0
    finally:
        gc.enable()
    return res


def make_load_dataset(root: Path, n_labellers: int,
                      per_task: int = 200) -> tuple[Path, dict[str, str]]:
    """Every base catalogue task with ``per_task`` trajectories sharing one tiny video, plus
    ``n_labellers`` labellers."""
    from coactive.datasets.dataset import Dataset
    from coactive.labeling.service.auth import add_labeller
    from coactive.simulation.catalogue import catalogue

    ds = Dataset.create(root)
    (root / "videos").mkdir(exist_ok=True)
    (root / "videos" / "clip.webm").write_bytes(b"\x1a\x45\xdf\xa3")  # not played here
    for task in catalogue():
        rows = [{"trajectory_id": f"{task.task_id}-t{i:04d}", "task_id": task.task_id,
                 "video_path": "videos/clip.webm", "width": 64, "height": 48, "fps": 10.0,
                 "frame_count": 20, "codec": "vp9"} for i in range(per_task)]
        ds.write_renders(task.task_id, rows)
    tokens = {f"lab{i:02d}": add_labeller(root, f"lab{i:02d}") for i in range(n_labellers)}
    return root, tokens


def run() -> list[BenchResult]:
    import httpx

    from coactive.datasets.dataset import Dataset
    from tests.labeling.service._util import ServerProcess

    with tempfile.TemporaryDirectory() as tmp:
        root, tokens = make_load_dataset(Path(tmp) / "ds", 32)
        with ServerProcess(root, "--ratings-per-trajectory", "3") as server:
            host, port = server.url.removeprefix("http://").split(":")
            base = asyncio.run(_baseline(host, int(port), tokens, 60))
            res = run_load(server.url, tokens, per_labeller=200)
            assert httpx.get(server.url + "/openapi.json").status_code == 200
        stored = Dataset(root).read_labels().column("label_id").to_pylist()
    lost = len(set(res.acked) - set(stored))
    dup = len(stored) - len(set(stored))
    p50, p99 = res.quantile(0.5) * 1e3, res.quantile(0.99) * 1e3
    note = f"{len(res.acked)} ratings, 32 labellers, lost {lost}, duplicated {dup}"
    return [
        BenchResult("durable ratings/s", res.throughput, "ratings/s",
                    baseline_name="GET /api/me", baseline_value=base,
                    ratio=res.throughput / base, target=">= 500 ratings/s",
                    met=res.throughput >= 500 and lost == 0 and dup == 0, note=note),
        BenchResult("POST /api/ratings median latency", p50, "ms", target="", met=None),
        BenchResult("POST /api/ratings p99 latency", p99, "ms", target="<= 50 ms", met=p99 <= 50),
    ]


if __name__ == "__main__":
    for r in run():
        print(r)
