"""Two benchmark runs of the same scenes, paired: what changed, and is it more than noise.

:func:`compare_runs` reads two output folders of the same benchmark and pairs them on what
they share, so that the scene-to-scene spread drops out:

- **planning** (``tabgrasp bench planning``: ``scenes.jsonl``, or ``scenes.jsonl.gz`` as
  ``benchmarks/results`` keeps it): the rows are keyed by scene seed and planner; per planner
  the scenes won (a failure in ``a``, a success in ``b``) and lost, and the exact two-sided
  McNemar p (the binomial test of won against lost, SciPy's ``binomtest``). With detected goals
  also the final k5 errors, paired (better / worse, Wilcoxon signed-rank p), and the successes
  at the edge and the middle ports.
- **pull tabs** (``tabgrasp bench pulltabs``: ``tabs.json`` or ``tabs.json.gz``): the tabs both
  runs found, keyed by scene seed and tab index; per key point k1..k5 the medians and p95s, the
  tabs better and worse, and the two-sided Wilcoxon signed-rank p (``scipy.stats.wilcoxon``)
  of the paired 3D errors; for ``all`` the medians over every point and the test over each
  tab's mean of its five (the five points of one tab are not independent samples).

A run may be several folders joined by commas (runs of other seeds: pooled; a scene or tab
met twice is refused). ``tabgrasp bench compare A B [--out FILE]`` prints the text and writes
the dict as JSON.
"""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import numpy as np
from scipy.stats import binomtest, wilcoxon

K5_WITHIN_MM = 0.9
"""A target whose k5 is within this reaches the 1 mm success test (about where the planning
loop stops succeeding: success falls through one half at a k5 error of about 0.98 mm)."""

POINTS = ("k1", "k2", "k3", "k4", "k5")
PLANNING_FILES = ("scenes.jsonl", "scenes.jsonl.gz")
PULLTAB_FILES = ("tabs.json", "tabs.json.gz")


def run_kind(spec: str | Path) -> str:
    """``"planning"`` or ``"pulltabs"``: which benchmark wrote the folder(s) of ``spec``.

    Raises
    ------
    ValueError
        If a folder holds neither benchmark's rows, or both, or joined folders differ.
    """
    kinds = set()
    for part in _parts(spec):
        folder = Path(part)
        planning = any((folder / name).is_file() for name in PLANNING_FILES)
        pulltabs = any((folder / name).is_file() for name in PULLTAB_FILES)
        if planning == pulltabs:
            what = "both" if planning else "neither"
            raise ValueError(
                f"{folder} holds {what} of {'/'.join(PLANNING_FILES)} (bench planning) and "
                f"{'/'.join(PULLTAB_FILES)} (bench pulltabs)"
            )
        kinds.add("planning" if planning else "pulltabs")
    if len(kinds) != 1:
        raise ValueError(f"{spec} joins runs of different benchmarks")
    return kinds.pop()


def compare_runs(a: str | Path, b: str | Path, planner: str | None = None) -> tuple[dict, str]:
    """``b`` against ``a``, paired on the scenes (planning) or tabs (pull tabs) they share.

    Parameters
    ----------
    a, b : str or Path
        Output folders of one benchmark (or several each, joined by commas: pooled).
    planner : str, optional
        Planning runs: compare this planner only (default: every planner both runs hold).

    Returns
    -------
    result : dict
        ``kind``, ``a``, ``b`` and the paired statistics (:func:`compare_planning`,
        :func:`compare_pulltabs`); plain JSON types.
    text : str
        The same in a few printable lines.

    Raises
    ------
    ValueError
        If the runs are of different benchmarks or share nothing to pair.
    """
    kind_a, kind_b = run_kind(a), run_kind(b)
    if kind_a != kind_b:
        raise ValueError(f"{a} is a {kind_a} run, {b} a {kind_b} run: nothing to pair")
    if kind_a == "planning":
        rows_a, rows_b = load_planning_rows(a), load_planning_rows(b)
        planners = sorted({p for _, p in rows_a} & {p for _, p in rows_b})
        if planner is not None:
            if planner not in planners:
                raise ValueError(f"planner {planner!r} is not in both runs (they share {planners})")
            planners = [planner]
        if not planners:
            raise ValueError("the two runs share no planner")
        result = {"kind": "planning", "a": str(a), "b": str(b), "planners": {}}
        for name in planners:
            before = {seed: row for (seed, p), row in rows_a.items() if p == name}
            after = {seed: row for (seed, p), row in rows_b.items() if p == name}
            result["planners"][name] = compare_planning(before, after)
    else:
        result = {"kind": "pulltabs", "a": str(a), "b": str(b)}
        result.update(compare_pulltabs(load_tab_errors(a), load_tab_errors(b)))
    return result, format_comparison(result)


# --- planning runs -----------------------------------------------------------------------


def load_planning_rows(spec: str | Path) -> dict[tuple[int, str], dict]:
    """(scene seed, planner) -> the row of that scene in ``scenes.jsonl`` (or its gzipped
    copy) of each folder of ``spec`` (comma-joined folders pooled; a scene and planner met
    twice is refused)."""
    pooled: dict[tuple[int, str], dict] = {}
    for part in _parts(spec):
        rows = {}
        for line in _read_text(Path(part), PLANNING_FILES).splitlines():
            if line.strip():
                row = json.loads(line)
                rows[(int(row["seed"]), str(row["planner"]))] = row
        twice = set(rows) & set(pooled)
        if twice:
            raise ValueError(f"{part} repeats {len(twice)} scenes of the runs joined before it")
        pooled.update(rows)
    return pooled


def final_k5_error_mm(row: dict) -> float | None:
    """The detected k5's error (mm) of the goal the gripper ended on: the final look's when
    the run took one, else the first detection's; None when no tab was detected (or the run
    planned on the simulator's goals)."""
    if row.get("final_look_k5_error_mm") is not None:
        return float(row["final_look_k5_error_mm"])
    errors = row.get("keypoint_error_mm")
    return None if not errors or errors[-1] is None else float(errors[-1])


def compare_planning(before: dict[int, dict], after: dict[int, dict]) -> dict:
    """``after`` against ``before`` (scene seed -> row, one planner) on the scenes they share.

    Returns
    -------
    dict
        ``shared_scenes``; ``successes`` of each; ``won``, ``lost`` and the exact two-sided
        McNemar p; ``failures``: the failure reasons of each, counted; ``by_place``: per edge
        and middle ports the scenes and successes of each and the paired final k5;
        ``final_k5``: the final k5 errors of the scenes both found, paired (None when neither
        run detected its goals).
    """
    shared = sorted(set(before) & set(after))
    if not shared:
        raise ValueError("the two runs share no scene")
    won = sum(1 for s in shared if after[s]["success"] and not before[s]["success"])
    lost = sum(1 for s in shared if before[s]["success"] and not after[s]["success"])
    p = binomtest(won, won + lost, 0.5).pvalue if won + lost else 1.0
    result = {
        "shared_scenes": len(shared),
        "successes": [_successes(before, shared), _successes(after, shared)],
        "won": won,
        "lost": lost,
        "mcnemar_p": float(p),
        "failures": [_failures(before, shared), _failures(after, shared)],
    }
    result["by_place"] = {
        place: {
            "scenes": len(scenes),
            "successes": [_successes(before, scenes), _successes(after, scenes)],
            "final_k5": _paired_k5(scenes, before, after),
        }
        for place, scenes in _by_place(shared, before).items()
    }
    result["final_k5"] = _paired_k5(shared, before, after)
    return result


def _successes(rows: dict[int, dict], scenes: list[int]) -> int:
    return sum(bool(rows[s]["success"]) for s in scenes)


def _failures(rows: dict[int, dict], scenes: list[int]) -> dict[str, int]:
    reasons = [str(rows[s].get("reason", "unrecorded")) for s in scenes if not rows[s]["success"]]
    return {r: reasons.count(r) for r in sorted(set(reasons))}


def _by_place(scenes: list[int], rows: dict[int, dict]) -> dict[str, list[int]]:
    from ..switch import is_edge_port

    placed = [s for s in scenes if "target_port" in rows[s]]
    edge = [s for s in placed if is_edge_port(int(rows[s]["target_port"]))]
    return {"edge": edge, "middle": [s for s in placed if s not in set(edge)]}


def _paired_k5(scenes: list[int], before: dict[int, dict], after: dict[int, dict]) -> dict | None:
    pairs = [(final_k5_error_mm(before[s]), final_k5_error_mm(after[s])) for s in scenes]
    pairs = np.array([p for p in pairs if None not in p], dtype=float).reshape(-1, 2)
    if not len(pairs):
        return None
    first, second = pairs[:, 0], pairs[:, 1]
    return {
        "scenes": len(pairs),
        "median_mm": [float(np.median(first)), float(np.median(second))],
        "p95_mm": [float(np.percentile(first, 95)), float(np.percentile(second, 95))],
        "within_0_9_mm": [int(np.sum(first < K5_WITHIN_MM)), int(np.sum(second < K5_WITHIN_MM))],
        "better": int(np.sum(second < first)),
        "worse": int(np.sum(second > first)),
        "wilcoxon_p": _wilcoxon_p(first, second),
    }


# --- pull tab runs -----------------------------------------------------------------------


def load_tab_errors(spec: str | Path) -> dict[tuple[int, int], list[float]]:
    """(scene seed, tab index) -> the five 3D errors (mm) of each tab found in the run(s) of
    ``spec`` (comma-joined folders pooled; a tab met twice is refused)."""
    from .pulltab_summary import read_tab_rows

    pooled: dict[tuple[int, int], list[float]] = {}
    for part in _parts(spec):
        tabs = {}
        for row in read_tab_rows(part):
            errors = row.get("error_3d_mm")
            if row.get("found") and errors is not None and None not in errors:
                tabs[(int(row["scene_seed"]), int(row["tab_index"]))] = [float(e) for e in errors]
        twice = set(tabs) & set(pooled)
        if twice:
            raise ValueError(f"{part} repeats {len(twice)} tabs of the runs joined before it")
        pooled.update(tabs)
    return pooled


def compare_pulltabs(before: dict, after: dict) -> dict:
    """``after`` against ``before`` ((scene seed, tab index) -> five errors) on the tabs both
    found: per point and ``all`` the medians, p95s, better / worse, Wilcoxon p and the largest
    change (a change meant to leave the errors alone, a new runtime, is read from it); k5 also
    the share within 0.9 mm."""
    shared = sorted(set(before) & set(after))
    if not shared:
        raise ValueError("the two runs share no found tab")
    b = np.array([before[key] for key in shared])  # (T, 5)
    a = np.array([after[key] for key in shared])
    result: dict = {"shared_tabs": len(shared)}
    for index, name in enumerate(POINTS):
        result[name] = _paired(b[:, index], a[:, index])
    result["all"] = _paired(b.ravel(), a.ravel())
    per_tab = _paired(b.mean(axis=1), a.mean(axis=1))
    result["all"].update({k: per_tab[k] for k in ("better", "worse", "wilcoxon_p")})
    result["k5"]["within_0_9_mm"] = [
        float(np.mean(b[:, 4] < K5_WITHIN_MM)),
        float(np.mean(a[:, 4] < K5_WITHIN_MM)),
    ]
    return result


def _paired(before: np.ndarray, after: np.ndarray) -> dict:
    return {
        "median_mm": [float(np.median(before)), float(np.median(after))],
        "p95_mm": [float(np.percentile(before, 95)), float(np.percentile(after, 95))],
        "better": int(np.sum(after < before)),
        "worse": int(np.sum(after > before)),
        "wilcoxon_p": _wilcoxon_p(before, after),
        "largest_change_mm": float(np.max(np.abs(after - before))),
    }


def _wilcoxon_p(before: np.ndarray, after: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p of the pairs that differ (1.0 when none does)."""
    moved = before != after
    return float(wilcoxon(before[moved], after[moved]).pvalue) if moved.any() else 1.0


# --- text ----------------------------------------------------------------------------------


def format_comparison(result: dict) -> str:
    """A few printable lines of a :func:`compare_runs` result."""
    lines = [f"{result['b']} against {result['a']}"]
    if result["kind"] == "planning":
        for name, c in result["planners"].items():
            before, after = c["successes"]
            lines.append(
                f"{name}: {before} -> {after} of {c['shared_scenes']} scenes, won {c['won']}, "
                f"lost {c['lost']}, McNemar p {c['mcnemar_p']:.3g}"
            )
            for place, p in c["by_place"].items():
                lines.append(
                    f"  {place} ports: {p['successes'][0]} -> {p['successes'][1]} of {p['scenes']}"
                )
            if c["final_k5"]:
                lines.append("  final k5: " + _k5_line(c["final_k5"], count=True))
    else:
        lines.append(f"{result['shared_tabs']} tabs found by both")
        for name in (*POINTS, "all"):
            c = result[name]
            line = f"  {name}: " + _k5_line(c)
            if name == "k5":
                within = c["within_0_9_mm"]
                line += f"; within 0.9 mm {within[0]:.1%} -> {within[1]:.1%}"
            lines.append(line)
    return "\n".join(lines)


def _k5_line(c: dict, count: bool = False) -> str:
    line = (
        f"median / p95 {c['median_mm'][0]:.2f} / {c['p95_mm'][0]:.2f} -> "
        f"{c['median_mm'][1]:.2f} / {c['p95_mm'][1]:.2f} mm, better {c['better']}, worse "
        f"{c['worse']}, Wilcoxon p {c['wilcoxon_p']:.2g}"
    )
    if count:
        within = c["within_0_9_mm"]
        line += f"; within 0.9 mm {within[0]} -> {within[1]} of {c['scenes']}"
    return line


# --- files ----------------------------------------------------------------------------------


def _parts(spec: str | Path) -> list[str]:
    parts = [part for part in str(spec).split(",") if part]
    if not parts:
        raise ValueError(f"no run folder in {spec!r}")
    return parts


def _read_text(folder: Path, names: tuple[str, ...]) -> str:
    for name in names:
        path = folder / name
        if path.is_file():
            opener = gzip.open if name.endswith(".gz") else open
            with opener(path, "rt", encoding="utf-8") as handle:
                return handle.read()
    raise ValueError(f"{folder} holds none of {', '.join(names)}")


def run_cli(args) -> int:
    """``tabgrasp bench compare A B [--planner NAME] [--out FILE]``: print the text, write
    the dict as JSON to ``--out``."""
    result, text = compare_runs(args.a, args.b, planner=args.planner)
    print(text)
    if args.out:
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(result, indent=1) + "\n")
    return 0
