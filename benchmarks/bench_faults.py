"""Faults: a planning run killed (SIGKILL) at random moments and resumed until it finishes,
against one uninterrupted run of the same scenes; and a worker killed under a running pool.

    .venv/bin/python benchmarks/bench_faults.py --scenes 20 --kills 20 --out results/faults

Writes ``faults.json``: kills made, scenes lost and duplicated (the target is 0 of each),
outcomes that differ from the whole run (target 0), workers killed and the run's survival.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

MAIN = "import sys; from tabgrasp.cli import main; sys.exit(main())"


def planning_command(scenes: int, seed: int, out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-c", MAIN, "bench", "planning", "--scenes", str(scenes), "--seed",
            str(seed), "--planner", "paper", "--workers", "2", "--quiet", "--out", str(out),
            *extra]  # fmt: skip


def outcomes(folder: Path) -> list[tuple]:
    rows = [json.loads(line) for line in (folder / "scenes.jsonl").read_text().splitlines()]
    return [(r["index"], r["seed"], r["success"], r["reason"]) for r in rows]


def killed_and_resumed(args, rng: np.random.Generator) -> dict:
    """Start, kill at a random moment, resume, ... until a run finishes on its own."""
    out = args.out / "killed"
    kills, runs = 0, 0
    while True:
        extra = ("--resume",) if runs else ()
        run = subprocess.Popen(planning_command(args.scenes, args.seed, out, *extra))
        runs += 1
        if kills < args.kills:
            try:
                run.wait(timeout=float(rng.uniform(args.min_wait, args.max_wait)))
            except subprocess.TimeoutExpired:
                os.kill(run.pid, signal.SIGKILL)
                run.wait()
                kills += 1
                continue
        if run.wait() == 0:
            break
        raise RuntimeError(f"a resumed run failed with exit code {run.returncode}")
    rows = [json.loads(line) for line in (out / "scenes.jsonl").read_text().splitlines()]
    counts = Counter(r["index"] for r in rows)
    return {
        "kills": kills,
        "runs": runs,
        "scenes_lost": sum(1 for i in range(args.scenes) if i not in counts),
        "scenes_duplicated": sum(1 for c in counts.values() if c > 1),
        "folder": out,
    }


def worker_killed(args) -> dict:
    """Kill one of the pool's workers while the run goes on: the run must finish, the
    worker's scene recorded as crashed."""
    out = args.out / "worker-killed"
    rows = out / "scenes.jsonl"
    run = subprocess.Popen(planning_command(args.scenes, args.seed, out))
    children: list[str] = []
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and run.poll() is None:
        # once a scene is on disk the pool's workers are running scenes
        if rows.exists() and rows.read_text().count("\n") >= 1:
            found = subprocess.run(["pgrep", "-P", str(run.pid)], capture_output=True, text=True)
            children = found.stdout.split()
            if children:
                break
        time.sleep(0.2)
    killed = 0
    for pid in children[:1]:
        os.kill(int(pid), signal.SIGKILL)
        killed += 1
    code = run.wait()
    reasons = Counter(r[3] for r in outcomes(out)) if code == 0 else {}
    return {"workers_killed": killed, "exit_code": code, "reasons": dict(reasons)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--kills", type=int, default=20)
    parser.add_argument("--min-wait", type=float, default=4.0, help="s before a kill, at least")
    parser.add_argument("--max-wait", type=float, default=12.0, help="s before a kill, at most")
    parser.add_argument("--rng-seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("results/faults"))
    parser.add_argument("--worker-kill-only", action="store_true", help="only the worker kill")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    if args.worker_kill_only:
        print(json.dumps(worker_killed(args), indent=2))
        return 0
    started = time.perf_counter()
    faults = killed_and_resumed(args, np.random.default_rng(args.rng_seed))
    whole = args.out / "whole"
    subprocess.run(planning_command(args.scenes, args.seed, whole), check=True)
    differ = sum(a != b for a, b in zip(outcomes(faults.pop("folder")), outcomes(whole)))
    report = {
        **faults,
        "outcomes_differing_from_whole_run": differ,
        "worker_kill": worker_killed(args),
        "scenes": args.scenes,
        "seed": args.seed,
        "wall_time_s": time.perf_counter() - started,
    }
    (args.out / "faults.json").write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
