"""The pull tab perception benchmark (``tabgrasp bench pulltabs``): detections against the truth.

Scenes are ``make_scene(scene_seed(seed, i), SceneConfig(tab_model="parametric"))``
(:func:`tabgrasp.bench.scene_seed`: two-word seed keys, never those of the training data,
whose seeds are keyed by four words; the run also checks the scene seeds against those the
shipped weights record). Every transceiver's tab (loop or solid, 30-45 mm, bent by up to
30 degrees either way, black / blue / beige / purple) is looked at in turn (``--ports target``:
only each scene's target tab, the one the planning loop reaches for), as the robot would:
the rig goes in front of what the switch model says, the port's hinge ``h``, at
``gantry_pose(h + (0, -37.5 mm, 0), distance, (0, height))``, and takes a stereo pair with
an appearance (cable colours, panel, light) drawn from the scene seed.
:func:`tabgrasp.perception.detect_pulltab` then runs on the two images, cameras and ``h``.
With ``--extra-height`` (always) or also ``--second-look-below`` (only when that detection is
unsure) the rig takes more pairs, each detected on its own and merged
(:func:`look_and_detect`).

Metrics (only here is the simulator's truth read):

* 2D key point error (px): detected vs the projection of the true k1..k5, each view, after
  the first prompt and after refinement;
* segmentation IoU of the first and refined masks against the tab's own pixels;
* 3D key point error (mm) of the triangulated points, per key point, median and p95, for
  the refined points and for the first-prompt points triangulated the same way; and split
  over the world axes (x across, y along the view: the depth the stereo pair measures,
  z up), median of the absolute value and mean (bias);
* failures: tabs not found, key points rejected by the reprojection check;
* time per tab: :func:`detect_pulltab` wall time (networks + triangulation, no rendering).

Breakdowns by colour (black or not), bend (``|bend| >= 20`` degrees: strong), style, the
target tab, and the port's place in the row (the three at either end against the others).
``summary.json``, ``tabs.json`` (every tab) and ``detections.png`` go to ``out``.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import time
from pathlib import Path

import numpy as np

from .._environment import describe_environment, torch_threads
from ..execution import Backend
from ..perception.pulltab import describe_model
from ..perception.pulltab.look import look_and_detect, look_poses
from ..sim import SceneConfig, SimulatedRobot, make_scene, random_appearance
from ..switch import port_hinge
from .planning import scene_seed
from .plots import detection_panel, pick_panels, plot_detections
from .pulltab_config import PullTabBenchConfig, TruthSegmenter
from .pulltab_records import tab_record, truth_crop_masks
from .pulltab_summary import read_tab_rows, summarize_pulltabs
from .runner import run_jobs

__all__ = [
    "PullTabBenchConfig",
    "TruthSegmenter",
    "benchmark_ports",
    "benchmark_views",
    "read_tab_rows",
    "run_pulltabs",
    "summarize_pulltabs",
]

_APPEARANCE_TAG = 0x62746162  # "btab"
_PANELS = 12


def look_at_port(scene, hinge: np.ndarray, config: PullTabBenchConfig, appearance) -> list:
    """The views the robot takes of one port: the rig in front of the nominal tip at
    ``config.height`` and at each of ``config.extra_heights`` (2 views per pose)."""
    offsets = [(0.0, config.height)] + [(0.0, height) for height in config.extra_heights]
    robot = SimulatedRobot(scene, config.rig, appearance)
    return [
        view for pose in look_poses(hinge, config.distance, offsets) for view in robot.capture(pose)
    ]


def benchmark_ports(index: int, seed: int, max_tabs: int | None, target_only: bool = False):
    """The ports of benchmark scene ``index`` as the robot meets them, one after another.

    With ``target_only`` just the scene's target port, with the appearance it has among all
    ports (each port's is drawn in turn from the benchmark's stream).

    Yields
    ------
    scene, tab, hinge, appearance
        The scene, the tab's index, its port's hinge and the appearance of this port's look
        (each port its own, drawn from the benchmark's stream).
    """
    scene = make_scene(scene_seed(seed, index), SceneConfig(tab_model="parametric"))
    tab_rgb = np.array([t.rgb for t in scene.tab_params])
    rng = np.random.default_rng([_APPEARANCE_TAG, seed, index])
    for tab, column in enumerate(scene.occupied_ports[:max_tabs]):
        appearance = dataclasses.replace(
            random_appearance(int(rng.integers(2**31)), scene.n_cables, keep_target_red=False),
            tab_rgb=tab_rgb,
        )
        if target_only and tab != scene.target_cable:
            continue
        yield scene, tab, port_hinge(scene, column), appearance


def benchmark_views(index: int, seed: int, config: PullTabBenchConfig, max_tabs: int | None):
    """:func:`benchmark_ports` with each port's views (:func:`look_at_port`).

    Yields
    ------
    scene, tab, hinge, views
    """
    for scene, tab, hinge, appearance in benchmark_ports(index, seed, max_tabs):
        yield scene, tab, hinge, look_at_port(scene, hinge, config, appearance)


def _scene_tabs(index: int, seed: int, config: PullTabBenchConfig, models) -> list[dict]:
    """Detect every tab of one benchmark scene; returns the per-tab records, each with its
    picture panel as ``_panel`` (not written to the rows file)."""
    segmenter = models[0]
    records = []
    ports = benchmark_ports(
        index, seed, config.max_tabs_per_scene, target_only=config.ports == "target"
    )
    for scene, tab, hinge, appearance in ports:

        def set_true_masks(views, tab=tab, hinge=hinge):
            crop_masks = truth_crop_masks(views, tab, hinge, config.detection.crop_size)
            segmenter.set_crops(crop_masks if crop_masks is not None else np.zeros((0, 1, 1)))

        hook = set_true_masks if config.masks == "truth" else None
        capture = SimulatedRobot(scene, config.rig, appearance).capture
        look = look_and_detect(capture, hinge, config.look, models, hook)
        views, detection = look.views, look.detection
        record = tab_record(scene, tab, views, detection, look.seconds)
        record["poses"] = look.poses
        # Wall time depends on whoever else uses the CPU; process time (all threads) less so.
        record["cpu_seconds"] = look.cpu_seconds
        record.update(scene_index=index, scene_seed=scene.seed, target=tab == scene.target_cable)
        record["_panel"] = detection_panel(views[0], detection, scene.keypoints[tab])
        records.append(record)
    return records


def scene_tab_rows(
    index: int, seed: int, config: PullTabBenchConfig, weights: tuple, models=None
) -> list[dict]:
    """One job of :func:`run_pulltabs`: :func:`_scene_tabs` with ``models``, or (None) the
    models of ``weights`` (segmenter file or None, key point files) loaded once per worker."""
    return _scene_tabs(index, seed, config, models or _worker_models(config, weights))


@functools.lru_cache(maxsize=2)
def _worker_models(config: PullTabBenchConfig, weights: tuple):
    from ..perception.pulltab import load_trained_models

    return _load_models(config, *load_trained_models(weights[0], list(weights[1])))


def _load_models(config: PullTabBenchConfig, segmenter, keypoint_model):
    from ..models.keypoints import KeypointEnsemble
    from ..models.pulltab_seg import PullTabSegmenter

    if config.masks == "truth":
        segmenter = TruthSegmenter()
    elif segmenter is None:
        segmenter = PullTabSegmenter.load()
    keypoint_model = KeypointEnsemble.load() if keypoint_model is None else keypoint_model
    keypoint_model.flip_average = config.flip_average
    return segmenter, keypoint_model


def _trained_scene_seeds(models) -> set[int]:
    seeds: set[int] = set()
    for model in models:
        if hasattr(model, "members"):  # an ensemble: its members' data
            seeds |= _trained_scene_seeds(model.members)
            continue
        metadata = (getattr(model, "header", {}) or {}).get("metadata", {})
        for key in ("train_scene_seeds", "heldout_scene_seeds"):
            seeds.update(int(s) for s in metadata.get(key, []))
    return seeds


def run_pulltabs(
    n_scenes: int,
    seed: int,
    out: str | Path | None = None,
    config: PullTabBenchConfig | None = None,
    segmenter=None,
    keypoint_model=None,
    progress: bool = True,
    resume: bool = False,
    segmenter_weights: str | Path | None = None,
    keypoint_weights=None,
    workers: int = 1,
    backend: Backend | str | None = None,
    scene_timeout_s: float | None = None,
) -> dict:
    """Run the benchmark on ``n_scenes`` scenes (every tab of each).

    Parameters
    ----------
    n_scenes : int
    seed : int
        Benchmark seed (scene ``i`` is ``scene_seed(seed, i)``).
    out : path, optional
        Directory for ``summary.json``, ``tabs.json`` and ``detections.png``.
    config : PullTabBenchConfig, optional
    segmenter, keypoint_model : optional
        Models in memory (only where the scenes run in this process: one local worker).
        Default: those of the weights files, else the shipped ones.
    progress : bool
    resume : bool
        Keep the rows of a killed run in ``out / "tabs.jsonl"`` (written as each scene
        finishes) and run the scenes they lack; the picture shows the new scenes' tabs.
    segmenter_weights : path, optional
        A trained pull tab segmenter, loaded by each worker (default: the shipped one).
    keypoint_weights : path or sequence of paths, optional
        Trained key point models (several: their ensemble; default: the shipped pair).
    workers : int
        Scenes at once: local processes (1: this one, with no guard against a crash) or Ray
        tasks. A scene whose worker dies (a segfault, an OOM kill) gets one row
        ``{"scene_index", "scene_seed", "reason": "crashed"}`` in place of its tabs' rows,
        and the run goes on; the summary lists such scenes under ``failed_scenes``.
    backend : tabgrasp.execution.Backend or str, optional
        Local worker processes (the default) or Ray tasks.
    scene_timeout_s : float, optional
        With workers: a scene running longer than this (s) gets such a row with
        ``"reason": "timeout"``.

    Returns
    -------
    dict
        The summary (also written to ``out``).

    Raises
    ------
    ValueError
        A benchmark scene is one the models were trained or validated on, or models in
        memory are given for scenes that run elsewhere.
    """
    if isinstance(n_scenes, bool) or not isinstance(n_scenes, int) or n_scenes < 1:
        raise ValueError(f"n_scenes must be a positive int, got {n_scenes!r}")
    config = PullTabBenchConfig() if config is None else config
    backend = Backend.of(backend)
    in_memory = segmenter is not None or keypoint_model is not None
    if in_memory and (workers != 1 or backend.name != "local"):
        raise ValueError(
            "models in memory run only in this process (workers=1, local backend); "
            "give segmenter_weights / keypoint_weights: each worker loads them itself"
        )
    if isinstance(keypoint_weights, (str, Path)):
        keypoint_weights = [keypoint_weights]
    weights = (
        None if segmenter_weights is None else str(segmenter_weights),
        tuple(str(path) for path in keypoint_weights or ()),
    )
    if in_memory:
        models = _load_models(config, segmenter, keypoint_model)
    else:  # also the checks' copy, and the in-process worker's
        models = _worker_models(config, weights)
    seeds = [scene_seed(seed, i) for i in range(n_scenes)]
    overlap = _trained_scene_seeds(models) & set(seeds)
    if overlap:
        raise ValueError(f"benchmark scenes {sorted(overlap)} were used to train the models")
    from tqdm import tqdm

    started = time.perf_counter()
    cluster = backend.describe()  # as the run starts (a node may leave during it)
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
    bar = tqdm(total=n_scenes, desc="scenes", disable=not progress)

    def on_failure(index: int, reason: str) -> list[dict]:
        return [{"scene_index": index, "scene_seed": seeds[index], "reason": reason}]

    rows = run_jobs(
        [(i, seed, config, weights, models if in_memory else None) for i in range(n_scenes)],
        scene_tab_rows,
        on_failure,
        workers=workers,
        rows_path=None if out is None else out / "tabs.jsonl",
        resume=resume,
        timeout_s=scene_timeout_s,
        progress=bar.update,
        backend=backend,
    )
    bar.close()
    panels = pick_panels(rows, _PANELS)
    summary = summarize_pulltabs(rows)
    # the tabs that took the extra heights' pairs too (the second look)
    summary["tabs_with_extra_height_poses"] = sum(r.get("poses", 1) > 1 for r in rows)
    summary["run"] = {
        "scenes": n_scenes,
        "seed": seed,
        "workers": workers,
        "backend": cluster,
        "scene_seeds": seeds,
        "config": {
            "distance": config.distance,
            "height": config.height,
            "extra_heights": list(config.extra_heights),
            "second_look_below": config.second_look_below,
            "masks": config.masks,
            "max_tabs_per_scene": config.max_tabs_per_scene,
            "ports": config.ports,
            "flip_average": config.flip_average,
            "torch_threads": torch_threads(),
            "detection": dataclasses.asdict(config.detection),
        },
        "models": [describe_model(m) for m in models],
        "environment": describe_environment(torch_threads()),
        "wall_time_s": time.perf_counter() - started,
    }
    if out is not None:
        (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
        (out / "tabs.json").write_text(json.dumps(rows, indent=1) + "\n")
        plot_detections(panels, out / "detections.png")
    return summary
