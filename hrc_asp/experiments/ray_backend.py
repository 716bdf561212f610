"""Running independent jobs as Ray tasks: on a local Ray this process starts, or on a cluster.

The optional counterpart of :func:`hrc_asp.experiments.parallel.run_parallel` for studies that
outgrow one machine (``pip install 'hrc-asp[ray]'``). Without an address, a local Ray with
one CPU per job is started and shut down afterwards; with one, the process connects to the
running cluster (``HOST:PORT`` from a cluster node, ``ray://HOST:PORT`` through Ray Client,
or ``auto``) and disconnects afterwards. Each task gets the thread limits of a local worker
(:func:`~hrc_asp.experiments.parallel._worker_init`), and at most ``jobs`` tasks are in flight.

A task's result comes back to this process, so a worker on another machine never needs this
machine's disk: whatever must be written, this process writes.
"""

from __future__ import annotations

import contextlib
import logging
import os
import socket
from collections.abc import Callable, Iterator, Sequence
from types import ModuleType
from typing import Any, TypeVar

from hrc_asp.errors import ConfigurationError
from hrc_asp.experiments.parallel import _worker_init

Item = TypeVar("Item")

INSTALL_HINT = "pip install 'hrc-asp[ray]'"
MISSING_RAY = f"the Ray backend needs Ray, which is not installed: {INSTALL_HINT}"
CONNECT_TIMEOUT_S = 5.0  # how long to wait for a cluster's port to answer
_CLIENT_PREFIX = "ray://"


def require_ray() -> ModuleType:
    """The ``ray`` module, or a :class:`~hrc_asp.errors.ConfigurationError` naming the extra
    that installs it."""
    try:
        import ray
    except ImportError:
        raise ConfigurationError(MISSING_RAY) from None
    return ray


def split_address(address: str) -> tuple[str, int] | None:
    """The host and port of a cluster address, or None for ``auto``.

    Accepts ``HOST:PORT`` (a cluster's GCS, as ``ray start --head`` prints it),
    ``ray://HOST:PORT`` (Ray Client) and ``auto`` (the cluster started on this machine);
    anything else is a :class:`~hrc_asp.errors.ConfigurationError`.
    """
    text = address.strip()
    if text == "auto":
        return None
    usage = (f"expected a Ray cluster address HOST:PORT, {_CLIENT_PREFIX}HOST:PORT or auto, "
             f"got {address!r}")
    rest = text.removeprefix(_CLIENT_PREFIX)
    host, sep, port = rest.rpartition(":")
    host = host.strip("[]")  # an IPv6 host in brackets
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigurationError(usage)
    return host, int(port)


def check_reachable(address: str) -> None:
    """Refuse a malformed address, or at once one whose port does not answer (Ray itself
    retries for minutes and then exits the process), as a
    :class:`~hrc_asp.errors.ConfigurationError`."""
    where = split_address(address)
    if where is None:
        return
    try:
        with socket.create_connection(where, timeout=CONNECT_TIMEOUT_S):
            pass
    except OSError as exc:
        raise ConfigurationError(
            f"no Ray cluster answers at {address} ({exc.strerror or exc}); start one with "
            f"'ray start --head' and pass the address it prints") from None


@contextlib.contextmanager
def ray_session(address: str | None, num_cpus: int) -> Iterator[ModuleType]:
    """Ray, connected for the ``with`` block: a local Ray of ``num_cpus`` CPUs started here
    (no dashboard, warnings and errors only) when ``address`` is None, else the cluster at
    ``address``; shut down or disconnected on exit."""
    ray = require_ray()
    if ray.is_initialized():
        raise ConfigurationError("Ray is already initialized in this process; the Ray backend "
                                 "starts or connects to Ray itself")
    if address is None:
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # a Ray the user did not start
        # "local": a new Ray even where a cluster of `ray start` runs on this machine
        ray.init(address="local", num_cpus=num_cpus, include_dashboard=False,
                 logging_level=logging.WARNING)
    else:
        check_reachable(address)
        try:
            ray.init(address=address.strip(), logging_level=logging.WARNING)
        except (ConnectionError, ValueError, RuntimeError, SystemExit) as exc:
            # SystemExit: Ray exits the process when the cluster's GCS never answers.
            raise ConfigurationError(f"cannot connect to the Ray cluster at {address}: "
                                     f"{exc}") from None
    try:
        yield ray
    finally:
        ray.shutdown()


def cluster_cpus(ray: ModuleType) -> int:
    """How many CPUs the connected cluster has (at least one)."""
    return max(1, int(ray.cluster_resources().get("CPU", 1)))


def _call(function: Callable[[Item], Any], item: Item) -> Any:
    """One task: ``function(item)`` under a local worker's thread limits."""
    _worker_init()
    return function(item)


def _result(ray: ModuleType, ref: Any) -> Any:
    """A finished task's result; its error is raised here as the task raised it (the same
    exception, as from a local worker, not Ray's wrapper with the worker's traceback in its
    message)."""
    try:
        return ray.get(ref)
    except ray.exceptions.RayTaskError as exc:
        cause = getattr(exc, "cause", None)
        if isinstance(cause, BaseException):
            raise cause from exc
        raise


def run_on_ray(function: Callable[[Item], Any], items: Sequence[Item], jobs: int | None,
               address: str | None = None,
               on_done: Callable[[Item, Any], None] | None = None) -> int:
    """Call ``function(item)`` for every item as a Ray task (one CPU each); return the number
    of tasks kept in flight.

    :param jobs: tasks in flight at once (None: one per CPU of the cluster; a local Ray is
        started with this many CPUs, so it must be given when ``address`` is None)
    :param address: the cluster to connect to (None: start a local Ray)
    :param on_done: ``on_done(item, result)`` runs in this process as each task finishes, in
        the order they finish. The first task that raises cancels the others and its error
        is raised here.
    """
    if address is None and jobs is None:
        raise ConfigurationError("a local Ray needs the number of jobs")
    if not items:
        return 0
    with ray_session(address, jobs or 1) as ray:
        limit = max(1, min(jobs or cluster_cpus(ray), len(items)))
        task = ray.remote(num_cpus=1, max_retries=0)(_call)
        queue = list(items)
        queue.reverse()  # popped from the end: submitted in the given order
        running: dict[Any, Item] = {}
        try:
            while queue or running:
                while queue and len(running) < limit:
                    item = queue.pop()
                    running[task.remote(function, item)] = item
                finished, _ = ray.wait(list(running), num_returns=1)
                for ref in finished:
                    item = running.pop(ref)
                    result = _result(ray, ref)
                    if on_done is not None:
                        on_done(item, result)
        except BaseException:
            for ref in running:
                with contextlib.suppress(Exception):
                    ray.cancel(ref, force=True)
            raise
    return limit
