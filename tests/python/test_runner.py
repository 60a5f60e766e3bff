"""The fault-tolerant runner: rows appended as jobs finish, crashed and hung workers recorded,
killed runs resumed with no job lost or repeated, the same outcomes whatever the workers."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from tabgrasp.bench.runner import read_rows, run_jobs
from tabgrasp.execution import stream_jobs


def square(x: int) -> list[dict]:
    return [{"value": x * x}]


def crash_on_three(x: int) -> list[dict]:
    if x == 3:
        os.kill(os.getpid(), signal.SIGKILL)  # as an OOM kill would
    return [{"value": x}]


def hang_on_two(x: int) -> list[dict]:
    if x == 2:
        time.sleep(300)
    return [{"value": x}]


def fail_on_one(x: int) -> list[dict]:
    if x == 1:
        raise ValueError("bad job")
    return [{"value": x}]


def failure_rows(index: int, reason: str) -> list[dict]:
    return [{"value": None, "reason": reason}]


def test_rows_come_back_in_job_order_and_on_disk(tmp_path):
    path = tmp_path / "rows.jsonl"
    rows = run_jobs([(i,) for i in range(7)], square, failure_rows, workers=2, rows_path=path)
    assert [r["value"] for r in rows] == [i * i for i in range(7)]
    assert [r["index"] for r in rows] == list(range(7))
    on_disk = sorted(read_rows(path), key=lambda r: r["index"])
    assert on_disk == rows


def test_a_crashed_worker_is_recorded_and_the_run_goes_on(tmp_path):
    rows = run_jobs([(i,) for i in range(6)], crash_on_three, failure_rows, workers=2)
    assert [r["value"] for r in rows] == [0, 1, 2, None, 4, 5]
    assert rows[3]["reason"] == "crashed"


@pytest.mark.slow
def test_a_hung_job_times_out_and_the_run_goes_on():
    # The deadline counts from the job's hand-out, so it must cover a worker's start-up on a
    # loaded machine (3 s once did not); the hang is far beyond it and the run well within.
    started = time.monotonic()
    rows = run_jobs([(i,) for i in range(4)], hang_on_two, failure_rows, workers=2, timeout_s=15)
    assert time.monotonic() - started < 120
    assert [r.get("reason") for r in rows] == [None, None, "timeout", None]


def test_an_exception_in_a_job_is_raised_with_its_traceback():
    with pytest.raises(RuntimeError, match="bad job"):
        run_jobs([(i,) for i in range(3)], fail_on_one, failure_rows, workers=2)


def with_side_result(x: int) -> list[dict]:
    return [{"value": x, "_pixels": [x] * 3}]


def test_side_results_come_back_but_stay_off_disk(tmp_path):
    path = tmp_path / "rows.jsonl"
    rows = run_jobs([(i,) for i in range(3)], with_side_result, failure_rows, 2, path)
    assert [r["_pixels"] for r in rows] == [[0] * 3, [1] * 3, [2] * 3]
    assert all(set(r) == {"value", "index"} for r in read_rows(path))


def test_jobs_are_taken_as_workers_free_up_and_closing_the_stream_stops_them():
    import multiprocessing

    taken = []

    def jobs():
        for i in range(1000):
            taken.append(i)
            yield i, (i,)

    stream = stream_jobs(jobs(), square, workers=2)
    first = [next(stream) for _ in range(5)]
    stream.close()
    assert all(status == "ok" for _, status, _ in first)
    assert len(taken) <= 5 + 2 + 1  # the finished, those in the two workers, the next one
    assert not [p for p in multiprocessing.active_children() if p.is_alive()]


def test_a_torn_last_line_is_dropped_and_a_torn_middle_line_refused(tmp_path):
    path = tmp_path / "rows.jsonl"
    path.write_text('{"index": 0}\n{"index": 1}\n{"ind')
    assert read_rows(path) == [{"index": 0}, {"index": 1}]
    assert read_rows(path, repair=True) == [{"index": 0}, {"index": 1}]
    assert path.read_text() == '{"index": 0}\n{"index": 1}\n'
    path.write_text('{"index": 0}\nnot json\n{"index": 2}\n')
    with pytest.raises(ValueError, match="line 2"):
        read_rows(path)


def test_resume_runs_only_the_missing_jobs(tmp_path):
    path = tmp_path / "rows.jsonl"
    path.write_text('{"value": 0, "index": 0}\n{"value": 4, "index": 2}\n{"val')
    rows = run_jobs([(i,) for i in range(4)], square, failure_rows, 2, path, resume=True)
    assert [r["value"] for r in rows] == [0, 1, 4, 9]
    assert sorted(r["index"] for r in read_rows(path)) == [0, 1, 2, 3]  # none twice
    with pytest.raises(ValueError, match="does not have"):
        run_jobs([(0,)], square, failure_rows, 1, path, resume=True)


def _outcomes(folder):
    rows = [json.loads(line) for line in (folder / "scenes.jsonl").read_text().splitlines()]
    return [(r["index"], r["seed"], r["planner"], r["success"], r["reason"]) for r in rows]


@pytest.mark.slow
def test_a_killed_planning_run_resumes_to_the_outcomes_of_a_whole_one(tmp_path):
    """SIGKILL a real 2-worker run once rows are on disk, resume it, and compare scene by
    scene with an uninterrupted 1-worker run: the same outcomes, none lost or repeated."""
    main = "import sys; from tabgrasp.cli import main; sys.exit(main())"
    command = [sys.executable, "-c", main, "bench", "planning", "--scenes", "6"]
    command += ["--seed", "5", "--planner", "paper", "--quiet"]
    killed = tmp_path / "killed"
    run = subprocess.Popen([*command, "--workers", "2", "--out", str(killed)])
    rows = killed / "scenes.jsonl"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and run.poll() is None:
        if rows.exists() and len(rows.read_text().splitlines()) >= 2:
            break
        time.sleep(0.2)
    if run.poll() is None:
        os.kill(run.pid, signal.SIGKILL)
    run.wait()
    kept = read_rows(rows)
    assert 0 < len(kept) <= 6
    resumed = subprocess.run([*command, "--workers", "2", "--out", str(killed), "--resume"])
    assert resumed.returncode == 0
    whole = tmp_path / "whole"
    assert subprocess.run([*command, "--workers", "1", "--out", str(whole)]).returncode == 0
    assert _outcomes(killed) == _outcomes(whole)
    assert [o[0] for o in _outcomes(killed)] == list(range(6))
    summaries = [json.loads((f / "summary.json").read_text()) for f in (killed, whole)]
    assert (
        summaries[0]["planners"]["paper"]["failures"]
        == summaries[1]["planners"]["paper"]["failures"]
    )


@pytest.mark.slow
def test_a_resumed_pulltab_run_gives_the_rows_of_a_whole_one(tmp_path):
    """Cut the rows of a finished run back to its first scene and resume: the same rows."""
    from tabgrasp.bench.pulltabs import PullTabBenchConfig, run_pulltabs

    config = PullTabBenchConfig(max_tabs_per_scene=1)
    whole = run_pulltabs(2, 4, tmp_path, config, progress=False)
    rows_file = tmp_path / "tabs.jsonl"
    all_rows = rows_file.read_text().splitlines(keepends=True)
    first = [line for line in all_rows if json.loads(line)["index"] == 0]
    rows_file.write_text("".join(first) + '{"torn')
    resumed = run_pulltabs(2, 4, tmp_path, config, progress=False, resume=True)
    assert resumed["error_3d_mm"] == whole["error_3d_mm"]
    assert sorted(r["index"] for r in read_rows(rows_file)) == [0, 1]
