"""Ray against the local pool on this machine, side by side: the planning benchmark's wall
time with each backend, Ray with 1 and 2 workers, and a two-node cluster (two raylets on
127.0.0.1) with one node stopped mid-run.

    .venv/bin/python benchmarks/bench_ray.py --scenes 200 --out results/ray

Writes ``ray.json``: per run the command's wall time (process start to exit: start-up,
connection and summary included) and the run's own ``wall_time_s``; the Ray / local ratios;
the same outcomes scene by scene (target: identical); the core-hours of 1,000 scenes of the
integrated run (detected goals, perceived cables) from a few scenes; for the two-node run
the CPU-seconds each node was seen busy before and after the stop (sampled every 0.5 s) and
the scenes lost (target 0). Runs alternate local and Ray so that other load on the machine
falls on both.
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import subprocess
import sys
import threading
import time
from pathlib import Path

from tabgrasp.bench.runner import read_rows
from tabgrasp.execution.ray_tasks import start_node, stop_node

MAIN = "import sys; from tabgrasp.cli import main; sys.exit(main())"


def planning(scenes: int, out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-c", MAIN, "bench", "planning", "--scenes", str(scenes), "--seed",
            "0", "--planner", "tabgrasp", "--quiet", "--out", str(out), *extra]  # fmt: skip


def timed(command: list[str], name: str) -> subprocess.Popen:
    started = time.perf_counter()
    process = subprocess.Popen(command)
    process.name, process.started = name, started
    return process


def finish(process, runs: dict, out: Path) -> None:
    if process.wait() != 0:
        raise RuntimeError(f"{process.name} exited with {process.returncode}")
    summary = json.loads((out / process.name / "summary.json").read_text())
    run = summary["run"]
    runs[process.name] = {
        "command_wall_s": time.perf_counter() - process.started,
        "run_wall_s": run["wall_time_s"],
        "backend": run["backend"],
        "workers": run["workers"],
        # per scene, the seconds its worker spent (build, plan, simulate, perceive)
        "core_s_per_scene": sum(p["total_wall_time_s"] for p in summary["planners"].values())
        / run["n_scenes"],
    }
    print(process.name, json.dumps(runs[process.name]), flush=True)


def run(command, name, runs, out):
    finish(timed(command, name), runs, out)


def outcomes(folder: Path, scenes: int) -> list[tuple]:
    rows = [r for r in read_rows(folder / "scenes.jsonl") if r["index"] < scenes]
    return sorted((r["index"], r["seed"], r["success"], r["reason"]) for r in rows)


def busy_per_node(stop: threading.Event, samples: list, address: str) -> None:
    """Busy CPUs of each node every 0.5 s (a driver of its own on the cluster)."""
    import ray
    from ray._private.state import available_resources_per_node, total_resources_per_node

    ray.init(address=address, logging_level="ERROR")
    while not stop.is_set():
        total, free = total_resources_per_node(), available_resources_per_node()
        busy = {node: cpus.get("CPU", 0) - free.get(node, {}).get("CPU", 0)
                for node, cpus in total.items()}  # fmt: skip
        samples.append((time.perf_counter(), busy))
        stop.wait(0.5)
    ray.shutdown()


def two_nodes(args, runs: dict) -> dict:
    """Head (1 CPU) + a second node (1 CPU); the second stopped once a third of the rows
    are in; every scene must still be there, each with the local run's outcome."""
    head, address = start_node(args.out / "ray-2", 1, resources={"head_node": 1})
    second, _ = start_node(args.out / "ray-2", 1, head=address, resources={"second_node": 1})
    samples: list = []
    stop = threading.Event()
    monitor = threading.Thread(target=busy_per_node, args=(stop, samples, address))
    monitor.start()
    name = "ray-two-nodes-w2"
    process = timed(planning(args.two_node_scenes, args.out / name, "--workers", "2",
                             "--backend", "ray", "--address", address), name)  # fmt: skip
    rows = args.out / name / "scenes.jsonl"
    while process.poll() is None:
        if rows.exists() and len(rows.read_text().splitlines()) >= args.two_node_scenes // 3:
            break
        time.sleep(0.2)
    stopped_at = time.perf_counter()
    stop_node(second)
    finish(process, runs, args.out)
    stop.set()
    monitor.join()
    stop_node(head)
    nodes = sorted({node for _, busy in samples for node in busy})
    seconds = {
        node: {
            "before_stop_cpu_s": 0.5 * sum(b.get(node, 0) for t, b in samples if t < stopped_at),
            "after_stop_cpu_s": 0.5 * sum(b.get(node, 0) for t, b in samples if t >= stopped_at),
        }
        for node in nodes
    }
    kept = read_rows(rows)
    local = outcomes(args.out / "local-w2-a", args.two_node_scenes)
    return {
        "stopped_after_s": stopped_at - process.started,
        "busy_per_node": seconds,
        "scenes": len({r["index"] for r in kept}),
        "scenes_lost": args.two_node_scenes - len({r["index"] for r in kept}),
        "failure_rows": sum(r["reason"] in ("crashed", "timeout") for r in kept),
        "outcomes_as_local": outcomes(args.out / name, args.two_node_scenes) == local,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=200)
    parser.add_argument("--two-node-scenes", type=int, default=100)
    parser.add_argument("--cost-scenes", type=int, default=6, help="integrated runs' scenes")
    parser.add_argument("--out", type=Path, default=Path("results/ray"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    token = args.out / "token"  # the clusters' token; Ray reads the file this names
    token.write_text(secrets.token_hex(32))
    os.environ["RAY_AUTH_TOKEN_PATH"] = str(token.resolve())
    os.environ.pop("RAY_ADDRESS", None)
    runs: dict = {}
    head, address = start_node(args.out / "ray-1", 2)
    ray_args = ("--backend", "ray", "--address", address)
    try:
        for attempt in ("a", "b"):  # alternate, so drifting load falls on both
            run(planning(args.scenes, args.out / f"local-w2-{attempt}", "--workers", "2"),
                f"local-w2-{attempt}", runs, args.out)  # fmt: skip
            run(planning(args.scenes, args.out / f"ray-w2-{attempt}", "--workers", "2",
                         *ray_args), f"ray-w2-{attempt}", runs, args.out)  # fmt: skip
        run(planning(args.scenes, args.out / "ray-w1", "--workers", "1", *ray_args),
            "ray-w1", runs, args.out)  # fmt: skip
        for perception in ("local-learned", "global-learned"):  # the integrated run's cost
            name = f"cost-{perception}"
            run(planning(args.cost_scenes, args.out / name, "--workers", "2", "--tabs",
                         "parametric", "--goals", "detected", "--perception", perception,
                         *ray_args), name, runs, args.out)  # fmt: skip
    finally:
        stop_node(head)
    # Ray's own cluster of this machine, started by the command (no --address).
    run(planning(args.scenes, args.out / "ray-own-cluster-w2", "--workers", "2", "--backend",
                 "ray"), "ray-own-cluster-w2", runs, args.out)  # fmt: skip
    local = outcomes(args.out / "local-w2-a", args.scenes)
    same = {
        name: outcomes(args.out / name, args.scenes) == local
        for name in runs
        if not name.startswith("cost-")
    }
    result = {"scenes": args.scenes, "runs": runs, "outcomes_as_local_w2": same}
    result["two_nodes"] = two_nodes(args, runs)

    def ratio(a: str, b: str, key: str = "command_wall_s") -> float:
        return sum(runs[f"{a}-{x}"][key] for x in "ab") / sum(runs[f"{b}-{x}"][key] for x in "ab")

    result["ratios"] = {
        "ray_w2_over_local_w2_command": ratio("ray-w2", "local-w2"),
        "ray_w2_over_local_w2_run": ratio("ray-w2", "local-w2", "run_wall_s"),
        "ray_w1_over_ray_w2_run": runs["ray-w1"]["run_wall_s"]
        / (0.5 * (runs["ray-w2-a"]["run_wall_s"] + runs["ray-w2-b"]["run_wall_s"])),
        "ray_own_cluster_over_local_w2_command": runs["ray-own-cluster-w2"]["command_wall_s"]
        / (0.5 * (runs["local-w2-a"]["command_wall_s"] + runs["local-w2-b"]["command_wall_s"])),
    }
    result["core_hours_per_1000_scenes"] = {
        name: 1000 * runs[name]["core_s_per_scene"] / 3600
        for name in runs
        if name.startswith("cost-") or name == "local-w2-a"
    }
    (args.out / "ray.json").write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps(result["ratios"], indent=1), json.dumps(result["two_nodes"], indent=1))


if __name__ == "__main__":
    main()
