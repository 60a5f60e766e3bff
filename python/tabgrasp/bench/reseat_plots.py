"""The reseat benchmark's picture: the stage funnel of every planner."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def plot_funnel(summary: dict, path: Path) -> None:
    """Per planner, the share of trials that passed every stage up to each one (Wilson 95 %
    bars), and success per target port."""
    stages = summary["stages"]
    planners = summary["planners"]
    figure, (left, right) = plt.subplots(
        1, 2, figsize=(14, 4.8), gridspec_kw={"width_ratios": [3, 2]}
    )
    width = 0.8 / max(len(planners), 1)
    positions = np.arange(len(stages))
    for k, (name, row) in enumerate(planners.items()):
        n = max(row["scenes"], 1)
        rates = np.array([row["funnel"][s]["reached"] / n for s in stages])
        bounds = np.array([row["funnel"][s]["wilson_95"] for s in stages])
        left.bar(
            positions + k * width,
            100 * rates,
            width,
            yerr=100 * np.abs(bounds.T - rates),
            capsize=3,
            label=name,
        )
        ports = sorted(int(p) for p in row["success_per_port"])
        right.plot(
            ports, [100 * row["success_per_port"][str(p)] for p in ports], marker="o", label=name
        )
    left.set_xticks(positions + 0.4 - 0.5 * width, stages, rotation=20)
    left.set_ylabel("trials through this stage (%)")
    left.set_ylim(0, 102)
    left.legend(loc="lower left")
    right.set_xlabel("target port (top-row column)")
    right.set_ylabel("reseated without harm (%)")
    right.set_ylim(0, 102)
    right.set_xticks(range(18))
    run = summary["run"]
    figure.suptitle(
        f"reseat: {run.get('n_scenes')} scenes, seed {run.get('seed')}, {run.get('physics')}"
    )
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
