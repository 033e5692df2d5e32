"""Ray for the jobs that run one task per source or sequence (``crowdtrack batch``, ``crowdtrack ablation
--address``): starting a local cluster or joining one, and sizing the workers to its cores.

Ray is an optional dependency (``pip install 'crowdtrack[batch]'``), imported only here and only
when a job asks for it.
"""

from __future__ import annotations

import logging
import os
import socket
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from crowdtrack.errors import ConfigError, CrowdtrackError

#: Object store of a local cluster, bytes: the tasks pass file paths, small records and track tables.
OBJECT_STORE_BYTES = 128 * 1024**2
#: The runtime environment of crowdtrack's workers: OpenBLAS's threads stay the node's default (Ray would
#: set OMP_NUM_THREADS to the worker's CPUs). The tracks' last digits depend on them (a matrix product
#: summed in another order), and a source must come out as ``crowdtrack track`` writes it alone; the
#: torch threads, where the time goes, are set per worker instead.
BLAS_DEFAULT = {"env_vars": {"OMP_NUM_THREADS": ""}}


@dataclass(frozen=True, slots=True)
class Cluster:
    """Where the batch runs: ``address`` of a running Ray cluster (None: start a local one), and
    ``workers`` actors (None: one per core of the machine, or per CPU of the cluster)."""

    address: str | None = None
    workers: int | None = None

    def __post_init__(self) -> None:
        if self.workers is not None and not 1 <= self.workers <= 4096:
            raise ConfigError("--workers", f"must be between 1 and 4096, got {self.workers}")



def import_ray(what: str) -> Any:
    """The ``ray`` module, or a one-line error saying how to install it."""
    try:
        import ray
    except ImportError:
        raise ConfigError(what, "needs Ray: pip install 'crowdtrack[batch]'") from None
    return ray


def connect(ray: Any, cluster: Cluster) -> tuple[int, int]:
    """Start a local cluster sized to the workers (or join ``cluster.address``): workers and threads.

    The local cluster is always a new one (``address="local"``): a plain ``ray.init()`` would join
    whatever cluster the machine last started, or fail on a stale record of one."""
    quiet = {"include_dashboard": False, "log_to_driver": False, "logging_level": logging.ERROR,
             "configure_logging": True}
    if cluster.address in (None, "local"):
        workers, threads = sizes(ray, cluster, local=True)
        ray.init(address="local", num_cpus=workers * threads, object_store_memory=OBJECT_STORE_BYTES, **quiet)
        return workers, threads
    _check_reachable(cluster.address)
    try:
        ray.init(address=cluster.address, **{k: v for k, v in quiet.items() if k != "include_dashboard"})
    except (ConnectionError, RuntimeError, ValueError) as err:
        raise ConfigError("--address", f"cannot join the Ray cluster at {cluster.address}: "
                                       f"{' '.join(str(err).split())[:200]}") from None
    return sizes(ray, cluster, local=False)


def sizes(ray: Any, cluster: Cluster, *, local: bool) -> tuple[int, int]:
    """Workers and torch threads per worker: the cores (of the machine, or the cluster's CPUs) shared
    out, one worker per core by default, never more workers than the cluster can place."""
    cores = (os.cpu_count() or 1) if local else max(1, int(ray.cluster_resources().get("CPU", 1)))
    workers = cluster.workers or cores
    threads = max(1, cores // workers)
    if not local:
        workers = min(workers, max(1, cores // threads))
    return workers, threads


def _with_threads(fn: Callable[..., Any], threads: int, *args: Any) -> Any:
    """``fn(*args)`` on a worker, torch's threads (where the arguments brought torch in) its share of the cores."""
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(threads)
    return fn(*args)


def ray_map(fn: Callable[..., Any], calls: Sequence[tuple], cluster: Cluster, what: str,
            progress: Callable[[int, Any], None] | None = None, shared: Sequence[Any] = ()) -> list[Any]:
    """``fn(*shared, *call)`` for every call, one Ray task each, results in the order of ``calls``.

    ``shared`` (the networks, say) go to the object store once, not once per task. A worker that
    dies is retried by Ray; a task's own :class:`CrowdtrackError` is raised here as itself (one line
    for the user), any other error as Ray reports it. ``progress(index, result)`` is called as each
    task ends. A Ray already initialised in this process is used and left running.
    """
    from ray.exceptions import RayTaskError

    ray = import_ray(what)
    owned = not ray.is_initialized()
    _, threads = connect(ray, cluster) if owned else sizes(ray, cluster, local=False)
    try:
        task = ray.remote(_with_threads).options(num_cpus=threads, max_retries=3, runtime_env=BLAS_DEFAULT)
        refs = [ray.put(value) for value in shared]
        pending = {task.remote(fn, threads, *refs, *call): i for i, call in enumerate(calls)}
        results: dict[int, Any] = {}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            index = pending.pop(ready[0])
            try:
                results[index] = ray.get(ready[0])
            except RayTaskError as err:
                if isinstance(err.cause, CrowdtrackError):
                    raise err.cause from None
                raise
            if progress is not None:
                progress(index, results[index])
    finally:
        if owned:
            ray.shutdown()
    return [results[i] for i in range(len(calls))]


#: Seconds to wait for a cluster's head to answer before ``--address`` is refused.
CONNECT_TIMEOUT_S = 5.0


def _check_reachable(address: str) -> None:
    """Refuse a ``HOST:PORT`` (or ``ray://HOST:PORT``) that nothing answers at, at once: Ray itself
    retries for minutes. ``auto`` is left to Ray (it reads the address of the cluster last started here).

    >>> _check_reachable("auto")
    >>> _check_reachable("no-port-given")
    Traceback (most recent call last):
    ...
    crowdtrack.errors.ConfigError: --address: expected auto, HOST:PORT or ray://HOST:PORT, got 'no-port-given'
    """
    if address == "auto":
        return
    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError("--address", f"expected auto, HOST:PORT or ray://HOST:PORT, got {address!r}")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as err:
        raise ConfigError("--address", f"no Ray cluster answers at {host}:{port} "
                                       f"({err.strerror or type(err).__name__}); start one with ray start --head, "
                                       "or leave --address out for a local one") from None

