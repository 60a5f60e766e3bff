"""The integrated robot job (``tabgrasp run``): every input perceived, the reseat at the end.

Per scene, in order: the rig file (calibrated once per rig, cached), the switch from its
pose, the first look at the target tab (learned), the cable scan (local by default), the
learned cable masks, reconstruction and tracing, the target cable, the start in front of the
cables seen, the plan, the push, the final look, the grasp and the reseat
(``truth_inputs`` swaps one input for the simulator's: :mod:`tabgrasp.bench.truth_inputs`).
Perception and planning run through :class:`tabgrasp.sim.truth_guard.TruthGuardedScene`;
the truth is read only to score a
finished scene (errors of each perceived quantity, the target cable's choice, the reseat's
stages). The summary is the reseat benchmark's funnel with ``tab_found`` in front, the
target choice with its Wilson interval, the errors and the time per stage.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from .._environment import describe_environment
from ..execution import Backend
from ..grasp_goals import GoalRule
from ..perception.cables import PerceptionConfig, PerceptionObserver
from ..planning.goals import PLANNED_CORRECTION_ABOVE, DetectedGoals, SceneWithGoals
from ..planning.loop import perceived_start, run_strategy
from ..planning.pregrasp import select_target_cable
from ..planning.strategies import strategy
from ..sim import SceneConfig, make_scene
from ..sim.geometry import segments_inside_box
from ..sim.reseat import STAGES, run_reseat
from ..sim.truth_guard import TruthGuardedScene
from ..switch import port_hinge
from .planning import _progress_bar, scene_seed
from .reseat import _not_started, reseat_config, summarize_reseat, write_reseat_summary
from .runner import jsonable, read_rows, run_jobs
from .stats import wilson_interval
from .truth_inputs import TrueCables, check_truth_inputs, true_goal_estimate

__all__ = [
    "INTEGRATED_STAGES",
    "calibrated_rig",
    "run_integrated",
    "run_integrated_scene",
    "start_in_cable",
]

#: The funnel: the tab found by the first look, then the reseat benchmark's stages.
INTEGRATED_STAGES = ("tab_found", *STAGES)
_PER_PROCESS: dict = {}  # models and rig files, loaded once per worker


def calibrated_rig(path: str | Path, seed: int = 0, boards: int = 25) -> Path:
    """The rig file at ``path``, calibrated now (in simulation) if it is not there yet.

    The task scenes' switch stands at the identity, so the rig is calibrated against that
    switch (:func:`tabgrasp.sim.calibration_run.simulate_calibration`).
    """
    path = Path(path)
    if not path.exists():
        from ..calibration import save_rig
        from ..sim.calibration_run import simulate_calibration

        rig, errors = simulate_calibration(seed, boards, T_world_switch=np.eye(4))
        save_rig(rig, path)
        errors_path = path.with_name(path.stem + ".errors.json")
        errors_path.write_text(json.dumps(errors, indent=2, default=jsonable))
    return path


def _loaded(rig_path: str, true_cameras: bool = False):
    if true_cameras:
        from ..sim.calibration_run import true_rig

        rig_path = "truth"
        _PER_PROCESS.setdefault(rig_path, true_rig())
    if "goals" not in _PER_PROCESS:
        from ..models import CableSegmenter

        _PER_PROCESS["goals"] = DetectedGoals()
        _PER_PROCESS["segmenter"] = CableSegmenter.load()
    if rig_path not in _PER_PROCESS:
        from ..calibration import load_rig

        _PER_PROCESS[rig_path] = load_rig(rig_path)
    return _PER_PROCESS["goals"], _PER_PROCESS["segmenter"], _PER_PROCESS[rig_path]


class _ScoredObserver(PerceptionObserver):
    """The perceived cables, with what the record needs: the first perception's clouds and
    the simulated cable behind each traced one (read from ``truth`` for scoring only; the
    planner sees the clouds alone), and the time of every perception."""

    def __init__(self, config, capture_for, segmenter, truth) -> None:
        super().__init__(config, capture_for, segmenter)
        self._truth = truth
        self.first = None  # (clouds, owners)
        self.timings_s: dict[str, float] = {}
        self._seen: set[int] = set()

    def perceived(self, scene):
        perceived = super().perceived(scene)
        if id(perceived) not in self._seen:
            self._seen.add(id(perceived))
            for name, seconds in perceived.timings_s.items():
                self.timings_s[name] = self.timings_s.get(name, 0.0) + seconds
            if self.first is None and perceived.tracing is not None:
                clouds, _ = perceived.cable_clouds()
                lines = self._truth.cable_points()
                owner = np.concatenate([np.full(len(line), i) for i, line in enumerate(lines)])
                tree = cKDTree(np.vstack(lines))
                owners = [int(np.bincount(owner[tree.query(c)[1]]).argmax()) for c in clouds]
                self.first = (clouds, owners)
        return perceived


def start_in_cable(scene, p0: np.ndarray) -> bool:
    """Whether the gripper box at ``p0`` overlaps a true cable now (scoring only)."""
    low, high = scene.gripper_box(p0)
    r = scene.config.cable_radius
    for line in scene.cable_points():
        if segments_inside_box(line[:-1], line[1:], low - r, high + r).any():
            return True
    return False


def target_chosen_right(first, k5: np.ndarray, target: int) -> bool:
    """Whether the loop's first choice of target cable was the true one.

    Parameters
    ----------
    first : tuple or None
        ``(clouds, owners)`` of the first perception: the traced clouds and the true cable
        behind each (None, or no cloud: nothing was observed, so nothing chosen right).
    k5 : (3,) array
        The detected tab tip the choice is made from, m.
    target : int
        The true target cable.
    """
    if first is None or not len(first[0]):
        return False
    clouds, owners = first
    return bool(owners[select_target_cable(clouds, k5)] == target)


def run_integrated_scene(
    seed: int,
    rig_path: str,
    config: SceneConfig,
    scan: str,
    planner: str,
    truth_inputs: tuple[str, ...] = (),
) -> list[dict]:
    """The whole job on the scene of ``seed``; one record (see the module docstring), with
    the inputs named in ``truth_inputs`` taken from the simulator
    (:mod:`tabgrasp.bench.truth_inputs`)."""
    truth_inputs = check_truth_inputs(truth_inputs)
    goals, segmenter, rig = _loaded(rig_path, "cameras" in truth_inputs)
    started = time.perf_counter()
    scene = make_scene(seed, config)
    record = {"planner": planner, "seed": seed, "target_port": scene.target_port}
    record.update(truth_inputs=list(truth_inputs), rest_shape=config.rest_shape)
    record["build_time_s"] = time.perf_counter() - started
    started = time.perf_counter()
    guarded = TruthGuardedScene(scene, rig)
    rule = GoalRule.from_config(guarded.config)
    hinge = guarded.port_hinge(guarded.target_port)
    true_hinge = port_hinge(scene, scene.target_port)
    record["hinge_error_mm"] = 1e3 * float(np.linalg.norm(hinge - true_hinge))
    if "keypoints" in truth_inputs:
        estimate = true_goal_estimate(scene)
    else:
        estimate = goals.first_look(guarded.capture, hinge, rule)
    timings = {"first_look": estimate.seconds}
    record["stage_tab_found"] = bool(estimate.found)
    truth = scene.keypoints[scene.target_cable]
    if not estimate.found:
        record.update(success=False, reason="tab_not_found", plan_status="tab_not_found")
        record.update(_not_started(), target_chosen_right=False, planning_time_s=0.0)
        record.update(timings_s=timings, wall_time_s=time.perf_counter() - started)
        return [record]
    first_error = np.linalg.norm(estimate.keypoints - truth, axis=1)
    record["first_look_error_mm"] = (1e3 * first_error).tolist()
    if "cables" in truth_inputs:
        observer = TrueCables(scene)
    else:
        observer = _ScoredObserver(
            PerceptionConfig(scan=scan, masks="learned"),
            capture_for=lambda planned: planned.scan_capture,
            segmenter=segmenter,
            truth=scene,
        )
    final_goal = None
    if "keypoints" not in truth_inputs:
        final_goal = goals.final_goal_hook(guarded.capture, hinge, rule)
    planned = SceneWithGoals(guarded, estimate)
    true_start = scene.p0.copy()
    p0, record["start_free"] = perceived_start(planned, observer)  # the first scan, cached
    guarded.set_start(p0)
    record["p0_error_mm"] = 1e3 * float(np.linalg.norm(p0 - true_start))
    record["start_in_cable"] = start_in_cable(scene, p0)
    run = run_strategy(
        planned,
        strategy(planner),
        keep_path=True,
        observer=observer,
        final_goal=final_goal,
        plan_correction_above=PLANNED_CORRECTION_ABOVE,
    )
    path = run.pop("executed_path", None)
    record.update(run)
    timings.update({f"cables_{k}": v for k, v in observer.timings_s.items()})
    timings.update(planning=run["planning_time_s"], final_look=run.get("final_look_s", 0.0))
    record["target_chosen_right"] = target_chosen_right(
        observer.first, estimate.keypoints[4], scene.target_cable
    )
    final = planned.estimate
    record["final_error_mm"] = (1e3 * np.linalg.norm(final.keypoints - truth, axis=1)).tolist()
    record["pp_error_mm"] = 1e3 * float(np.linalg.norm(final.pp - scene.pp))
    if path is None:
        record.update(_not_started())
    else:
        reseat_started = time.perf_counter()
        outcome = run_reseat(scene, scene.evaluate(), path, pf=final.pf, keypoints=final.keypoints)
        record.update(outcome.to_dict())
        timings["reseat"] = time.perf_counter() - reseat_started
    record.update(timings_s=timings, wall_time_s=time.perf_counter() - started)
    return [record]


def _check_resumed_rows(path: Path, truth_inputs: tuple, rest_shape: str) -> None:
    """Refuse to resume rows written with other truth inputs or another rest shape (or by a
    version that recorded neither): the summary would label them with this run's settings."""
    for row in read_rows(path):
        if row.get("reason") in ("crashed", "timeout"):
            continue
        written = (row.get("truth_inputs"), row.get("rest_shape"))
        if written != (list(truth_inputs), rest_shape):
            raise ValueError(
                f"{path}: its rows were written with truth inputs {written[0]} and rest shape "
                f"{written[1]}, this run has {list(truth_inputs)} and {rest_shape}; resume "
                "with the same settings or use another --out"
            )


def _failed_record(planner: str, reason: str, seed: int) -> dict:
    """The record of a scene whose worker crashed or timed out."""
    record = {"planner": planner, "seed": seed, "target_port": None, "success": False}
    record.update(reason=reason, plan_status=reason, planning_time_s=0.0, build_time_s=0.0)
    record.update(wall_time_s=0.0, stage_tab_found=False, target_chosen_right=False)
    record.update(_not_started())
    record["reseat_first_failure"] = reason
    return record


def _percentiles(values) -> dict | None:
    values = np.asarray([v for v in values if v is not None and np.isfinite(v)], dtype=float)
    if values.size == 0:
        return None
    median, p95 = np.percentile(values, [50, 95])
    return {"median": float(median), "p95": float(p95), "max": float(values.max())}


def summarize_integrated(records: list[dict], planner: str, **run: object) -> dict:
    """:func:`tabgrasp.bench.reseat.summarize_reseat` with ``tab_found`` in front of its
    funnel, plus the target cable's choice (Wilson 95 %), the errors of each perceived
    quantity (median, p95, max, mm) and the median time per stage (s)."""
    summary = summarize_reseat(records, [planner], **run)
    summary["stages"] = list(INTEGRATED_STAGES)
    row = summary["planners"][planner]
    n = len(records)
    found = sum(bool(r["stage_tab_found"]) for r in records)
    interval = list(wilson_interval(found, n))
    reseat_funnel = row["funnel"]  # a stage failed or not started counts as not passed
    row["funnel"] = {"tab_found": {"reached": found, "wilson_95": interval, "alone": found}}
    row["funnel"].update(reseat_funnel)
    right = sum(bool(r.get("target_chosen_right")) for r in records)
    row["target_chosen_right"] = {"count": right, "wilson_95": list(wilson_interval(right, n))}
    row["start"] = {
        "free": sum(bool(r.get("start_free")) for r in records),
        "in_cable": sum(bool(r.get("start_in_cable")) for r in records),
    }
    row["errors_mm"] = {
        "hinge": _percentiles([r.get("hinge_error_mm") for r in records]),
        "pp": _percentiles([r.get("pp_error_mm") for r in records]),
        "p0": _percentiles([r.get("p0_error_mm") for r in records]),
    }
    for look in ("first_look", "final"):
        rows = [r[f"{look}_error_mm"] for r in records if f"{look}_error_mm" in r]
        for k in range(5):
            row["errors_mm"][f"{look}_k{k + 1}"] = _percentiles([e[k] for e in rows])
    stages = sorted({name for r in records for name in r.get("timings_s", {})})
    row["median_stage_time_s"] = {
        name: _percentiles([r["timings_s"].get(name) for r in records if "timings_s" in r])
        for name in stages
    }
    return summary


def run_integrated(
    n_scenes: int = 10,
    seed: int = 0,
    out: str | Path | None = None,
    rig: str | Path | None = None,
    scan: str = "local",
    planner: str = "tabgrasp",
    workers: int = 1,
    progress: bool = True,
    resume: bool = False,
    scene_timeout_s: float | None = None,
    backend=None,
    truth_inputs=(),
    config: SceneConfig | None = None,
) -> dict:
    """Run the integrated job over ``n_scenes`` and return its summary.

    Parameters
    ----------
    n_scenes : int
        Scene ``i`` is built from ``scene_seed(seed, i)`` (the reseat benchmark's scenes).
    seed : int
    out : path, optional
        Folder for ``scenes.jsonl``, ``summary.json``, ``funnel.png`` and (unless ``rig``)
        the rig file ``rig.json``.
    rig : path, optional
        A rig file to use (calibrated now, with ``seed``, when it does not exist yet).
    scan : str
        ``local`` (default) or ``global``.
    planner : str
    workers : int
    progress, resume : bool
    scene_timeout_s : float, optional
    backend : tabgrasp.execution.Backend or str, optional
        Where the scenes run (default: local processes; ``ray``: docs/cluster.md).
    truth_inputs : sequence of str
        Perceived inputs replaced by the simulator's truth, from
        :data:`tabgrasp.bench.truth_inputs.TRUTH_INPUTS` (default none: everything
        perceived); the summary records them.
    config : SceneConfig, optional
        The scenes' physics and geometry (default ``SceneConfig()``); parametric tabs and the
        reseat task are switched on in it, and the summary records what differs from the
        default (``scene_config``).
    """
    if isinstance(n_scenes, bool) or int(n_scenes) != n_scenes or n_scenes < 1:
        raise ValueError(f"n_scenes must be a positive integer, got {n_scenes!r}")
    PerceptionConfig(scan=scan)  # validates the name
    truth_inputs = check_truth_inputs(truth_inputs)
    strategy(planner)
    backend = Backend.of(backend)
    if rig is None:
        if out is None:
            raise ValueError("run_integrated needs out or rig: where the rig file lives")
        rig = Path(out) / "rig.json"
    if out is not None:
        Path(out).mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    rig_path = str(calibrated_rig(rig, seed))
    calibrate_s = time.perf_counter() - started
    config = reseat_config(config).replace(tab_model="parametric")
    jobs = [
        (scene_seed(seed, i), rig_path, config, scan, planner, truth_inputs)
        for i in range(int(n_scenes))
    ]
    if resume and out is not None:
        _check_resumed_rows(Path(out) / "scenes.jsonl", truth_inputs, config.rest_shape)
    bar = _progress_bar(len(jobs), progress)
    records = run_jobs(
        jobs,
        run_integrated_scene,
        lambda index, reason: [_failed_record(planner, reason, jobs[index][0])],
        workers=int(workers),
        rows_path=None if out is None else Path(out) / "scenes.jsonl",
        resume=resume,
        timeout_s=scene_timeout_s,
        progress=bar.update,
        backend=backend,
    )
    bar.close()
    summary = summarize_integrated(
        records,
        planner,
        n_scenes=int(n_scenes),
        seed=int(seed),
        workers=int(workers),
        backend=backend.describe(),
        scan=scan,
        truth_inputs=list(truth_inputs),
        rest_shape=config.rest_shape,
        scene_config=config.changes(),
        rig=rig_path,
        calibrate_s=calibrate_s,
        wall_time_s=time.perf_counter() - started,
        environment=describe_environment(),
    )
    if out is not None:
        write_reseat_summary(Path(out), summary)
    return summary
