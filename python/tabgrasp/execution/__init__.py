"""Where the jobs of an N-item run execute: worker processes on this machine or Ray tasks.

A job is ``(index, args)``: a module-level function is called as ``function(*args)`` in a
worker, which builds what it needs itself (a scene from its seed, models from their files,
cached per worker process). :func:`stream_jobs` hands the jobs out and reports each as it
finishes, ``(index, status, payload)``, the same way for every :class:`Backend`, so a
caller's rows, resume and failure rows (:func:`tabgrasp.bench.runner.run_jobs`) or the order
of a data set's scenes (:func:`tabgrasp.datasets.generate_pulltab_dataset`) do not depend
on where the jobs ran.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass

__all__ = ["BACKENDS", "FAILURES", "Backend", "stream_jobs"]

#: The outcomes a job gets when its worker does not return.
FAILURES = ("crashed", "timeout")
#: Where jobs run: worker processes on this machine, or tasks on a Ray cluster.
BACKENDS = ("local", "ray")


@dataclass(frozen=True)
class Backend:
    """Where the jobs of a run execute.

    Attributes
    ----------
    name : str
        ``"local"``: worker processes on this machine (one job in this process with one
        worker). ``"ray"``: Ray tasks of one CPU each, ``workers`` of them in flight.
    address : str or None
        Ray only: the cluster (``host:port``, ``ray://host:port``, ``auto``). None: the
        ``RAY_ADDRESS`` environment variable, else a cluster of this machine started for
        the run.

    Raises
    ------
    ValueError
        An unknown name, or an address for the local backend.
    """

    name: str = "local"
    address: str | None = None

    def __post_init__(self) -> None:
        if self.name not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {self.name!r}")
        if self.address is not None and self.name != "ray":
            raise ValueError("an address needs the ray backend (--backend ray)")

    @classmethod
    def of(cls, value: Backend | str | None) -> Backend:
        """``value`` as a Backend: a name (``"local"``, ``"ray"``), a Backend, or None (local)."""
        if value is None:
            return cls()
        return value if isinstance(value, Backend) else cls(str(value))

    def describe(self) -> dict:
        """What a run's summary records: the name, and for Ray the cluster it ran on."""
        if self.name == "local":
            return {"name": "local"}
        from .ray_tasks import describe_cluster

        return {"name": "ray", **describe_cluster(self)}


def stream_jobs(
    jobs: Iterable[tuple[int, tuple]],
    function: Callable,
    workers: int = 1,
    backend: Backend | str | None = None,
    timeout_s: float | None = None,
) -> Iterator[tuple[int, str, object]]:
    """Run ``function(*args)`` for each ``(index, args)`` of ``jobs``, yielding
    ``(index, status, payload)`` as jobs finish (in any order).

    ``status`` is ``"ok"`` (payload: the return value), ``"error"`` (the job raised; payload:
    its traceback), ``"crashed"`` or ``"timeout"`` (payload None). Jobs are taken from
    ``jobs`` only when a worker is free, so ``jobs`` may be endless: closing the generator
    stops the workers. One local worker runs the jobs in this process, where an exception
    propagates as it is.

    Parameters
    ----------
    jobs : iterable of (int, tuple)
    function : callable
        A module-level function (it is pickled by reference for other processes).
    workers : int
        Jobs in flight at once.
    backend : Backend or str, optional
        Default: local.
    timeout_s : float, optional
        Wall-time limit of a job, counted from when it was handed out (None: none).
    """
    backend = Backend.of(backend)
    jobs = iter(jobs)
    if backend.name == "ray":
        from .ray_tasks import in_ray

        yield from in_ray(jobs, function, workers, timeout_s, backend)
    elif workers == 1:
        for index, args in jobs:
            yield index, "ok", function(*args)
    else:
        from .local import in_workers

        yield from in_workers(jobs, function, workers, timeout_s)
