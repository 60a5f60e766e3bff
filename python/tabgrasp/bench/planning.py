"""The planning benchmark: N random scenes, several planners, one table of outcomes.

Each scene is built and settled once; every planner then starts from the same settled state
(``Scene.reset``), so planners are compared on identical scenes. Scenes run in worker
processes (``workers``); each worker builds its own MuJoCo models.
Workers are forked, or spawned once this process has rendered (:mod:`tabgrasp._runtime`).
"""

from __future__ import annotations

import functools
import json
import os
import time
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .._environment import describe_environment, torch_threads
from ..execution import Backend
from ..grasp_goals import GoalRule
from ..perception.cables import perception_config
from ..planning.goals import (
    GOAL_SOURCES,
    PLANNED_CORRECTION_ABOVE,
    DetectedGoals,
    GoalEstimate,
    SceneWithGoals,
)
from ..planning.loop import SIMULATOR, run_strategy
from ..planning.strategies import strategy
from ..sim import SceneConfig, SimulatedRobot, loop_appearance, make_scene
from ..switch import port_hinge
from .observers import describe_cable_segmenter, make_observer
from .runner import jsonable, run_jobs
from .stats import wilson_interval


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
    cables instead of the simulator's clouds (:func:`tabgrasp.perception.cables.make_observer`);
    ``goals="detected"`` gives them p_p and p_f from the detected pull tab instead of the
    simulator's key points, looked at again once the gripper is under the tab
    (:class:`tabgrasp.planning.goals.DetectedGoals`), with the shipped pull tab models or
    those of ``segmenter_weights`` / ``keypoint_weights``.
    """
    _check_goals(goals, config)
    weights = _weights_key(goals, segmenter_weights, keypoint_weights)
    # Loaded once per process (the caches), before the scene is built.
    source = _goal_source(goals, weights)
    observer = _observer(perception)
    started = time.perf_counter()
    scene = make_scene(seed, config)
    build_time = time.perf_counter() - started
    estimate, goal_record, robot, hinge = None, {}, None, None
    if source is not None:
        robot = SimulatedRobot(scene, appearance=loop_appearance(scene))
        hinge = port_hinge(scene, scene.target_port)
        estimate = source.first_look(robot.capture, hinge, GoalRule.from_config(scene.config))
        goal_record = _estimate_record(estimate, scene)
    records = []
    for name in planners:
        started = time.perf_counter()
        if observer is not SIMULATOR:
            observer.last = None  # shared across scenes: no timings from the scene before
        if estimate is not None and not estimate.found:
            record = _not_found_record(name)
        elif estimate is None:
            record = run_strategy(scene, strategy(name), observer=observer)
        else:
            planned = SceneWithGoals(scene, estimate)  # a fresh one: the final look updates it
            record = run_strategy(
                planned,
                strategy(name),
                observer=observer,
                final_goal=_final_look_hook(source, robot, hinge),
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


def _keypoint_error_m(estimate: GoalEstimate, scene) -> np.ndarray:
    """(5,) distance of each detected key point to the simulator's, m (NaN: not found)."""
    if not estimate.found:
        return np.full(5, np.nan)
    return np.linalg.norm(estimate.keypoints - scene.keypoints[scene.target_cable], axis=1)


def _estimate_record(estimate: GoalEstimate, scene) -> dict:
    """The first look's fields of ``scenes.jsonl`` (errors in mm, against the truth)."""
    error = _keypoint_error_m(estimate, scene) * 1e3
    return {
        "goals_found": estimate.found,
        "keypoint_error_mm": [None if not np.isfinite(e) else float(e) for e in error],
        "goal_detection_s": estimate.seconds,
        "goal_poses": estimate.poses,
    }


def _final_look_hook(source: DetectedGoals, robot: SimulatedRobot, hinge: np.ndarray):
    """:meth:`DetectedGoals.final_goal_hook`, its record with the final k5 error (mm,
    against the simulator's k5)."""
    rule = GoalRule.from_config(robot.scene.config)
    hook = source.final_goal_hook(robot.capture, hinge, rule)

    def final_goal(planned: SceneWithGoals) -> tuple[np.ndarray, dict]:
        goal, fields = hook(planned)
        error = _keypoint_error_m(planned.estimate, planned.truth)[4] * 1e3
        return goal, {"final_look_k5_error_mm": float(error), **fields}

    return final_goal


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


@functools.lru_cache(maxsize=4)
def _detected_goals(weights: tuple = (None, ())) -> DetectedGoals:
    return DetectedGoals(*weights)  # loads the networks once per worker process


@functools.lru_cache(maxsize=4)
def _observer(perception: str | None):
    """One observer per worker process and perception mode: the learned segmenter is loaded
    once, not once per scene."""
    return make_observer(perception)


def _goal_source(goals: str, weights: tuple = (None, ())) -> DetectedGoals | None:
    return None if goals == "truth" else _detected_goals(weights)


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
        None if source is None else source.record(),
    )


def _describe_models_rows(goals: str, weights: tuple, perception: str | None) -> list[dict]:
    models, cable_model, threads, looks = _describe_models(goals, weights, perception)
    return [{"models": models, "cable_model": cable_model, "threads": threads, "looks": looks}]


def _not_described(index: int, reason: str) -> list[dict]:
    raise RuntimeError(f"the worker describing the models {reason}: see its output above")


def _failed_record(name: str, reason: str, seed: int) -> dict:
    """The record of a scene whose worker crashed or timed out (its port unknown)."""
    return {
        **_not_found_record(name),
        "plan_status": reason,
        "reason": reason,
        "seed": seed,
        "target_port": None,
        "build_time_s": 0.0,
        "wall_time_s": 0.0,
    }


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
    resume: bool = False,
    scene_timeout_s: float | None = None,
    physics: str | None = None,
    backend: Backend | str | None = None,
) -> dict:
    """Run the benchmark and return its summary.

    Parameters
    ----------
    n_scenes : int
        Number of random scenes.
    seed : int
        Run seed; scene i is built from :func:`scene_seed` (seed, i).
    planners : sequence of str
        Planner names (see :func:`tabgrasp.planning.strategies.strategy`).
    workers : int
        Worker processes (1 runs in this process), each with one torch thread. They are
        forked; in a process that has rendered they are spawned (a forked child's first
        render would hang), so a script calling this must then guard its top level with
        ``if __name__ == "__main__":``.
    config : SceneConfig, optional
    out : path, optional
        Folder for ``scenes.jsonl``, ``summary.json`` and ``summary.png``.
    progress : bool
        Show a progress bar.
    perception : str, optional
        Plan on perceived cables: ``local``, ``global``, ``local-learned``, ``global-learned``
        (None: the simulator's cable clouds).
    goals : str
        ``truth`` (the simulator's key points) or ``detected`` (p_p, p_f from the detected
        pull tab, looked at again once the gripper is under it; needs
        ``config.tab_model == "parametric"``; :class:`tabgrasp.planning.goals.DetectedGoals`).
    segmenter_weights : path, optional
        Detected goals: a trained pull tab segmenter instead of the shipped one.
    keypoint_weights : path or sequence of paths, optional
        Detected goals: trained key point networks instead of the shipped pair (several:
        their ensemble, see :func:`tabgrasp.perception.load_pulltab_models`).
    resume : bool
        Continue the run in ``out``: keep its ``scenes.jsonl`` rows and run the scenes they
        lack (:func:`tabgrasp.bench.runner.run_jobs`).
    scene_timeout_s : float, optional
        With workers: a scene running longer than this (s) is recorded as ``timeout``; a
        worker that dies is recorded as ``crashed``; the run goes on.
    physics : str, optional
        ``faithful`` or ``paper-replication``: ``config`` (or the default one) with this
        ``SceneConfig.physics`` (None: the config's own); recorded in the summary's run.
    backend : Backend or str, optional
        Where the scenes run: local worker processes (the default) or Ray tasks,
        ``workers`` in flight (:class:`tabgrasp.execution.Backend`); recorded in the
        summary's run.

    Returns
    -------
    dict
        ``{"run": {"n_scenes", "seed", "workers", "backend", "wall_time_s", "environment",
        "pulltab_models", "cable_segmenter", ...},
        "planners": {name: {...}}}`` with per planner ``success_rate``, ``wilson_95``,
        ``failures``, ``success_per_port``, ``median_planning_time_s``, ``total_wall_time_s``
        (core seconds) and more.
    """
    if physics is not None:
        config = (config or SceneConfig()).replace(physics=physics)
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
    backend = Backend.of(backend)
    cluster = backend.describe()  # as the run starts (a node may leave during it)
    # Described where the scenes run: with workers, this process stays free of torch.
    description = run_jobs(
        [(goals, weights, perception)],
        _describe_models_rows,
        _not_described,
        min(workers, 2),
        backend=backend,
    )[0]
    models, cable_model, threads, looks = (
        description[key] for key in ("models", "cable_model", "threads", "looks")
    )
    bar = _progress_bar(len(jobs), progress)

    def on_failure(index: int, reason: str) -> list[dict]:
        return [_failed_record(name, reason, jobs[index][0]) for name in planners]

    records = run_jobs(
        jobs,
        run_scene,
        on_failure,
        workers=int(workers),
        rows_path=None if out is None else Path(out) / "scenes.jsonl",
        resume=resume,
        timeout_s=scene_timeout_s,
        progress=bar.update,
        backend=backend,
    )
    bar.close()
    wall = time.perf_counter() - started
    summary = summarize(
        records,
        planners,
        wall_time_s=wall,
        n_scenes=int(n_scenes),
        seed=int(seed),
        workers=int(workers),
        backend=cluster,
        perception=perception,
        goals=goals,
        goal_looks=looks,
        pulltab_models=models,
        cable_segmenter=cable_model,
        tab_model=(config or SceneConfig()).tab_model,
        physics=(config or SceneConfig()).physics,
        rest_shape=(config or SceneConfig()).rest_shape,
        scene_config=(config or SceneConfig()).changes(),
        environment=describe_environment(threads),
    )
    if out is not None:
        write_results(Path(out), records, summary)
    return summary


def summarize(records: list[dict], planners: Sequence[str], **run: object) -> dict:
    """Per-planner success rate with its Wilson 95 % interval, failures, ports, timings."""
    result = {"run": run, "planners": {}}
    for name in planners:
        rows = [r for r in records if r["planner"] == name]
        successes = sum(bool(r["success"]) for r in rows)
        low, high = wilson_interval(successes, len(rows))
        per_port: dict[int, list[int]] = {}
        for r in rows:
            if r["target_port"] is not None:  # None: a crashed or timed-out scene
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
    """``scenes.jsonl`` in scene order (written whole, then swapped in, so a kill leaves
    either file complete), ``summary.json`` and ``summary.png``."""
    out.mkdir(parents=True, exist_ok=True)
    partial = out / "scenes.jsonl.partial"
    with partial.open("w") as stream:
        for record in records:
            stream.write(json.dumps(record, default=jsonable) + "\n")
    os.replace(partial, out / "scenes.jsonl")
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=jsonable))
    from .plots import plot_summary

    plot_summary(summary, out / "summary.png")


def _progress_bar(total: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, unit="scene", disable=not enabled, smoothing=0.05)
