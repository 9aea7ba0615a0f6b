"""The ``coactive generate`` pipeline on Ray: determinism, resume, retries, real clusters.

The candidates come from the project's real planner and features (tiny sizes); only the test
of the CLI's failure exit uses the hand-made stand-ins of :mod:`tests.datasets.fakes`.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest

from coactive.datasets import Dataset
from coactive.datasets.build import FAIL_ENV, generate
from coactive.datasets.schemas import table_to_phi
from coactive.errors import DatasetError

REPO = Path(__file__).resolve().parents[2]
TASKS = ["m01-cereal", "e01-eggs", "h01-knife"]
N = 3
SAMPLER = "coactive.simulation.planner:sample_candidates"
SLOW_SAMPLER = "tests.datasets.fakes:slow_sample_candidates"
FEATURIZER = "coactive.simulation.features:featurize"
KW = dict(tasks=TASKS, per_task=N, seed=7, progress=False, sampler=SAMPLER, featurizer=FEATURIZER)
COACTIVE_BIN = str(Path(sys.executable).with_name("coactive"))

pytestmark = [pytest.mark.ray, pytest.mark.sim]


def _without_timings(meta: str) -> str:
    # wall-clock measurements (planning time) are diagnostics that differ run to run
    return json.dumps(
        {k: v for k, v in json.loads(meta).items() if not k.endswith("time_s")}, sort_keys=True
    )


def content(path: Path) -> dict[str, pa.Table]:
    """Every per-task table of a dataset, sorted, without file-level metadata or timings."""
    ds = Dataset(path)
    out = {}
    for table in ("trajectories", "features"):
        t = ds.read_table(table).sort_by("trajectory_id").replace_schema_metadata(None)
        if table == "trajectories":
            meta = pa.array([_without_timings(m) for m in t.column("meta").to_pylist()])
            t = t.set_column(t.schema.get_field_index("meta"), "meta", meta)
        out[table] = t
    return out


# coal's distance queries warm-start from the previous query in a process, so features agree
# across worker histories to ~1e-11, not bit for bit; the trajectories agree exactly.
PHI_ATOL = 1e-9


def assert_same(a: Path, b: Path) -> None:
    ca, cb = content(a), content(b)
    for table in ca:
        ta, tb = ca[table], cb[table]
        assert ta.num_rows == len(TASKS) * N
        if table == "features":
            assert ta.select(["trajectory_id", "task_id"]).equals(
                tb.select(["trajectory_id", "task_id"])
            )
            _, pa_ = table_to_phi(ta)
            _, pb_ = table_to_phi(tb)
            err = float(np.abs(pa_ - pb_).max())
            assert err <= PHI_ATOL, f"features differ by {err:.3g} between {a} and {b}"
        elif not ta.equals(tb):
            diff = [c for c in ta.column_names if not ta.column(c).equals(tb.column(c))]
            pytest.fail(f"{table} differs between {a} and {b} in columns {diff}")


@pytest.fixture(scope="module")
def local_ray():
    import ray

    from coactive.parallel import start_ray

    assert start_ray(2, None)
    assert ray.nodes()[0]["NodeManagerAddress"] == "127.0.0.1"  # loopback only
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def reference(local_ray, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ref") / "ds"
    report = generate(out, **KW)
    assert report.ok and report.done == tuple(TASKS) and report.skipped == ()
    return out


def test_generate_builds_readable_candidate_sets(reference):
    ds = Dataset(reference)
    assert ds.task_ids() == TASKS and not ds.has_variants()
    for cs in ds.candidate_sets(with_trajectories=True):
        assert cs.n == N and len(set(cs.trajectory_ids)) == N
        assert all(i.startswith(f"{cs.task_id}/") for i in cs.trajectory_ids)
    status = ds.task_status()
    assert all(status[t]["status"] == "done" and status[t]["n_candidates"] == N for t in TASKS)
    assert ds.generation == {"seed": 7, "per_task": N, "sampler": SAMPLER, "featurizer": FEATURIZER}


def test_same_seed_same_dataset_and_resume_skips(reference, tmp_path):
    out = tmp_path / "again"
    first = generate(out, **KW)
    assert first.done == tuple(TASKS)
    assert_same(reference, out)
    mtimes = {p: p.stat().st_mtime_ns for p in (out / "features").iterdir()}
    second = generate(out, **KW)
    assert second.done == () and second.skipped == tuple(TASKS)
    assert {p: p.stat().st_mtime_ns for p in (out / "features").iterdir()} == mtimes
    # a task whose files went missing is rebuilt, even though the manifest says done
    (out / "features" / "part-e01-eggs.parquet").unlink()
    third = generate(out, **KW)
    assert third.done == ("e01-eggs",) and set(third.skipped) == {"m01-cereal", "h01-knife"}
    assert_same(reference, out)


def test_different_seed_differs_and_refuses_to_mix(reference, tmp_path):
    other = generate(tmp_path / "s8", **{**KW, "seed": 8})
    assert other.ok
    a = content(reference)["trajectories"].column("waypoints")
    b = content(tmp_path / "s8")["trajectories"].column("waypoints")
    assert not a.equals(b)
    with pytest.raises(DatasetError, match="seed=7"):
        generate(reference, **{**KW, "seed": 8})
    with pytest.raises(DatasetError, match="per_task"):
        generate(reference, **{**KW, "per_task": N + 1})
    with pytest.raises(DatasetError, match="sampler"):
        generate(reference, **{**KW, "sampler": "tests.datasets.fakes:sample_candidates"})


def test_failing_task_is_retried_then_reported_by_name(reference, tmp_path, monkeypatch):
    out = tmp_path / "fail"
    # e01-eggs fails on every attempt; h01-knife only on its first (then the retry succeeds)
    monkeypatch.setenv(FAIL_ENV, "e01-eggs:always,h01-knife:once")
    report = generate(out, **KW, max_retries=1)
    assert not report.ok
    assert list(report.failed) == ["e01-eggs"] and "injected failure" in report.failed["e01-eggs"]
    assert report.done == ("m01-cereal", "h01-knife")
    assert (out / ".failed-once-h01-knife").exists()  # it did fail once
    assert "FAILED e01-eggs" in report.summary()
    assert Dataset(out).task_ids() == ["m01-cereal", "h01-knife"]
    monkeypatch.delenv(FAIL_ENV)
    again = generate(out, **KW)
    assert again.done == ("e01-eggs",) and again.ok
    assert_same(reference, out)


def test_cli_exit_code_and_summary_on_failure(local_ray, tmp_path, monkeypatch, capsys):
    from coactive.cli import main

    monkeypatch.setenv(FAIL_ENV, "m01-cereal:always")
    rc = main(
        [
            "generate",
            "--out",
            str(tmp_path / "c"),
            "--tasks",
            "m01-cereal,e01-eggs",
            "--per-task",
            "2",
            "--retries",
            "0",
            "--no-progress",
            "--sampler",
            "tests.datasets.fakes:sample_candidates",
            "--featurizer",
            "tests.datasets.fakes:featurize",
        ]
    )
    out, err = capsys.readouterr()
    assert rc == 1
    assert "FAILED m01-cereal" in out and "1 tasks built" in out
    assert "1 task(s) failed: m01-cereal" in err


def test_killed_run_resumes_to_the_same_dataset(reference, tmp_path):
    out = tmp_path / "killed"
    cmd = [
        COACTIVE_BIN,
        "generate",
        "--out",
        str(out),
        "--tasks",
        ",".join(TASKS),
        "--per-task",
        str(N),
        "--seed",
        "7",
        "--workers",
        "1",
        "--no-progress",
        "--sampler",
        SLOW_SAMPLER,
        "--featurizer",
        FEATURIZER,
    ]
    # its own session, so the kill takes Ray's processes with it
    proc = subprocess.Popen(
        cmd, cwd=REPO, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    try:
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline:
            mf = out / "dataset.json"
            if mf.exists():
                done = [
                    t
                    for t, e in json.loads(mf.read_text()).get("tasks", {}).items()
                    if e.get("status") == "done"
                ]
                if done:
                    break
            if proc.poll() is not None:
                pytest.fail(f"generate ended (rc {proc.returncode}) before it could be killed")
            time.sleep(0.05)
        else:
            pytest.fail("no task finished within 180 s")
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    assert len(done) < len(TASKS), "the run finished before the kill; nothing was tested"
    report = generate(out, **{**KW, "sampler": SLOW_SAMPLER})
    assert set(report.skipped) >= set(done) and report.ok
    assert_same(reference, out)


# A real two-node cluster on loopback (the `cluster` fixture of tests/conftest.py) ---------


def test_cluster_run_gives_the_local_dataset(reference, cluster, tmp_path):
    address, env = cluster
    out = tmp_path / "cluster"
    # joined the way coactive joins (a plain ray.init would swap 127.0.0.1 for the machine's
    # routable address, where this cluster does not listen)
    probe = (
        f"import ray; from coactive.parallel import start_ray; start_ray(None, {address!r}); "
        "print(len([n for n in ray.nodes() if n['Alive']]))"
    )
    nodes = subprocess.run(
        [sys.executable, "-c", probe],
        env=env,
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert nodes.stdout.strip().splitlines()[-1] == "2", nodes.stderr[-2000:]
    proc = subprocess.run(
        [
            COACTIVE_BIN,
            "generate",
            "--out",
            str(out),
            "--tasks",
            ",".join(TASKS),
            "--per-task",
            str(N),
            "--seed",
            "7",
            "--ray-address",
            address,
            "--no-progress",
            "--sampler",
            SAMPLER,
            "--featurizer",
            FEATURIZER,
        ],
        env=env,
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    assert_same(reference, out)


@pytest.mark.render
def test_render_adds_videos_to_an_existing_dataset(local_ray, tmp_path):
    import av

    out = tmp_path / "r"
    kw = dict(tasks=["m01-cereal"], per_task=2, seed=7, progress=False, width=160, height=120)
    plain = generate(out, **kw)
    assert plain.ok and not (out / "videos").exists()
    # asking for renders rebuilds the task with them (same seed: same trajectories)
    before = content(out)["trajectories"]
    rendered = generate(out, **kw, render=True)
    assert rendered.done == ("m01-cereal",), rendered.summary()
    ds = Dataset(out)
    assert content(out)["trajectories"].equals(before)
    renders = ds.read_renders().to_pylist()
    ids = ds.candidate_set("m01-cereal").trajectory_ids
    assert [r["trajectory_id"] for r in renders] == list(ids)
    for r in renders:
        path = ds.resolve_media(r["video_path"])
        assert path.is_file() and r["video_path"].startswith("videos/m01-cereal/")
        with av.open(str(path)) as f:
            stream = f.streams.video[0]
            frames = sum(1 for _ in f.decode(stream))
            assert (stream.width, stream.height) == (r["width"], r["height"]) == (160, 120)
        assert frames == r["frame_count"] > 1
    assert ds.task_status()["m01-cereal"]["rendered"] is True
    assert generate(out, **kw, render=True).skipped == ("m01-cereal",)


def test_all_tasks_includes_variants(local_ray, tmp_path):
    from coactive.simulation.catalogue import catalogue

    report = generate(
        tmp_path / "all",
        tasks="all",
        per_task=1,
        seed=1,
        progress=False,
        sampler="tests.datasets.fakes:sample_candidates",
        featurizer="tests.datasets.fakes:featurize",
    )
    assert report.ok
    ds = Dataset(tmp_path / "all")
    assert ds.task_ids() == [t.task_id for t in catalogue(include_variants=True)]
    assert ds.has_variants() and len(ds.task_ids()) == 64
