"""The N-item runner under every benchmark: worker processes that may crash or hang, rows
appended as they finish, and runs that resume where a killed one stopped.

A job is ``(index, args)``; a worker calls ``function(*args)``, which returns a list of JSON
rows. The rows of a finished job are appended to ``rows.jsonl`` at once (one line each,
flushed), each carrying its job's ``index``. A worker that dies (a segfault, an OOM kill)
or runs past ``timeout_s`` on a job is replaced, and the job gets one row from
``on_failure(index, "crashed" | "timeout")``; the run goes on. ``resume`` reads the rows
already on disk (a torn last line, from a kill mid-write, is dropped), skips their jobs and
appends the rest, so no job is lost or repeated.

The workers are local processes or Ray tasks (``backend``, :mod:`tabgrasp.execution`); the
rows, resume and failure rows are the same for both.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from ..execution import FAILURES, Backend, stream_jobs

__all__ = ["FAILURES", "jsonable", "read_rows", "run_jobs"]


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


def run_jobs(
    jobs: Sequence[tuple],
    function: Callable[..., list[dict]],
    on_failure: Callable[[int, str], list[dict]] | None,
    workers: int = 1,
    rows_path: str | Path | None = None,
    resume: bool = False,
    timeout_s: float | None = None,
    progress: Callable[[int], None] | None = None,
    backend: Backend | str | None = None,
) -> list[dict]:
    """Run ``function(*args)`` for every job and return all rows, ordered by job index.

    A row's keys that begin with ``_`` come back to the caller but are not written to
    ``rows_path`` (large side results: a picture's pixels); rows read back on resume lack
    them.

    Parameters
    ----------
    jobs : sequence of tuple
        The arguments of each job; job ``i`` is ``jobs[i]``.
    function : callable
        A module-level function (it runs in worker processes) returning a list of dict rows.
    on_failure : callable or None
        ``on_failure(index, reason) -> rows`` for a job whose worker crashed or timed out
        (None: such a job raises RuntimeError).
    workers : int
        Jobs in flight at once (worker processes, or Ray tasks); 1 with the local backend
        runs the jobs in this process (no crash or timeout guard).
    rows_path : path, optional
        The ``.jsonl`` the rows are appended to as jobs finish.
    resume : bool
        Keep the rows already in ``rows_path`` and run only the jobs they lack.
    timeout_s : float, optional
        Wall-time limit of one job in a worker (None: none).
    progress : callable, optional
        Called with the number of jobs finished by each step (the rows read on resume count).
    backend : tabgrasp.execution.Backend or str, optional
        Where the jobs run (default: local worker processes).

    Returns
    -------
    list of dict
        Every row (those read back included), each with its job's ``index``, sorted by it.

    Raises
    ------
    ValueError
        Bad arguments, or rows on disk that belong to no job of this run.
    RuntimeError
        A job raised (the traceback of the worker), or crashed or timed out without
        ``on_failure``.
    """
    if isinstance(workers, bool) or int(workers) != workers or workers < 1:
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    if timeout_s is not None and not (np.isfinite(timeout_s) and timeout_s > 0):
        raise ValueError(f"timeout_s must be positive, got {timeout_s!r}")
    backend = Backend.of(backend)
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
                    row = {key: value for key, value in row.items() if not key.startswith("_")}
                    stream.write(json.dumps(row, default=jsonable) + "\n")
                stream.flush()
            if progress is not None:
                progress(1)

        for index, status, payload in stream_jobs(todo, function, int(workers), backend, timeout_s):
            if status == "error":
                raise RuntimeError(f"job {index} failed in a worker:\n{payload}")
            if status != "ok" and on_failure is None:
                raise RuntimeError(f"job {index} {status} in a worker: see its output above")
            finished(index, payload if status == "ok" else on_failure(index, status))
    finally:
        if stream is not None:
            stream.close()
    return sorted(rows, key=lambda row: row["index"])
