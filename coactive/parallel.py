"""Ray for every stage: start or join it on loopback, and the one submit / wait / retry loop.

``coactive generate`` and ``coactive study`` both hand independent pieces of work (a task's
candidates, a batch of study cells) to Ray and store each result as it arrives. Both go through
:func:`ray_session` (start a local instance, or join ``--ray-address`` / ``RAY_ADDRESS``) and
:func:`ray_map` (submit with at most N in flight, retry failures, yield results in completion
order), so retries, back-pressure and shutdown behave the same in both.

Nothing here may reach an address other than loopback (``DEVELOPERS.md``). What Ray itself
would otherwise try, and what stops it:

- **Node-address discovery.** Ray turns ``127.0.0.1`` into the machine's routable address by
  "connecting" a UDP socket to 8.8.8.8 unless it believes it is on a single-machine platform.
  The switch for that (``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``, read through
  ``ray_constants.ENABLE_RAY_CLUSTER``) is set while a local instance starts and while joining
  a cluster whose address is a loopback one, then restored (:func:`_loopback_only`).
- **The dashboard process.** Even with ``include_dashboard=False`` Ray starts its API server
  with one module, ``UsageStatsHead``, which reads the autoscaler's config and, finding none,
  asks the cloud instance-metadata addresses (169.254.169.254, metadata.google.internal) which
  cloud this is -- whether or not usage statistics are enabled -- and, for clusters started with
  ``ray start``, POSTs a "usage disabled" report to Ray's server. Ray has no setting that skips
  the probe, so the processes a local instance starts get :data:`RAY_PROCESS_ENV`: usage
  statistics off, the report URL on a closed loopback port, and the HTTP(S) proxy of its HTTP
  client on a closed loopback port (loopback itself exempt), so those requests fail on this
  machine instead of leaving it. coactive installs Ray without the ``default`` extra, so the
  dashboard's other modules and their monitoring libraries are not there at all.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any
from urllib.parse import urlsplit

from coactive.errors import ConfigError

CLOSED_LOOPBACK = "http://127.0.0.1:9"
"""An address on this machine where nothing listens (the discard port): requests fail at once."""

LOOPBACK_HOSTS = "127.0.0.1,localhost,::1"

RAY_PROCESS_ENV: Mapping[str, str] = {
    "RAY_USAGE_STATS_ENABLED": "0",
    "RAY_USAGE_STATS_PROMPT_ENABLED": "0",
    "RAY_USAGE_STATS_REPORT_URL": CLOSED_LOOPBACK + "/",
    "http_proxy": CLOSED_LOOPBACK,
    "https_proxy": CLOSED_LOOPBACK,
    "HTTP_PROXY": CLOSED_LOOPBACK,
    "HTTPS_PROXY": CLOSED_LOOPBACK,
    "no_proxy": LOOPBACK_HOSTS,
    "NO_PROXY": LOOPBACK_HOSTS,
}
"""Environment of the Ray processes coactive starts (see the module docstring). Scripts that
start a cluster with ``ray start`` should export the same (the README shows how)."""

_LOOPBACK_SWITCH = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"


@contextmanager
def _environ(values: Mapping[str, str]) -> Iterator[None]:
    """``os.environ`` updated with ``values`` while active, restored afterwards."""
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@contextmanager
def _loopback_only() -> Iterator[None]:
    """While active, Ray keeps ``127.0.0.1`` as the node address instead of discovering the
    machine's routable one (module docstring). Restored afterwards, so that it leaks neither
    into this process's later Ray use nor into subprocesses (where it would forbid starting a
    node that joins a multi-node cluster)."""
    from ray._private import ray_constants

    old_const = ray_constants.ENABLE_RAY_CLUSTER
    ray_constants.ENABLE_RAY_CLUSTER = False
    try:
        with _environ({_LOOPBACK_SWITCH: "0"}):
            yield
    finally:
        ray_constants.ENABLE_RAY_CLUSTER = old_const


def is_loopback_address(address: str) -> bool:
    """Whether a Ray address (``host:port``, ``ray://host:port``) names this machine's loopback."""
    host = urlsplit(address if "://" in address else f"//{address}").hostname or ""
    return host == "localhost" or host == "::1" or host.startswith("127.")


def resolve_address(ray_address: str | None) -> str | None:
    """The cluster to join: ``ray_address``, else ``RAY_ADDRESS``, else None (start locally)."""
    return ray_address or os.environ.get("RAY_ADDRESS") or None


def start_ray(workers: int | None, ray_address: str | None) -> bool:
    """Connect to or start Ray; True if this call started it (and must shut it down).

    A Ray already initialised in this process is used as it is. With an address (or
    ``RAY_ADDRESS``) this joins that cluster; otherwise it starts a new local instance
    (``address="local"``: never one that happens to run on this machine already) with
    ``workers`` CPUs (default all), on 127.0.0.1, without a dashboard.
    """
    import ray

    if ray.is_initialized():
        return False
    address = resolve_address(ray_address)
    common = dict(log_to_driver=False, configure_logging=False)
    with _environ(RAY_PROCESS_ENV):
        if address:
            if is_loopback_address(address):
                with _loopback_only():
                    ray.init(address=address, **common)
            else:
                ray.init(address=address, **common)
        else:
            with _loopback_only():
                ray.init(
                    address="local",
                    num_cpus=workers or os.cpu_count() or 1,
                    include_dashboard=False,
                    _node_ip_address="127.0.0.1",
                    **common,
                )
    return True


@dataclass(frozen=True)
class RaySession:
    """What :func:`ray_session` connected to."""

    started: bool
    """Whether this session started a local instance (and shuts it down at the end)."""
    cpus: int
    """CPUs of the cluster (the local instance's ``workers``)."""
    start_seconds: float
    """Time spent starting or joining Ray."""


@contextmanager
def ray_session(workers: int | None = None, ray_address: str | None = None) -> Iterator[RaySession]:
    """Ray for the duration of a ``with`` block: joined or started by :func:`start_ray`, and shut
    down at the end only if this block started it."""
    import ray

    if workers is not None and workers < 1:
        raise ConfigError(f"workers must be at least 1, got {workers}")
    t0 = time.perf_counter()
    started = start_ray(workers, ray_address)
    seconds = time.perf_counter() - t0
    try:
        cpus = int(ray.cluster_resources().get("CPU", workers or 1))
        yield RaySession(started=started, cpus=max(1, cpus), start_seconds=seconds)
    finally:
        if started:
            ray.shutdown()


@dataclass(frozen=True)
class Outcome:
    """One finished piece of work from :func:`ray_map`."""

    key: Any
    """The key the work was submitted under."""
    value: Any = None
    """Its result (when ``error`` is None)."""
    error: BaseException | None = None
    """The exception it still raised after its retries, else None."""

    @property
    def ok(self) -> bool:
        return self.error is None


def ray_map(
    fn: Callable[..., Any],
    jobs: Iterable[tuple[Any, tuple[Any, ...], Mapping[str, Any]]],
    *,
    max_in_flight: int | None = None,
    max_retries: int = 2,
    num_cpus: float = 1,
) -> Iterator[Outcome]:
    """Run ``fn(*args, **kwargs)`` for each ``(key, args, kwargs)`` of ``jobs`` as Ray tasks and
    yield an :class:`Outcome` per job as each finishes (completion order).

    At most ``max_in_flight`` tasks are pending at once (None: all), so a long queue does not
    flood a cluster's scheduler. A task that raises, or whose worker dies, is retried up to
    ``max_retries`` times by Ray itself; if it still fails its :class:`Outcome` carries the
    error and the others go on. Ray must be running (:func:`ray_session`).
    """
    import ray

    remote = ray.remote(num_cpus=num_cpus, max_retries=max_retries, retry_exceptions=True)(fn)
    queue = iter(jobs)
    pending: dict[Any, Any] = {}
    limit = max_in_flight if max_in_flight and max_in_flight > 0 else None

    def submit() -> None:
        while limit is None or len(pending) < limit:
            try:
                key, args, kwargs = next(queue)
            except StopIteration:
                return
            pending[remote.remote(*args, **kwargs)] = key

    submit()
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        key = pending.pop(ready[0])
        try:
            value = ray.get(ready[0])
        except Exception as exc:  # a job failing after its retries must not stop the rest
            yield Outcome(key, error=exc)
        else:
            yield Outcome(key, value=value)
        submit()


def error_message(exc: BaseException) -> str:
    """One line saying what a failed Ray task raised (its cause, without the remote traceback)."""
    cause = getattr(exc, "cause", None)
    err = cause if isinstance(cause, BaseException) else exc
    text = f"{type(err).__name__}: {err}"
    last = [ln for ln in text.strip().splitlines() if ln.strip()]
    return last[-1] if last else type(err).__name__


__all__ = [
    "CLOSED_LOOPBACK",
    "RAY_PROCESS_ENV",
    "Outcome",
    "RaySession",
    "error_message",
    "is_loopback_address",
    "ray_map",
    "ray_session",
    "resolve_address",
    "start_ray",
]
