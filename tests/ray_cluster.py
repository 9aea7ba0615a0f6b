"""A real two-node Ray cluster on loopback, for the tests that join one with ``--ray-address``.

Run as a script (``python -m tests.ray_cluster``) it starts a head node and one worker node,
each with one CPU and its own raylet, object store and worker processes, with Ray's
``ray.cluster_utils.Cluster`` (the multi-node set-up Ray tests itself with), prints the
cluster's address on one line, and shuts both nodes down when its standard input closes.

Both nodes stay on 127.0.0.1 and nothing reaches further (``tests/test_network.py`` checks it):
``ray start`` cannot do that here -- a worker node started by it insists on discovering the
machine's routable address (a UDP "connect" to 8.8.8.8), which :mod:`coactive.parallel`'s
loopback switch would forbid outright -- while the nodes this script starts are told to keep
127.0.0.1. Their processes get :data:`coactive.parallel.RAY_PROCESS_ENV`, as coactive's own
local instances do.

:func:`start_cluster` runs the script in its own process session and returns once the cluster
is up; :func:`stop_cluster` closes its input and, failing a clean exit, kills the session (never
``ray stop``, which would stop every other Ray instance on this machine).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def cluster_env(base: dict[str, str] | None = None) -> dict[str, str]:
    """The environment of the cluster's processes and of the drivers that join it."""
    from coactive.parallel import RAY_PROCESS_ENV

    env = dict(os.environ if base is None else base)
    env.update(RAY_PROCESS_ENV)
    env["RAY_AUTH_MODE"] = "token"  # a joining process must present the cluster's token
    env.pop("RAY_ADDRESS", None)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO), env.get("PYTHONPATH")) if p)
    return env


def start_cluster(
    env: dict[str, str] | None = None, *, timeout: float = 180.0, wrapper: list[str] | None = None
) -> tuple[subprocess.Popen, str]:
    """Start the cluster script (optionally under ``wrapper``, e.g. strace) and wait for its
    address. Returns (process, "127.0.0.1:PORT")."""
    env = cluster_env() if env is None else env
    cmd = [*(wrapper or []), sys.executable, "-m", "tests.ray_cluster"]
    proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    deadline = time.monotonic() + timeout
    assert proc.stdout is not None
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if line.startswith("ADDRESS "):
            return proc, line.split()[1]
        if not line and proc.poll() is not None:
            err = proc.stderr.read() if proc.stderr else ""
            raise RuntimeError(f"the test cluster did not start (rc {proc.returncode}):\n"
                               f"{err[-3000:]}")
    stop_cluster(proc)
    raise RuntimeError(f"the test cluster did not start within {timeout:.0f} s")


def stop_cluster(proc: subprocess.Popen, timeout: float = 60.0) -> None:
    """Shut the cluster down: close its input, wait, then kill its whole session."""
    try:
        if proc.stdin:
            proc.stdin.close()
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        pass
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            break
        time.sleep(1.0)
    proc.wait()


def main() -> int:
    from coactive.parallel import _loopback_only

    with _loopback_only():  # nodes keep 127.0.0.1 (module docstring)
        from ray.cluster_utils import Cluster

        cluster = Cluster(initialize_head=True, head_node_args={
            "num_cpus": 1, "node_ip_address": "127.0.0.1", "include_dashboard": False})
        cluster.add_node(num_cpus=1, node_ip_address="127.0.0.1")
        cluster.wait_for_nodes()
    print(f"ADDRESS {cluster.address}", flush=True)
    sys.stdin.read()  # until the test closes our input
    cluster.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
