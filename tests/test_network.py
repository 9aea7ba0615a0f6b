"""Nothing coactive runs tries to reach an address other than loopback.

Each step runs under ``strace -f -e trace=connect,execve`` (Debian's strace; ``make`` installs it
with the other system packages), which records every ``connect()`` of the command and of every
process it starts, Ray's included: ``coactive generate`` on a tiny task, a small ``coactive
study`` on a local Ray instance, and the two-node cluster of :mod:`tests.ray_cluster` with a
``coactive generate --ray-address`` joining it. Any connect to an IPv4 or IPv6 address outside
127.0.0.0/8 and ::1 fails the test, naming the address and the command of the process that
tried (matched through its ``execve``). UDP "connects" count too: they send nothing, but they are
how Ray discovers a routable address, which is what must not happen.
"""

from __future__ import annotations

import ipaddress
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from tests.ray_cluster import REPO, cluster_env, start_cluster, stop_cluster

pytestmark = [pytest.mark.ray, pytest.mark.sim]

_CONNECT = re.compile(r"^(\d+)\s+connect\(\d+, \{sa_family=(AF_INET6?),(.*?)\}, \d+\)")
_EXECVE = re.compile(r'^(\d+)\s+execve\("([^"]*)", \[(.*?)\]')
_V4 = re.compile(r'sin_addr=inet_addr\("([^"]+)"\)')
_V6 = re.compile(r'inet_pton\(AF_INET6, "([^"]+)"')


def _strace() -> list[str]:
    exe = shutil.which("strace")
    if exe is None:
        pytest.fail("strace is missing: `make test` installs it (scripts/setup-system.sh)")
    return [exe, "-f", "-qq", "-s", "256", "-e", "trace=connect,execve"]


def is_loopback(address: str) -> bool:
    ip = ipaddress.ip_address(address)
    mapped = getattr(ip, "ipv4_mapped", None)
    return ip.is_loopback or (mapped is not None and mapped.is_loopback)


def off_machine_connects(trace: Path) -> list[str]:
    """Lines of an strace log whose connect() names a non-loopback address, each with the
    command line of the process that made it."""
    commands: dict[str, str] = {}
    bad = []
    for line in trace.read_text(errors="replace").splitlines():
        if m := _EXECVE.match(line):
            commands[m.group(1)] = " ".join(a.strip('"') for a in m.group(3).split(", "))[:200]
            continue
        m = _CONNECT.match(line)
        if not m:
            continue
        pid, family, rest = m.groups()
        found = (_V4 if family == "AF_INET" else _V6).search(rest)
        if found and not is_loopback(found.group(1)):
            bad.append(f"{found.group(1)} from pid {pid} ({commands.get(pid, '?')}): {line}")
    return bad


def test_the_parser_flags_what_it_must():
    """The checker itself: loopback passes, the addresses Ray used to reach fail."""
    assert is_loopback("127.0.0.1") and is_loopback("127.0.0.2") and is_loopback("::1")
    assert is_loopback("::ffff:127.0.0.1")
    for addr in ("169.254.169.254", "8.8.8.8", "10.255.255.53", "192.0.2.2", "::ffff:192.0.2.2"):
        assert not is_loopback(addr), addr


def _run(cmd: list[str], trace: Path, env: dict[str, str], timeout: float = 300) -> None:
    res = subprocess.run([*_strace(), "-o", str(trace), *cmd], cwd=REPO, env=env,
                         capture_output=True, text=True, timeout=timeout)
    assert res.returncode == 0, f"{cmd}: {res.stdout[-1500:]}{res.stderr[-3000:]}"


def test_generate_study_and_a_cluster_stay_on_loopback(tmp_path):
    coactive = str(Path(shutil.which("coactive") or REPO / ".venv/bin/coactive"))
    env = cluster_env()
    for k in list(env):  # as a user's shell would have it: nothing of ours preset
        if k.startswith("RAY_") or k.lower().endswith("_proxy"):
            del env[k]
    ds, traces = tmp_path / "ds", []

    traces.append(tmp_path / "generate.trace")
    _run([coactive, "generate", "--out", str(ds), "--tasks", "m01-cereal", "--per-task", "2",
          "--no-progress"], traces[-1], env)

    traces.append(tmp_path / "study.trace")
    _run([coactive, "study", "--dataset", str(ds), "--out", str(tmp_path / "run"),
          "--preset", "table1", "--algorithms", "tpp,geometric", "--seeds", "1",
          "--rounds", "3", "--workers", "2", "--no-record"], traces[-1], env)

    traces.append(tmp_path / "cluster.trace")
    joined = cluster_env()
    proc, address = start_cluster(joined, wrapper=[*_strace(), "-o", str(traces[-1])])
    try:
        traces.append(tmp_path / "driver.trace")
        _run([coactive, "generate", "--out", str(tmp_path / "ds2"), "--tasks", "m01-cereal",
              "--per-task", "2", "--ray-address", address, "--no-progress"], traces[-1], joined)
    finally:
        stop_cluster(proc)

    bad = [f"{t.stem}: {line}" for t in traces for line in off_machine_connects(t)]
    assert not bad, "connects off this machine:\n" + "\n".join(bad[:20])
    # and the traces did see the work (a trace of nothing would pass trivially)
    for t in traces:
        assert "connect(" in t.read_text(), f"{t.name} recorded no connect at all"
