"""The planning benchmark: N random scenes, several planners, one table of outcomes.

Each scene is built and settled once; every planner then starts from the same settled state
(``Scene.reset``), so planners are compared on identical scenes. Scenes run in worker
processes (``workers``); each worker builds its own MuJoCo models.

The workers are forked, unless this process has opened a GL context (rendered): a forked
child inherits the context (MuJoCo's renderer on EGL or OSMesa) without the threads behind
it, and its first render hangs. Such a process starts fresh interpreters (``spawn``) instead.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import multiprocessing
import os
import sys
import time
from collections import Counter
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from .._environment import describe_environment, torch_threads
from ..sim import SceneConfig, make_scene
from ..sim.render import has_rendered
from .perception import describe_cable_segmenter, make_observer, perception_config
from .stats import wilson_interval
from ..planning.loop import SIMULATOR, run_strategy
from ..planning.strategies import strategy


def scene_seed(seed: int, index: int) -> int:
    """Seed of the ``index``-th scene of a run with ``seed``: distinct runs share no scene."""
    return int(np.random.SeedSequence([seed, index]).generate_state(1)[0] >> 1)


def run_scene(
    seed: int,
    planners: Sequence[str],
    config: SceneConfig | None = None,
    perception: str | None = None,
    goals: str = "truth",
    segmenter_weights: str | Path | None = None,
    keypoint_weights: Sequence[str | Path] | str | Path | None = None,
) -> list[dict]:
    """Every planner on the scene built from ``seed``; one record per planner.

    ``perception`` (``local``, ``global``, ``local-learned``, ...) feeds the planners traced
    cables instead of the simulator's clouds (see :mod:`tabgrasp.bench.perception`);
    ``goals="detected"`` gives them p_p and p_f from the detected pull tab instead of the
    simulator's key points (see :mod:`tabgrasp.bench.goals`), with the shipped pull tab
    models or those of ``segmenter_weights`` / ``keypoint_weights`` (see
    :func:`tabgrasp.perception.load_pulltab_models`).
    """
    _check_goals(goals, config)
    weights = _weights_key(goals, segmenter_weights, keypoint_weights)
    # Models first: torch after a MuJoCo render crashes (see load_pulltab_models).
    goal_source = _goal_source(goals, weights)
    observer = _observer(perception)
    started = time.perf_counter()
    scene = make_scene(seed, config)
    build_time = time.perf_counter() - started
    estimate, goal_record = None, {}
    if goal_source is not None:
        estimate = goal_source(scene)
        goal_record = estimate.to_record()
    records = []
    for name in planners:
        started = time.perf_counter()
        if observer is not SIMULATOR:
            observer.last = None  # shared across scenes: no timings from the scene before
        if estimate is not None and not estimate.found:
            record = _not_found_record(name)
        else:
            planned, final_goal = _planned_scene(scene, estimate, goal_source, goals)
            record = run_strategy(
                planned,
                strategy(name),
                observer=observer,
                final_goal=final_goal,
                plan_correction_above=PLANNED_CORRECTION_ABOVE,
            )
        last = getattr(observer, "last", None)
        if last is not None:
            record["perception"] = perception
            record["perception_time_s"] = last.timings_s
        record.update(
            goal_record,
            seed=seed,
            target_port=scene.target_port,
            build_time_s=build_time,
            wall_time_s=time.perf_counter() - started,
        )
        records.append(record)
    return records


SECOND_LOOK_HEIGHT = 0.05  # m above the nominal tip: the second rig pose
# k1, k2 or k5 confidence under which detected-second-look looks again: chosen on the 30 seed-2
# pull tab scenes (k5 p95 2.45 mm at 0.1, 1.84 at 0.2 with 64 of 270 tabs looked at twice, the
# merge's angle check on; benchmarks/RESULTS.md section 4, "Where the k5 tail comes from")
SECOND_LOOK_BELOW = 0.2
#: The final look's rig poses (``--goals detected-final-look``), (sideways, height) m from the
#: nominal tip: the first pose (3 cm above) shifted 1 cm to either side, both always taken.
#: Chosen on the 200 scenes of seed 2 among 19 pose sets (benchmarks/final_look_poses.py;
#: RESULTS.md section 4, "The final look from two poses 1 cm to either side"): final k5
#: within 1 mm in 184 scenes against 174 with the first pose and the higher one when unsure.
FINAL_LOOK_POSES = ((-0.01, 0.03), (0.01, 0.03))
# goals -> (extra rig heights, second look only below this confidence; None: always)
_GOAL_LOOKS = {
    "detected": ((), None),
    "detected-two-poses": ((SECOND_LOOK_HEIGHT,), None),
    "detected-second-look": ((SECOND_LOOK_HEIGHT,), SECOND_LOOK_BELOW),
    "detected-final-look": ((SECOND_LOOK_HEIGHT,), SECOND_LOOK_BELOW),
}
# modes that look at the tab once more when the gripper has arrived (bench.goals.look_again)
_FINAL_LOOK_GOALS = frozenset({"detected-final-look"})
# a final-look correction longer than this (m) is planned, not a straight move: 2005377912 of
# seed 1 went from "obstacle above" to success; the 38 scenes of seeds 0, 1 corrected by more
# than 0.5 mm lost none (benchmarks/final_look_corrections.py, RESULTS.md section 4)
PLANNED_CORRECTION_ABOVE = 0.001
GOAL_SOURCES = ("truth", *_GOAL_LOOKS)


def _check_goals(goals: str, config: SceneConfig | None) -> None:
    if goals not in GOAL_SOURCES:
        raise ValueError(f"goals must be one of {GOAL_SOURCES}, got {goals!r}")
    if goals != "truth" and (config is None or config.tab_model != "parametric"):
        raise ValueError(
            f"goals={goals!r} needs scenes with parametric tabs (the detector's training "
            "data): SceneConfig(tab_model='parametric'), on the CLI --tabs parametric"
        )


def _weights_key(goals: str, segmenter_weights, keypoint_weights) -> tuple:
    """``(segmenter path or None, tuple of key point paths)``, hashable for the per-process
    cache of loaded models; the files must exist, and only detected goals use them."""
    if isinstance(keypoint_weights, (str, Path)):
        keypoint_weights = [keypoint_weights]
    keypoints = tuple(str(path) for path in keypoint_weights or ())
    segmenter = None if segmenter_weights is None else str(segmenter_weights)
    if goals == "truth" and (segmenter is not None or keypoints):
        raise ValueError("pull tab weights have no use with goals='truth' (nothing is detected)")
    for given in [segmenter, *keypoints]:
        if given is not None and not Path(given).is_file():
            raise ValueError(f"weights file {given} does not exist")
    return segmenter, keypoints


@functools.lru_cache(maxsize=2 * len(_GOAL_LOOKS))
def _detected_goals(goals: str, weights: tuple = (None, ())):
    from .goals import DetectedGoals
    from .pulltabs import PullTabBenchConfig

    extra_heights, below = _GOAL_LOOKS[goals]
    looks = PullTabBenchConfig(extra_heights=extra_heights, second_look_below=below)
    return DetectedGoals(looks, *weights)  # loads the networks once per worker process


@functools.lru_cache(maxsize=4)
def _observer(perception: str | None):
    """One observer per worker process and perception mode: the learned segmenter is loaded
    once, not once per scene."""
    return make_observer(perception)


def _goal_source(goals: str, weights: tuple = (None, ())):
    return None if goals == "truth" else _detected_goals(goals, weights)


def goal_source(goals: str, segmenter_weights=None, keypoint_weights=None):
    """The goal source the benchmark's scenes use in mode ``goals``.

    Parameters
    ----------
    goals : str
        One of :data:`GOAL_SOURCES`.
    segmenter_weights : path, optional
        A trained segmenter (None: the shipped one); detected modes only.
    keypoint_weights : path or sequence of paths, optional
        Trained key point networks (None: the shipped pair); detected modes only.

    Returns
    -------
    DetectedGoals or None
        None for the simulator's goals, else a :class:`tabgrasp.bench.goals.DetectedGoals`
        with that mode's looks and the models, loaded once per process (before its first
        render).

    Raises
    ------
    ValueError
        An unknown mode, weights given with the simulator's goals, or a missing file.
    """
    _check_goals(goals, SceneConfig(tab_model="parametric"))
    return _goal_source(goals, _weights_key(goals, segmenter_weights, keypoint_weights))


def _describe_models(goals: str, weights: tuple, perception: str | None) -> tuple:
    """The pull tab models a detected-goal run uses, loaded as its scenes load them (so a
    bad weights file fails before any scene), the cable segmenter of learned perception
    compiled for the rig's images (each None where the simulator stands in), and the torch
    threads of the process that runs the scenes (None: torch not imported there)."""
    source = _goal_source(goals, weights)
    observer = _observer(perception)
    segmenter = getattr(observer, "segmenter", None)
    image_size = (
        None if segmenter is None else (observer.config.rig.height, observer.config.rig.width)
    )
    return (
        None if source is None else source.describe(),
        describe_cable_segmenter(segmenter, image_size),
        torch_threads(),
    )


def _planned_scene(scene, estimate, goal_source, goals: str):
    """The scene a planner sees (the detected goals' stand-in, a fresh one per planner since
    a final look updates it) and the run's ``final_goal`` hook (None: no final look)."""
    if estimate is None:
        return scene, None
    from .goals import SceneWithGoals  # here: goals imports planning at load time

    planned = SceneWithGoals(scene, estimate)
    final_goal = goal_source.final_goal if goals in _FINAL_LOOK_GOALS else None
    return planned, final_goal


def _not_found_record(name: str) -> dict:
    """The record of a run that never started: the target tab was not detected."""
    return {
        "planner": name,
        "replans": 0,
        "expansions": 0,
        "planning_time_s": 0.0,
        "first_plan_time_s": 0.0,
        "plan_status": "tab_not_found",
        "target_chosen_right": None,
        "success": False,
        "reason": "tab_not_found",
        "sim_time_s": 0.0,
    }


def _run_scene_job(job):
    return run_scene(*job)


def run_planning(
    n_scenes: int = 100,
    seed: int = 0,
    planners: Sequence[str] = ("paper",),
    workers: int = 1,
    config: SceneConfig | None = None,
    out: str | Path | None = None,
    progress: bool = True,
    perception: str | None = None,
    goals: str = "truth",
    segmenter_weights: str | Path | None = None,
    keypoint_weights: Sequence[str | Path] | str | Path | None = None,
) -> dict:
    """Run the benchmark and return its summary.

    Parameters
    ----------
    n_scenes : int
        Number of random scenes.
    seed : int
        Run seed; scene i is built from :func:`scene_seed` (seed, i).
    planners : sequence of str
        Planner names (see :func:`tabgrasp.bench.strategies.strategy`).
    workers : int
        Worker processes (1 runs in this process), each with one torch thread. They are
        forked; in a process that has rendered they are spawned (a forked child's first
        render would hang), so a script calling this must then guard its top level with
        ``if __name__ == "__main__":``, and what it patched at run time is not seen by them.
    config : SceneConfig, optional
    out : path, optional
        Folder for ``scenes.jsonl``, ``summary.json`` and ``summary.png``.
    progress : bool
        Show a progress bar.
    perception : str, optional
        Plan on perceived cables: ``local``, ``global``, ``local-learned``, ``global-learned``
        (None: the simulator's cable clouds).
    goals : str
        ``truth`` (the simulator's key points), ``detected`` (p_p, p_f from the pull tab
        detected in one stereo pair; needs ``config.tab_model == "parametric"``) or
        ``detected-two-poses`` (a second pair from ``SECOND_LOOK_HEIGHT`` above the nominal
        tip joins the detection) or ``detected-second-look`` (that second pair only when the
        first detection's k1, k2 or k5 confidence is below ``SECOND_LOOK_BELOW``) or
        ``detected-final-look`` (that, and one look more once the gripper is under the tab,
        merged with the first, the gripper then moved to the merged p_p: planned when
        further than ``PLANNED_CORRECTION_ABOVE``), see
        :mod:`tabgrasp.bench.goals`.
    segmenter_weights : path, optional
        Detected goals: a trained pull tab segmenter instead of the shipped one.
    keypoint_weights : path or sequence of paths, optional
        Detected goals: trained key point networks instead of the shipped pair (several:
        their ensemble, see :func:`tabgrasp.perception.load_pulltab_models`).

    Returns
    -------
    dict
        ``{"run": {"n_scenes", "seed", "workers", "wall_time_s", "environment",
        "pulltab_models", "cable_segmenter", ...},
        "planners": {name: {...}}}`` with per planner ``success_rate``, ``wilson_95``,
        ``failures``, ``success_per_port``, ``median_planning_time_s``, ``total_wall_time_s``
        (core seconds) and more.
    """
    if isinstance(n_scenes, bool) or int(n_scenes) != n_scenes or n_scenes < 1:
        raise ValueError(f"n_scenes must be a positive integer, got {n_scenes!r}")
    if isinstance(workers, bool) or int(workers) != workers or workers < 1:
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    planners = list(planners)
    if not planners:
        raise ValueError("planners is empty")
    for name in planners:
        strategy(name)  # fail before any scene is built
    # a bad name fails before any scene is built, loading nothing: with workers, only they
    # load the learned segmenter (this process stays free of torch)
    perception_config(perception)
    _check_goals(goals, config)
    weights = _weights_key(goals, segmenter_weights, keypoint_weights)
    jobs = [
        (scene_seed(seed, i), planners, config, perception, goals, *weights)
        for i in range(int(n_scenes))
    ]
    started = time.perf_counter()
    records: list[dict] = []
    bar = _progress_bar(len(jobs), progress)
    if workers == 1:
        models, cable_model, threads = _describe_models(goals, weights, perception)
        for job in jobs:
            records.extend(_run_scene_job(job))
            bar.update(1)
    else:
        with _worker_pool(int(workers)) as pool:
            # in a worker: this process stays free of torch (see load_pulltab_models)
            models, cable_model, threads = pool.submit(
                _describe_models, goals, weights, perception
            ).result()
            for scene_records in pool.map(_run_scene_job, jobs, chunksize=4):
                records.extend(scene_records)
                bar.update(1)
    bar.close()
    wall = time.perf_counter() - started
    summary = summarize(
        records,
        planners,
        wall_time_s=wall,
        n_scenes=int(n_scenes),
        seed=int(seed),
        workers=int(workers),
        perception=perception,
        goals=goals,
        goal_looks=_goal_looks_record(goals),
        pulltab_models=models,
        cable_segmenter=cable_model,
        tab_model=(config or SceneConfig()).tab_model,
        environment=describe_environment(threads),
    )
    if out is not None:
        write_results(Path(out), records, summary)
    return summary


def _worker_pool(workers: int) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(
        max_workers=workers, mp_context=worker_context(), initializer=_one_torch_thread
    )


def worker_context():
    """How :func:`run_planning` starts its workers: spawned once this process has rendered
    (a forked child would inherit a GL context without Mesa's threads and hang at its first
    render), forked otherwise where the platform can (fast, and a patch made in this process
    reaches them), else the platform's default."""
    if has_rendered():
        return multiprocessing.get_context("spawn")
    if "fork" in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("fork")
    return multiprocessing.get_context()


def _one_torch_thread() -> None:
    """The workers share the cores between them: one torch thread each (what
    :mod:`tabgrasp.models` gives a forked child), set before torch starts its thread pool."""
    os.environ["OMP_NUM_THREADS"] = "1"
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(1)


def _goal_looks_record(goals: str) -> dict | None:
    """The rig poses, second-look threshold and detection settings of a detected-goal mode
    (None: the truth)."""
    if goals not in _GOAL_LOOKS:
        return None
    from ..perception.pulltab import DetectionConfig  # torch-free, but only needed here

    extra_heights, below = _GOAL_LOOKS[goals]
    return {
        "extra_heights_m": list(extra_heights),
        "second_look_below": below,
        "final_look": goals in _FINAL_LOOK_GOALS,
        "planned_correction_above_m": PLANNED_CORRECTION_ABOVE
        if goals in _FINAL_LOOK_GOALS
        else None,
        # the final look's poses (tabgrasp.bench.goals.look_again), all taken; the first
        # pose's higher second look when unsure is the rule without them (false here)
        "final_look_poses_m": [list(p) for p in FINAL_LOOK_POSES]
        if goals in _FINAL_LOOK_GOALS
        else None,
        "final_look_second_look": False,
        # every look detects with the default settings (the goal sources set none)
        "detection": dataclasses.asdict(DetectionConfig()),
    }


def summarize(records: list[dict], planners: Sequence[str], **run: object) -> dict:
    """Per-planner success rate with its Wilson 95 % interval, failures, ports, timings."""
    result = {"run": run, "planners": {}}
    for name in planners:
        rows = [r for r in records if r["planner"] == name]
        successes = sum(bool(r["success"]) for r in rows)
        low, high = wilson_interval(successes, len(rows))
        per_port: dict[int, list[int]] = {}
        for r in rows:
            per_port.setdefault(int(r["target_port"]), []).append(bool(r["success"]))
        result["planners"][name] = {
            "scenes": len(rows),
            "successes": successes,
            "success_rate": successes / len(rows) if rows else float("nan"),
            "wilson_95": [low, high],
            "failures": dict(Counter(r["reason"] for r in rows if not r["success"])),
            "success_per_port": {
                str(port): float(np.mean(v)) for port, v in sorted(per_port.items())
            },
            "scenes_per_port": {str(port): len(v) for port, v in sorted(per_port.items())},
            "median_planning_time_s": float(np.median([r["planning_time_s"] for r in rows])),
            "median_first_plan_time_s": float(np.median([r["first_plan_time_s"] for r in rows])),
            "median_sim_time_s": float(np.median([r.get("sim_time_s", 0.0) for r in rows])),
            "target_chosen_right": _mean_or_none(
                [r["target_chosen_right"] for r in rows if r["target_chosen_right"] is not None]
            ),
            "total_wall_time_s": float(
                sum(r["wall_time_s"] + r["build_time_s"] / len(planners) for r in rows)
            ),
        }
    return result


def _mean_or_none(values: list) -> float | None:
    return float(np.mean(values)) if values else None


def write_results(out: Path, records: list[dict], summary: dict) -> None:
    out.mkdir(parents=True, exist_ok=True)
    with (out / "scenes.jsonl").open("w") as stream:
        for record in records:
            stream.write(json.dumps(record, default=_jsonable) + "\n")
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_jsonable))
    from .plots import plot_summary

    plot_summary(summary, out / "summary.png")


def _jsonable(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot write {type(value).__name__} as JSON")


def _progress_bar(total: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, unit="scene", disable=not enabled, smoothing=0.05)
