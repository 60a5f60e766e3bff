"""Local worker processes for :func:`tabgrasp.execution.stream_jobs`: each a fresh fork (or
spawn, :func:`tabgrasp._runtime.worker_context`) that runs one job at a time and is replaced
when it dies or hangs."""

from __future__ import annotations

import multiprocessing.connection
import os
import signal
import traceback
from collections.abc import Iterator

from .._runtime import one_torch_thread, worker_context

__all__ = ["in_workers"]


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


def in_workers(
    jobs: Iterator[tuple[int, tuple]], function, workers: int, timeout_s: float | None
) -> Iterator[tuple[int, str, object]]:
    """``(index, status, rows or reason)`` of every job, as they finish, in ``workers``
    processes that are replaced when they die or hang; a job is taken from ``jobs`` when a
    worker is free."""
    import time

    context = worker_context()
    following = next(jobs, None)
    pool: list[_Worker] = []  # grown as jobs come, up to ``workers``: one job starts one

    def hand_out(worker: _Worker) -> None:
        nonlocal following
        (worker.job, args), following = following, next(jobs, None)
        worker.deadline = None if timeout_s is None else time.monotonic() + timeout_s
        try:
            worker.connection.send((worker.job, args))
        except (BrokenPipeError, OSError):
            pass  # it died just now: its sentinel reports the job as crashed

    try:
        while following is not None or any(w.job is not None for w in pool):
            for slot, worker in enumerate(pool):
                if worker.job is None and following is not None:
                    if not worker.process.is_alive():  # died idle: nothing of its was lost
                        worker.stop(kill=True)
                        worker = pool[slot] = _Worker(context, function)
                    hand_out(worker)
            while following is not None and len(pool) < workers:
                pool.append(_Worker(context, function))
                hand_out(pool[-1])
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
