"""Planning runs' success by the target's port: where along the switch the loop fails.

Reads ``tabgrasp bench planning`` output folders (their ``scenes.jsonl``; one planner) and
counts, per target port, the scenes, the successes and the targets whose detected k5 is
within 0.9 mm (the goal the gripper ended on, :func:`compare_planning_runs.k5_within`; runs
on the simulator's goals have none), and the same for the edge ports (the three at either end
of the row) against the others. JSON and a bar chart.

    .venv/bin/python benchmarks/loop_success_by_port.py \\
        results/planning-200-parametric-detected-v8 results/planning-200-s1-detected-v8 \\
        --out results/loop-by-port-v8-detected
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from compare_planning_runs import k5_within, load_run
from tabgrasp.data.pulltabs import ROW_PORTS, is_edge_port


def summarise(records: list[dict], row_ports: int = ROW_PORTS) -> dict:
    """Per port and per place (edge / middle): scenes, successes, k5 within 0.9 mm."""
    ports = [
        {"port": p, "scenes": 0, "successes": 0, "k5_within_0_9_mm": 0} for p in range(row_ports)
    ]
    places = {
        name: {"scenes": 0, "successes": 0, "k5_within_0_9_mm": 0} for name in ("edge", "middle")
    }
    for record in records:
        port = int(record["target_port"])
        if not 0 <= port < row_ports:
            raise ValueError(f"target port {port} outside a row of {row_ports}")
        for row in (ports[port], places["edge" if is_edge_port(port, row_ports) else "middle"]):
            row["scenes"] += 1
            row["successes"] += bool(record["success"])
            row["k5_within_0_9_mm"] += k5_within(record)
    for row in [*ports, *places.values()]:
        row["success_rate"] = row["successes"] / row["scenes"] if row["scenes"] else None
    failures = sum(r["scenes"] - r["successes"] for r in places.values())
    edge_failures = places["edge"]["scenes"] - places["edge"]["successes"]
    return {
        "scenes": len(records),
        "ports": ports,
        "places": places,
        "edge_share_of_failures": edge_failures / failures if failures else None,
    }


def _percent(share: float | None) -> str:
    return "-" if share is None else f"{share:.1%}"


def plot(summary: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ports = summary["ports"]
    x = [row["port"] for row in ports]
    rates = [row["success_rate"] or 0.0 for row in ports]
    colours = ["tab:red" if is_edge_port(p, len(ports)) else "tab:blue" for p in x]
    figure, axis = plt.subplots(figsize=(8, 3.5))
    axis.bar(x, rates, color=colours)
    for port, row in zip(x, ports):
        axis.text(port, 0.02, str(row["scenes"]), ha="center", fontsize=7, color="white")
    axis.set_xticks(x)
    axis.set_xlabel("target port (red: the three at either end; white: scenes)")
    axis.set_ylabel("loop success")
    axis.set_ylim(0, 1)
    places = summary["places"]
    axis.set_title(
        f"edge {_percent(places['edge']['success_rate'])} of {places['edge']['scenes']}, "
        f"middle {_percent(places['middle']['success_rate'])} of {places['middle']['scenes']}"
    )
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, nargs="+")
    parser.add_argument("--planner", default="tabgrasp")
    parser.add_argument("--out", type=Path, default=Path("results/loop-by-port"))
    args = parser.parse_args()
    records = [r for run in args.runs for r in load_run(run, args.planner).values()]
    summary = summarise(records)
    summary["runs"] = [str(run) for run in args.runs]
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    plot(summary, args.out / "success_by_port.png")
    places = summary["places"]
    print(
        f"edge ports {places['edge']['successes']}/{places['edge']['scenes']}, middle "
        f"{places['middle']['successes']}/{places['middle']['scenes']}; edge share of failures "
        f"{_percent(summary['edge_share_of_failures'])}"
    )


if __name__ == "__main__":
    main()
