"""The N-item runner under every benchmark: worker processes that may crash or hang, rows
appended as they finish, and runs that resume where a killed one stopped.

A job is ``(index, args)``; a worker calls ``function(*args)``, which returns a list of JSON
rows. The rows of a finished job are appended to ``rows.jsonl`` at once (one line each,
flushed), each carrying its job's ``index``. A worker that dies (a segfault, an OOM kill)
or runs past ``timeout_s`` on a job is replaced, and the job gets one row from
``on_failure(index, "crashed" | "timeout")``; the run goes on. ``resume`` reads the rows
already on disk (a torn last line, from a kill mid-write, is dropped), skips their jobs and
appends the rest, so no job is lost or repeated.
"""

from __future__ import annotations

import json
import multiprocessing.connection
import os
import signal
import traceback
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import numpy as np

from .._runtime import one_torch_thread, worker_context

__all__ = ["FAILURES", "jsonable", "read_rows", "run_jobs"]

#: The outcomes a job gets when its worker does not return.
FAILURES = ("crashed", "timeout")


def jsonable(value):
    """``json.dumps``' ``default``: numpy scalars and arrays as plain numbers and lists."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot write {type(value).__name__} as JSON")


def read_rows(path: str | Path, repair: bool = False) -> list[dict]:
    """The rows of a ``.jsonl`` file; a torn last line (a run killed mid-write) is dropped.

    Parameters
    ----------
    path : path
        The file (missing: no rows).
    repair : bool
        Rewrite the file without the torn line, so that appending goes on cleanly.

    Raises
    ------
    ValueError
        A line other than the last is not valid JSON (the file is not a run's rows).
    """
    path = Path(path)
    if not path.exists():
        return []
    lines = path.read_text().splitlines(keepends=True)
    rows = []
    for number, line in enumerate(lines):
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            if number != len(lines) - 1:
                raise ValueError(f"{path}: line {number + 1} is not JSON") from None
            if repair:  # keep every whole line, drop the torn one
                path.write_text("".join(lines[:-1]))
    return rows


def _worker_main(connection, function) -> None:
    one_torch_thread()
    while True:
        message = connection.recv()
        if message is None:
            return
        index, args = message
        try:
            connection.send((index, "ok", function(*args)))
        except Exception:  # noqa: BLE001 - reported to the parent, which raises it
            connection.send((index, "error", traceback.format_exc()))


class _Worker:
    """One worker process and the job it is running."""

    def __init__(self, context, function) -> None:
        self.connection, child = context.Pipe()
        self.process = context.Process(target=_worker_main, args=(child, function), daemon=True)
        self.process.start()
        child.close()
        self.job: int | None = None
        self.deadline: float | None = None

    def stop(self, kill: bool = False) -> None:
        if kill and self.process.is_alive():
            os.kill(self.process.pid, signal.SIGKILL)
        elif self.process.is_alive():
            try:
                self.connection.send(None)
            except (BrokenPipeError, OSError):
                pass
        self.process.join(timeout=5)
        if self.process.is_alive():
            os.kill(self.process.pid, signal.SIGKILL)
            self.process.join()
        self.connection.close()


def _in_workers(
    jobs: list[tuple[int, tuple]], function, workers: int, timeout_s: float | None
) -> Iterator[tuple[int, str, object]]:
    """``(index, status, rows or reason)`` of every job, as they finish, in ``workers``
    processes that are replaced when they die or hang."""
    import time

    context = worker_context()
    pending = list(reversed(jobs))
    pool = [_Worker(context, function) for _ in range(min(workers, len(jobs)))]
    try:
        while pending or any(w.job is not None for w in pool):
            for slot, worker in enumerate(pool):
                if worker.job is None and pending:
                    if not worker.process.is_alive():  # died idle: nothing of its was lost
                        worker.stop(kill=True)
                        worker = pool[slot] = _Worker(context, function)
                    worker.job, args = pending.pop()
                    worker.deadline = None if timeout_s is None else time.monotonic() + timeout_s
                    try:
                        worker.connection.send((worker.job, args))
                    except (BrokenPipeError, OSError):
                        pass  # it died just now: its sentinel reports the job as crashed
            busy = [w for w in pool if w.job is not None]
            waits = [w.deadline - time.monotonic() for w in busy if w.deadline is not None]
            wait_s = max(0.0, min(waits)) if waits else None
            ready = multiprocessing.connection.wait(
                [w.connection for w in busy] + [w.process.sentinel for w in busy], wait_s
            )
            for slot, worker in enumerate(pool):
                if worker.job is None:
                    continue
                failure = None
                if worker.connection in ready:
                    try:
                        index, status, payload = worker.connection.recv()
                    except (EOFError, OSError):
                        failure = "crashed"
                    else:
                        worker.job = None
                        yield index, status, payload
                        continue
                elif worker.process.sentinel in ready:
                    failure = "crashed"
                elif worker.deadline is not None and time.monotonic() >= worker.deadline:
                    failure = "timeout"
                if failure is not None:
                    index = worker.job
                    worker.stop(kill=True)
                    pool[slot] = _Worker(context, function)
                    yield index, failure, None
    finally:
        for worker in pool:
            worker.stop(kill=worker.job is not None)


def run_jobs(
    jobs: Sequence[tuple],
    function: Callable[..., list[dict]],
    on_failure: Callable[[int, str], list[dict]] | None,
    workers: int = 1,
    rows_path: str | Path | None = None,
    resume: bool = False,
    timeout_s: float | None = None,
    progress: Callable[[int], None] | None = None,
) -> list[dict]:
    """Run ``function(*args)`` for every job and return all rows, ordered by job index.

    Parameters
    ----------
    jobs : sequence of tuple
        The arguments of each job; job ``i`` is ``jobs[i]``.
    function : callable
        A module-level function (it runs in worker processes) returning a list of dict rows.
    on_failure : callable or None
        ``on_failure(index, reason) -> rows`` for a job whose worker crashed or timed out
        (None: only with ``workers == 1``, where no job runs apart from this process).
    workers : int
        Worker processes; 1 runs the jobs in this process (no crash or timeout guard).
    rows_path : path, optional
        The ``.jsonl`` the rows are appended to as jobs finish.
    resume : bool
        Keep the rows already in ``rows_path`` and run only the jobs they lack.
    timeout_s : float, optional
        Wall-time limit of one job in a worker (None: none).
    progress : callable, optional
        Called with the number of jobs finished by each step (the rows read on resume count).

    Returns
    -------
    list of dict
        Every row (those read back included), each with its job's ``index``, sorted by it.

    Raises
    ------
    ValueError
        Bad arguments, or rows on disk that belong to no job of this run.
    RuntimeError
        A job raised: the traceback of the worker.
    """
    if isinstance(workers, bool) or int(workers) != workers or workers < 1:
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    if timeout_s is not None and not (np.isfinite(timeout_s) and timeout_s > 0):
        raise ValueError(f"timeout_s must be positive, got {timeout_s!r}")
    if on_failure is None and workers != 1:
        raise ValueError("on_failure is needed with workers: a worker may crash or hang")
    if resume and rows_path is None:
        raise ValueError("resume needs the rows file of the run to resume")
    rows: list[dict] = []
    if rows_path is not None:
        rows_path = Path(rows_path)
        rows_path.parent.mkdir(parents=True, exist_ok=True)
        if resume:
            rows = read_rows(rows_path, repair=True)
        elif rows_path.exists():
            rows_path.unlink()  # a fresh run starts a fresh file
    done = {int(row["index"]) for row in rows}
    if not done <= set(range(len(jobs))):
        raise ValueError(f"{rows_path} holds rows of jobs this run does not have")
    if progress is not None and done:
        progress(len(done))
    todo = [(i, tuple(args)) for i, args in enumerate(jobs) if i not in done]
    stream = None if rows_path is None else rows_path.open("a")
    try:

        def finished(index: int, new_rows: list[dict]) -> None:
            new_rows = [{**row, "index": index} for row in new_rows]
            rows.extend(new_rows)
            if stream is not None:
                for row in new_rows:
                    stream.write(json.dumps(row, default=jsonable) + "\n")
                stream.flush()
            if progress is not None:
                progress(1)

        if workers == 1:
            for index, args in todo:
                finished(index, function(*args))
        else:
            for index, status, payload in _in_workers(todo, function, int(workers), timeout_s):
                if status == "error":
                    raise RuntimeError(f"job {index} failed in a worker:\n{payload}")
                finished(index, payload if status == "ok" else on_failure(index, status))
    finally:
        if stream is not None:
            stream.close()
    return sorted(rows, key=lambda row: row["index"])
