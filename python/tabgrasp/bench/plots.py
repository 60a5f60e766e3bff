"""Pictures of benchmark results and of single executed scenes."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def plot_summary(summary: dict, path: Path) -> None:
    """Success rate per planner (with Wilson 95 % bars) and success per target port."""
    planners = summary["planners"]
    names = list(planners)
    figure, (left, right) = plt.subplots(
        1, 2, figsize=(13, 4.5), gridspec_kw={"width_ratios": [1, 2]}
    )
    rates = np.array([planners[n]["success_rate"] for n in names])
    bounds = np.array([planners[n]["wilson_95"] for n in names])
    left.bar(names, 100 * rates, color="tab:blue", yerr=100 * np.abs(bounds.T - rates), capsize=4)
    left.axhline(92.6, color="tab:red", linestyle="--", label="paper (92.6 %)")
    left.set_ylabel("success (%)")
    left.set_ylim(0, 100)
    left.legend(loc="lower right")
    left.tick_params(axis="x", rotation=30)
    for name in names:
        ports = sorted(int(p) for p in planners[name]["success_per_port"])
        values = [100 * planners[name]["success_per_port"][str(p)] for p in ports]
        right.plot(ports, values, marker="o", label=name)
    right.axhline(90, color="gray", linestyle=":", label="90 %")
    right.set_xlabel("target port (top-row column)")
    right.set_ylabel("success (%)")
    right.set_ylim(0, 102)
    right.set_xticks(range(18))
    right.legend(loc="lower right", fontsize=8)
    run = summary["run"]
    figure.suptitle(f"{run.get('n_scenes')} scenes, seed {run.get('seed')}")
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def plot_scene(
    scene,
    before: list[np.ndarray],
    after: list[np.ndarray],
    record: dict,
    trajectory: np.ndarray | None,
    path: Path,
) -> None:
    """Side (y-z) and front (x-z) views of the cables before and after, the path and the gripper."""
    figure, axes = plt.subplots(1, 2, figsize=(13, 5.5))
    for axis, (i, j), title in zip(axes, [(1, 2), (0, 2)], ["side view (y-z)", "front view (x-z)"]):
        for index, (start, end) in enumerate(zip(before, after)):
            colour = "tab:red" if index == scene.target_cable else "tab:blue"
            axis.plot(start[:, i] * 1e3, start[:, j] * 1e3, color=colour, alpha=0.25, lw=1)
            axis.plot(end[:, i] * 1e3, end[:, j] * 1e3, color=colour, lw=1.5)
        if trajectory is not None:
            axis.plot(
                trajectory[:, i] * 1e3,
                trajectory[:, j] * 1e3,
                color="tab:green",
                lw=2,
                label="trajectory",
            )
        for tip, style in [(scene.p0, ":"), (scene.gripper_tip, "-")]:
            low, high = scene.gripper_box(tip)
            axis.add_patch(
                plt.Rectangle(
                    (low[i] * 1e3, low[j] * 1e3),
                    (high[i] - low[i]) * 1e3,
                    (high[j] - low[j]) * 1e3,
                    fill=False,
                    ls=style,
                    color="black",
                )
            )
        k = scene.keypoints[scene.target_cable]
        axis.plot(k[:, i] * 1e3, k[:, j] * 1e3, "o", color="darkred", ms=3, label="tab k1..k5")
        axis.plot(
            scene.pp[i] * 1e3, scene.pp[j] * 1e3, "*", color="gold", ms=12, mec="k", label="p_p"
        )
        crop_low = (scene.crop_center - scene.crop_size / 2) * 1e3
        axis.add_patch(
            plt.Rectangle(
                (crop_low[i], crop_low[j]),
                scene.crop_size[i] * 1e3,
                scene.crop_size[j] * 1e3,
                fill=False,
                ls="--",
                color="gray",
            )
        )
        axis.set_xlabel("xyz"[i] + " (mm)")
        axis.set_ylabel("xyz"[j] + " (mm)")
        axis.set_title(title)
        axis.set_aspect("equal")
        centre = scene.crop_center * 1e3
        half = max(scene.crop_size[i], scene.crop_size[j]) * 1e3 * 0.75
        axis.set_xlim(centre[i] - half, centre[i] + half)
        axis.set_ylim(centre[j] - half * 0.7, centre[j] + half * 0.7)
    axes[0].legend(loc="lower left", fontsize=8)
    figure.suptitle(
        f"scene seed {scene.seed}, port {scene.target_port}, {record['planner']}: "
        f"{record['reason']} (tip error {record.get('tip_error', float('nan')) * 1e3:.2f} mm, "
        f"above: {record.get('obstacles_above')})"
    )
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def plot_reconstruction(lines, perceived, title: str, path: Path) -> None:
    """Reconstructed points and traced cables over the true centre lines, seen from the
    front (x-z) and from above (x-y), plus one camera image with its mask outline.

    Parameters
    ----------
    lines : list of (K_i, 3) arrays
        True centre lines (world, m).
    perceived : tabgrasp.bench.perception.Perceived
    """
    figure, axes = plt.subplots(1, 3, figsize=(17, 4.8), gridspec_kw={"width_ratios": [3, 3, 2]})
    points = 1e3 * perceived.points
    for axis, (a, b), label in ((axes[0], (0, 2), "z (mm)"), (axes[1], (0, 1), "y (mm)")):
        axis.scatter(points[:, a], points[:, b], s=0.3, color="0.6", label="reconstructed")
        for line in lines:
            if len(line):
                axis.plot(1e3 * line[:, a], 1e3 * line[:, b], color="black", lw=0.8)
        if perceived.tracing is not None:
            for index, cable in enumerate(perceived.tracing.cables):
                curve = 1e3 * cable.points
                axis.plot(curve[:, a], curve[:, b], lw=2, alpha=0.8, color=f"C{index % 10}")
        axis.set_xlabel("x (mm)")
        axis.set_ylabel(label)
        axis.set_aspect("equal")
    axes[0].set_title("front: truth (black), points (grey), traced cables (colour)")
    axes[1].set_title("from above")
    view = perceived.views[0]
    axes[2].imshow(view.rgb)
    axes[2].contour(perceived.masks[0], levels=[0.5], colors="lime", linewidths=0.5)
    axes[2].set_title("reference view and its cable mask")
    axes[2].axis("off")
    figure.suptitle(title)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def detection_panel(view, detection, truth: np.ndarray, size: int = 160) -> dict:
    """What :func:`tabgrasp.bench.plots.plot_detections` draws of one tab: the left view's
    crop (the detection's, else around the true key points) and the points in it."""
    if detection.crop_origins.size:
        origin = detection.crop_origins[0].astype(int)
    else:
        origin = (np.nanmean(view.camera.project(truth), axis=0) - size // 2).astype(int)
    u0, v0 = np.maximum(origin, 0)
    window = (slice(v0, v0 + size), slice(u0, u0 + size))
    return {
        "rgb": view.rgb[window].copy(),
        "mask": detection.masks[0][window].copy() if detection.masks else None,
        "truth": view.camera.project(truth) - (u0, v0),
        "first": detection.first_keypoints_2d[0] - (u0, v0),
        "refined": detection.keypoints_2d[0] - (u0, v0),
    }


def pick_panels(rows: list[dict], count: int) -> list:
    """``(panel, row)`` of the run's first tabs, then of black ones, up to ``count``, each
    panel taken out of its row (``_panel``; rows read back on resume have none)."""
    panels: list = []
    for row in rows:
        panel = row.pop("_panel", None)
        if panel is not None and len(panels) < count:
            if len(panels) < count // 2 or row["black"]:
                panels.append((panel, row))
    return panels


def plot_detections(panels: list, path: Path) -> None:
    """Left-view crops with the true (green), first (yellow) and refined (red) key points.

    ``panels`` holds ``(panel, record)`` pairs: ``panel`` the crop ``rgb``, the refined
    ``mask`` in it (or None) and the ``truth``, ``first`` and ``refined`` (5, 2) key point
    pixels in crop coordinates; ``record`` the tab's row.
    """
    if not panels:
        return
    columns = 4
    rows = int(np.ceil(len(panels) / columns))
    figure, axes = plt.subplots(rows, columns, figsize=(4 * columns, 4 * rows), squeeze=False)
    for axis in axes.ravel():
        axis.axis("off")
    for axis, (panel, record) in zip(axes.ravel(), panels):
        _draw_panel(axis, panel, record)
    figure.tight_layout()
    figure.savefig(path, dpi=80)
    plt.close(figure)


def _draw_panel(axis, panel: dict, record: dict) -> None:
    axis.imshow(panel["rgb"])
    if panel["mask"] is not None:
        axis.contour(panel["mask"], [0.5], colors="cyan")
    layers = (
        (panel["truth"], "o", "lime", "truth"),
        (panel["first"], "+", "yellow", "first"),
        (panel["refined"], "x", "red", "refined"),
    )
    for pixels, marker, colour, label in layers:
        local = np.asarray(pixels)
        axis.scatter(local[:, 0], local[:, 1], s=30, marker=marker, c=colour, label=label, lw=1.2)
    errors = record.get("error_3d_mm")
    text = "not found" if errors is None else f"k5 {errors[4]:.2f} mm, max {max(errors):.2f}"
    axis.set_title(
        f"scene {record['scene_index']} tab {record['tab_index']} {record['style']} "
        f"{'black ' if record['black'] else ''}bend {record['bend_deg']:.0f}\n{text}",
        fontsize=8,
    )
    axis.legend(fontsize=6, loc="lower right")
    axis.axis("off")
