"""The Ray backend of :func:`tabgrasp.execution.stream_jobs`: each job a Ray task.

A task is ``function(*args)`` on one CPU of the cluster: the function travels by reference
(its module is imported on the worker, so tabgrasp must be installed there), the arguments
are the job's small ones (a config, a scene seed), and the worker builds its scene and loads
its models itself, once per worker process (the callers' caches), with one torch and BLAS
thread. ``workers`` tasks are in flight at once, no more than the cluster has CPUs, so a
task starts when it is handed out and the per-job timeout counts from there.

Failures map to the local pool's: a task that raises is ``error``; a task whose worker
process or node dies is run once more by Ray (on whatever node is alive), and one that
dies again is ``crashed``; a task past ``timeout_s`` is cancelled (its worker killed) and
``timeout``.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable, Iterator

from .._runtime import one_torch_thread

__all__ = ["connect", "describe_cluster", "in_ray", "start_node", "stop_node"]

#: Ray's own retries of a task whose worker or node died (not of one that raised).
TASK_RETRIES = 1

_connected: str | None = None  # the address this process's Ray connection was made for


def _import_ray():
    try:
        import ray
    except ImportError:
        raise ValueError(
            "the ray backend needs Ray: pip install tabgrasp[cluster] (or pip install ray)"
        ) from None
    return ray


def connect(backend):
    """Connect this process to ``backend``'s cluster (once; again if the address changed)
    and return the ``ray`` module.

    Parameters
    ----------
    backend : tabgrasp.execution.Backend
        With ``address`` None: ``RAY_ADDRESS``, else a new cluster on this machine with as
        many CPUs as it has cores (it lives as long as this process).

    Raises
    ------
    ValueError
        Ray is not installed.
    """
    global _connected
    ray = _import_ray()
    address = backend.address or os.environ.get("RAY_ADDRESS") or "local"
    if ray.is_initialized() and _connected == address:
        return ray
    if ray.is_initialized():
        ray.shutdown()
    options = {"logging_level": logging.WARNING}
    if address == "local":  # the dashboard would take a core's share on a small machine
        options.update(include_dashboard=False, num_cpus=os.cpu_count())
    ray.init(address=address, **options)
    _connected = address
    return ray


def describe_cluster(backend) -> dict:
    """The address, live nodes and CPUs of the cluster ``backend`` names (for a summary)."""
    ray = connect(backend)
    nodes = [node for node in ray.nodes() if node.get("Alive")]
    return {
        "address": ray.get_runtime_context().gcs_address,
        "started_for_the_run": _connected == "local",
        "nodes": len(nodes),
        "cpus": int(ray.cluster_resources().get("CPU", 0)),
        "ray_version": ray.__version__,
    }


def _call(function: Callable, args: tuple):
    one_torch_thread()  # Ray sets OMP_NUM_THREADS from num_cpus; torch may be imported already
    return function(*args)


def in_ray(
    jobs: Iterator[tuple[int, tuple]],
    function: Callable,
    workers: int,
    timeout_s: float | None,
    backend,
) -> Iterator[tuple[int, str, object]]:
    """``(index, status, payload)`` of each job as its task finishes (see the module
    docstring); at most ``workers`` tasks (and no more than the cluster's CPUs) in flight."""
    ray = connect(backend)
    from ray.exceptions import RayError, RayTaskError

    cpus = int(ray.cluster_resources().get("CPU", 1))
    limit = max(1, min(int(workers), cpus))
    task = ray.remote(_call).options(num_cpus=1, max_retries=TASK_RETRIES, retry_exceptions=False)
    running: dict = {}  # object ref -> (index, deadline or None)
    following = next(jobs, None)
    try:
        while following is not None or running:
            while following is not None and len(running) < limit:
                index, args = following
                deadline = None if timeout_s is None else time.monotonic() + timeout_s
                running[task.remote(function, tuple(args))] = (index, deadline)
                following = next(jobs, None)
            deadlines = [d for _, d in running.values() if d is not None]
            wait_s = max(0.0, min(deadlines) - time.monotonic()) if deadlines else None
            ready, _ = ray.wait(list(running), num_returns=1, timeout=wait_s)
            for ref in ready:
                index, _ = running.pop(ref)
                try:
                    payload = ray.get(ref)
                except RayTaskError as error:  # the function raised: its traceback
                    yield index, "error", str(error)
                except RayError:  # its worker or node died, twice (TASK_RETRIES)
                    yield index, "crashed", None
                else:
                    yield index, "ok", payload
            now = time.monotonic()
            for ref, (index, deadline) in list(running.items()):
                if deadline is not None and now >= deadline:
                    ray.cancel(ref, force=True)  # kills the worker process: a hang cannot stay
                    del running[ref]
                    yield index, "timeout", None
    finally:
        for ref in running:
            ray.cancel(ref, force=True)


def start_node(
    folder, cpus: int, head: str | None = None, resources: dict | None = None, port: int = 0
):
    """Start a Ray node of this machine on 127.0.0.1 (the tests' cluster, the two-node
    simulation of ``benchmarks/bench_ray.py``); :func:`stop_node` stops it and only it.

    ``ray start --block`` runs in the returned process and takes its node's processes down
    when it gets SIGTERM (``ray stop`` would stop every Ray node of the machine). Token
    authentication (on by default since Ray 2.5x) needs ``RAY_AUTH_TOKEN_PATH`` set in this
    process to a token file, which the node and every driver read.

    Parameters
    ----------
    folder : path
        Ray's temporary folder (sessions, logs, sockets); keep its path short, as Unix
        socket paths under it must stay below 108 bytes.
    cpus : int
        CPUs the node offers.
    head : str, optional
        ``host:port`` of the head to join (None: start a head on ``port``).
    resources : dict, optional
        Custom resources of the node (``{"second_node": 1}``).
    port : int
        The head's port (0: a free one).

    Returns
    -------
    node : subprocess.Popen
    address : str
        The head's ``127.0.0.1:port``.
    """
    import json
    import socket
    import subprocess
    import sys
    from pathlib import Path

    folder = Path(folder).resolve()  # ray start wants an absolute one
    folder.mkdir(parents=True, exist_ok=True)
    if head is None and port == 0:
        with socket.socket() as probe:
            probe.bind(("127.0.0.1", 0))
            port = probe.getsockname()[1]
    command = [str(Path(sys.executable).with_name("ray")), "start", "--block"]
    command += ["--num-cpus", str(int(cpus)), "--temp-dir", str(folder), "--disable-usage-stats"]
    if resources:
        command += ["--resources", json.dumps(resources)]
    if head is None:
        command += ["--head", "--port", str(port), "--node-ip-address", "127.0.0.1"]
        command += ["--include-dashboard=false"]
    else:
        command += ["--address", head]
    log = folder / f"node-{port or 'worker'}-{time.time_ns()}.log"
    with log.open("w") as stream:
        node = subprocess.Popen(command, stdout=stream, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 90
    while "will now block" not in log.read_text():
        if node.poll() is not None or time.monotonic() > deadline:
            node.kill()
            raise RuntimeError(f"ray start did not come up:\n{log.read_text()}")
        time.sleep(0.3)
    return node, head or f"127.0.0.1:{port}"


def stop_node(node, timeout_s: float = 60.0) -> None:
    """Stop a node of :func:`start_node` (SIGTERM: it takes its processes down; SIGKILL if it
    has not within ``timeout_s``)."""
    import subprocess

    node.terminate()
    try:
        node.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        node.kill()
        node.wait()
