"""The reseat benchmark: N scenes, several planners, each plan carried through the whole job.

Every planner plans and pushes from the same settled scene (built with
``SceneConfig(reseat=ReseatConfig())``), then :func:`tabgrasp.sim.reseat.run_reseat` moves to
p_f, grasps the tab, pulls the module out, pushes it back and retreats. A record holds the
planning record (the pre-grasp outcome) and every stage. The summary gives the stage funnel
per planner with Wilson intervals, the first failing stages, success per port, forces,
harm and timings.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .._environment import describe_environment
from ..execution import Backend
from ..planning.goals import GoalEstimate, SceneWithGoals
from ..planning.loop import run_strategy
from ..planning.strategies import strategy
from ..sim import SceneConfig, make_scene
from ..sim.reseat import STAGES, run_reseat
from ..sim.reseat_config import ReseatConfig
from .planning import _progress_bar, scene_seed
from .runner import jsonable, run_jobs
from .stats import wilson_interval

_PHYSICAL = ("grasped", "disconnected", "reseated", "no_harm")

__all__ = [
    "reseat_config",
    "run_reseat_bench",
    "run_reseat_scene",
    "summarize_reseat",
    "write_reseat_summary",
]


def reseat_config(config: SceneConfig | None = None, physics: str | None = None) -> SceneConfig:
    """``config`` (default ``SceneConfig()``) with the reseat task's model switched on (its
    own ``reseat`` kept if set) and, if given, ``physics``."""
    config = config or SceneConfig()
    changes = {"reseat": config.reseat or ReseatConfig()}
    if physics is not None:
        changes["physics"] = physics
    return config.replace(**changes)


def _not_started() -> dict:
    """Stage fields of a run whose plan failed: the robot never reached p_p."""
    fields = {f"stage_{name}": False for name in STAGES}
    fields["reseat_first_failure"] = "reached_pregrasp"
    fields["reseat_success"] = False
    return fields


def goal_offset(seed: int, error: float) -> np.ndarray:
    """(3,) the error added to the robot's goals in the scene of ``seed``: ``error`` metres
    in a direction uniform on the sphere, from a stream of its own."""
    direction = np.random.default_rng([seed, 27]).normal(size=3)
    return float(error) * direction / np.linalg.norm(direction)


def _goals_with_error(scene, offset: np.ndarray):
    """The scene as the robot sees it when all its key points (and so p_p, p_f) are off by
    ``offset``; the scene itself where there is no error."""
    if not offset.any():
        return scene, None
    keypoints = scene.keypoints[scene.target_cable] + offset
    estimate = GoalEstimate(True, keypoints, scene.pp + offset, scene.pf + offset, 0.0, 0)
    return SceneWithGoals(scene, estimate), estimate


def run_reseat_scene(
    seed: int, planners: Sequence[str], config: SceneConfig, goal_error: float = 0.0
) -> list[dict]:
    """Every planner on the scene of ``seed``, each plan followed by the reseat; one record
    per planner (the planning record, ``stage_*`` and ``reseat_*`` fields). With a
    ``goal_error`` (m) the robot plans and grasps on key points moved by
    :func:`goal_offset`; the stages are read against the truth."""
    started = time.perf_counter()
    scene = make_scene(seed, config)
    build_time = time.perf_counter() - started
    offset = goal_offset(seed, goal_error)
    planned, estimate = _goals_with_error(scene, offset)
    records = []
    for name in planners:
        started = time.perf_counter()
        record = run_strategy(planned, strategy(name), keep_path=True)
        path = record.pop("executed_path", None)
        if path is None:  # no plan, nothing observed: the gripper never moved
            record.update(_not_started())
        else:
            goals = {} if estimate is None else {"pf": estimate.pf, "keypoints": estimate.keypoints}
            outcome = run_reseat(scene, scene.evaluate(), path, **goals)
            record.update(outcome.to_dict())
            record["goal_offset_m"] = offset.tolist()  # the pre-grasp check is the truth's
        record.update(
            seed=seed,
            target_port=scene.target_port,
            build_time_s=build_time,
            wall_time_s=time.perf_counter() - started,
        )
        records.append(record)
    return records


def _failed_record(name: str, reason: str, seed: int) -> dict:
    """The record of a scene whose worker crashed or timed out."""
    return {
        "planner": name,
        "success": False,
        "reason": reason,
        "plan_status": reason,
        "planning_time_s": 0.0,
        "seed": seed,
        "target_port": None,
        "build_time_s": 0.0,
        "wall_time_s": 0.0,
        **{f"stage_{stage}": False for stage in STAGES},
        "reseat_first_failure": reason,
        "reseat_success": False,
    }


def run_reseat_bench(
    n_scenes: int = 100,
    seed: int = 0,
    planners: Sequence[str] = ("tabgrasp",),
    workers: int = 1,
    config: SceneConfig | None = None,
    physics: str | None = None,
    out: str | Path | None = None,
    progress: bool = True,
    resume: bool = False,
    scene_timeout_s: float | None = None,
    backend=None,
    goal_error_mm: float = 0.0,
) -> dict:
    """Run the reseat benchmark and return its summary.

    Parameters
    ----------
    n_scenes : int
        Number of scenes; scene i is built from ``scene_seed(seed, i)``, the scenes of the
        planning benchmark with the same seed (the modules and the jaws added).
    seed : int
    planners : sequence of str
        Planner names (:func:`tabgrasp.planning.strategies.strategy`).
    workers : int
        Jobs at once (:func:`tabgrasp.bench.runner.run_jobs`).
    config : SceneConfig, optional
        The scene (its ``reseat`` defaults to ``ReseatConfig()``).
    physics : str, optional
        ``SceneConfig.physics`` to use (None: the config's own).
    out : path, optional
        Folder for ``scenes.jsonl``, ``summary.json`` and ``funnel.png``.
    progress : bool
    resume : bool
        Continue the run in ``out`` (its ``scenes.jsonl``).
    scene_timeout_s : float, optional
        A scene running longer is recorded as ``timeout``; a worker that dies as ``crashed``.
    backend : tabgrasp.execution.Backend or str, optional
        Where the jobs run (default: local processes).
    goal_error_mm : float
        The robot's key points of the target tab (so p_p, p_f and the grasp height) moved
        by this many mm in a random direction per scene (:func:`goal_offset`); 0: the truth.

    Returns
    -------
    dict
        ``{"run": {...}, "planners": {name: {...}}}``, see :func:`summarize_reseat`.
    """
    if isinstance(n_scenes, bool) or int(n_scenes) != n_scenes or n_scenes < 1:
        raise ValueError(f"n_scenes must be a positive integer, got {n_scenes!r}")
    if isinstance(workers, bool) or int(workers) != workers or workers < 1:
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    planners = list(planners)
    if not planners:
        raise ValueError("planners is empty")
    for name in planners:
        strategy(name)
    config = reseat_config(config, physics)
    backend = Backend.of(backend)
    if not np.isfinite(goal_error_mm) or goal_error_mm < 0.0:
        raise ValueError(f"goal_error_mm must be finite and >= 0, got {goal_error_mm!r}")
    jobs = [
        (scene_seed(seed, i), planners, config, 1e-3 * float(goal_error_mm))
        for i in range(int(n_scenes))
    ]
    bar = _progress_bar(len(jobs), progress)
    started = time.perf_counter()

    def on_failure(index: int, reason: str) -> list[dict]:
        return [_failed_record(name, reason, jobs[index][0]) for name in planners]

    records = run_jobs(
        jobs,
        run_reseat_scene,
        on_failure,
        workers=int(workers),
        rows_path=None if out is None else Path(out) / "scenes.jsonl",
        resume=resume,
        timeout_s=scene_timeout_s,
        progress=bar.update,
        backend=backend,
    )
    bar.close()
    summary = summarize_reseat(
        records,
        planners,
        n_scenes=int(n_scenes),
        seed=int(seed),
        workers=int(workers),
        backend=backend.describe(),
        physics=config.physics,
        tab_model=config.tab_model,
        goal_error_mm=float(goal_error_mm),
        reseat=dataclasses.asdict(config.reseat),
        rest_shape=config.rest_shape,
        scene_config=config.changes(),
        wall_time_s=time.perf_counter() - started,
        environment=describe_environment(),
    )
    if out is not None:
        write_reseat_summary(Path(out), summary)
    return summary


def _median(values: list) -> float | None:
    values = [v for v in values if v is not None and np.isfinite(v)]
    return float(np.median(values)) if values else None


def summarize_reseat(records: list[dict], planners: Sequence[str], **run: object) -> dict:
    """Per planner: success with its Wilson 95 % interval; the funnel (trials that passed
    every stage up to each one, and each stage on its own); the first failing stages; the
    pre-grasp outcome's reasons; success per port; forces, harm and timings."""
    result = {"run": run, "stages": list(STAGES), "planners": {}}
    for name in planners:
        rows = [r for r in records if r["planner"] == name]
        n = len(rows)
        successes = sum(bool(r["reseat_success"]) for r in rows)
        funnel, passed = {}, list(rows)
        for stage in STAGES:
            passed = [r for r in passed if r[f"stage_{stage}"]]
            funnel[stage] = {
                "reached": len(passed),
                "wilson_95": list(wilson_interval(len(passed), n)),
                "alone": sum(bool(r[f"stage_{stage}"]) for r in rows),
            }
        per_port: dict[int, list[bool]] = {}
        for r in rows:
            if r["target_port"] is not None:
                per_port.setdefault(int(r["target_port"]), []).append(bool(r["reseat_success"]))
        harm = Counter(
            event.split(":")[0] for r in rows for event in r.get("reseat_harm_events", [])
        )
        result["planners"][name] = {
            "scenes": n,
            "successes": successes,
            "success_rate": successes / n if n else float("nan"),
            "wilson_95": list(wilson_interval(successes, n)),
            "funnel": funnel,
            # the job done whatever the 1 mm reach checks say (with a goal error they fail
            # by construction): grasped, out, back in, no harm
            "job_done": sum(all(r[f"stage_{stage}"] for stage in _PHYSICAL) for r in rows),
            "first_failures": dict(
                Counter(r["reseat_first_failure"] for r in rows if not r["reseat_success"])
            ),
            "pregrasp_failures": dict(Counter(r["reason"] for r in rows if not r["success"])),
            # which sanity check an unstable trial failed (rows of older runs: unrecorded)
            "unstable_causes": dict(
                Counter(
                    str(r.get("reseat_unstable_cause"))
                    for r in rows
                    if r["reseat_first_failure"] == "unstable"
                )
            ),
            "harm_events": dict(harm),
            # the same obstacle events already at p_p: the push did it, not the grasp
            "harm_events_by_pregrasp": dict(
                Counter(
                    event.split(":")[0]
                    for r in rows
                    for event in r.get("reseat_harm_events", [])
                    if event in r.get("harm_events", [])
                )
            ),
            "target_cable_events": dict(
                Counter(
                    event.split(":")[0]
                    for r in rows
                    for event in r.get("reseat_target_harm_events", [])
                )
            ),
            "success_per_port": {
                str(port): float(np.mean(v)) for port, v in sorted(per_port.items())
            },
            "scenes_per_port": {str(port): len(v) for port, v in sorted(per_port.items())},
            "median_pull_force_n": _median([r.get("reseat_pull_force_n") for r in rows]),
            "median_push_force_n": _median([r.get("reseat_push_force_n") for r in rows]),
            "median_module_max_out_mm": _median(
                [1e3 * r["reseat_module_max_out_m"] for r in rows if "reseat_module_max_out_m" in r]
            ),
            "median_sim_time_s": _median(
                [
                    r.get("sim_time_s", 0.0) + sum(r.get("reseat_stage_time_s", {}).values())
                    for r in rows
                ]
            ),
            "median_wall_time_s": _median([r["wall_time_s"] for r in rows]),
            "total_wall_time_s": float(
                sum(r["wall_time_s"] + r["build_time_s"] / len(planners) for r in rows)
            ),
        }
    return result


def write_reseat_summary(out: Path, summary: dict) -> None:
    """``summary.json`` and ``funnel.png`` of a run with the reseat funnel in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=jsonable))
    from .reseat_plots import plot_funnel

    plot_funnel(summary, out / "funnel.png")
