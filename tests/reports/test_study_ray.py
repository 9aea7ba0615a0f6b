"""Studies past one process: on a real two-node Ray cluster, through a worker killed mid-study,
and after the whole run is killed (resume). Each gives the rows of the same study run in this
process, for the same seeds."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from coactive.datasets.io import part_files
from coactive.reports.study import load_config, read_rounds, run_study
from tests.ray_cluster import REPO

pytestmark = pytest.mark.ray

COACTIVE = str(Path(sys.executable).with_name("coactive"))
OVER = dict(algorithms=("tpp", "mmp-online", "geometric"), seeds=3, rounds=12, noises=(0.2,),
            mmp_c_grid=(0.1, 1.0))


def _args(dataset, run, **extra):
    args = ["study", "--dataset", str(dataset), "--out", str(run), "--preset", "table1",
            "--algorithms", ",".join(OVER["algorithms"]), "--seeds", str(OVER["seeds"]),
            "--rounds", str(OVER["rounds"]), "--noise", "0.2", "--no-record"]
    for k, v in extra.items():
        args += [f"--{k.replace('_', '-')}", str(v)]
    return args


@pytest.fixture(scope="module")
def reference(tiny_dataset, tmp_path_factory):
    run = tmp_path_factory.mktemp("ref") / "run"
    run_study(load_config("table1", overrides=OVER), tiny_dataset, run, workers=-1,
              record=False)
    return read_rounds(run).reset_index(drop=True)


def _same(run, reference):
    pd.testing.assert_frame_equal(read_rounds(run).reset_index(drop=True), reference)


def test_a_two_node_cluster_gives_the_local_rows(reference, tiny_dataset, cluster, tmp_path):
    address, env = cluster
    # the study's config file holds the C grid (it has no flag)
    cfg = tmp_path / "grid.toml"
    cfg.write_text("mmp_c_grid = [0.1, 1.0]\n")
    res = subprocess.run([COACTIVE, *_args(tiny_dataset, tmp_path / "run", ray_address=address,
                                           config=cfg, batch_size=2)],
                         env=env, cwd=REPO, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-3000:]
    _same(tmp_path / "run", reference)


def _descendants(pid: int) -> list[int]:
    """Every process under ``pid`` (from /proc), so that only this test's Ray is touched."""
    children: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue
        children.setdefault(ppid, []).append(int(d.name))
    out, todo = [], [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def _start(dataset, run, tmp_path, **extra):
    cfg = tmp_path / "grid.toml"
    cfg.write_text("mmp_c_grid = [0.1, 1.0]\n")
    return subprocess.Popen([COACTIVE, *_args(dataset, run, config=cfg, **extra)], cwd=REPO,
                            start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)


def test_a_worker_killed_mid_study_is_retried(reference, tiny_dataset, tmp_path):
    run = tmp_path / "run"
    proc = _start(tiny_dataset, run, tmp_path, workers=2, batch_size=1)
    killed = None
    try:
        deadline = time.monotonic() + 240
        while killed is None and time.monotonic() < deadline and proc.poll() is None:
            for pid in _descendants(proc.pid):
                if "ray::run_batch" in _cmdline(pid):  # a worker busy with a batch of cells
                    os.kill(pid, signal.SIGKILL)
                    killed = pid
                    break
            time.sleep(0.05)
        assert killed is not None, "no Ray worker was seen running cells"
        _, err = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 0, err[-3000:]
    _same(run, reference)


def test_a_killed_run_resumes_without_redoing_finished_cells(reference, tiny_dataset, tmp_path):
    run = tmp_path / "run"
    proc = _start(tiny_dataset, run, tmp_path, workers=1, batch_size=1)
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline:
            done = part_files(run / "cells") + part_files(run / "mmp-grid" / "C=0.1" / "cells")
            if len(done) >= 3:
                break
            assert proc.poll() is None, "the study ended before it could be killed"
            time.sleep(0.05)
        else:
            pytest.fail("no cells finished within 240 s")
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the study and its Ray, mid-run
        proc.wait()
    cfg = load_config("table1", overrides=OVER)
    res = run_study(cfg, tiny_dataset, run, workers=-1, record=False)
    assert 0 < res.cells_run < res.cells_total  # the finished ones were kept
    _same(run, reference)
