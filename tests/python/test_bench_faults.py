"""The N-scene commands beside ``bench planning`` (``bench perception``, ``bench pulltabs``,
``data pulltabs``) record a scene whose worker hangs as ``timeout`` and go on, through the
runner that kills the hung worker (SIGKILL) and starts another. The crash of a worker killed
from outside is in test_pulltab_data.py; the runner itself in test_runner.py."""

import json

import pytest

from tabgrasp.bench.perception import summarize_perception
from tabgrasp.bench.planning import scene_seed
from tabgrasp.bench.runner import read_rows
from tabgrasp.cli import main
from tabgrasp.perception.cables import PerceptionConfig

# A scene (building, rendering, perceiving) takes seconds: none finishes in 50 ms.
TIMEOUT_S = "0.05"


def test_perception_scenes_past_the_timeout_are_rows_and_the_run_ends(tmp_path, capsys):
    out = tmp_path / "perception"
    argv = ["bench", "perception", "--scenes", "2", "--seed", "7", "--workers", "2"]
    assert main([*argv, "--scene-timeout", TIMEOUT_S, "--out", str(out), "--quiet"]) == 0
    assert "no scene evaluated; 0 scenes crashed, 2 timed out" in capsys.readouterr().out
    name = PerceptionConfig().name
    rows = sorted(read_rows(out / "scenes.jsonl"), key=lambda r: r["index"])
    assert rows == [
        {"seed": scene_seed(1007, i), "pipeline": name, "reason": "timeout", "index": i}
        for i in range(2)
    ]
    pipeline = json.loads((out / "summary.json").read_text())["pipelines"][name]
    assert (pipeline["scenes"], pipeline["crashed"], pipeline["timeout"]) == (0, 0, 2)


def test_the_perception_summary_leaves_failed_scenes_out_of_its_medians():
    config = PerceptionConfig()
    timings = dict.fromkeys(("render", "segment", "ray_casting", "reconstruct", "trace"), 1.0)

    def good(chamfer):
        return {
            "pipeline": config.name,
            "chamfer_mm": chamfer,
            "accuracy_median_mm": chamfer,
            "completeness": 0.5,
            "completeness_near": None,
            "purity": 1.0,
            "count_error": -1,
            "mask_iou": 0.75,
            "timings_s": timings,
        }

    failed = [{"pipeline": config.name, "reason": r} for r in ("crashed", "timeout", "crashed")]
    summary = summarize_perception([good(1.0), *failed, good(4.0)], [config])
    row = summary["pipelines"][config.name]
    assert (row["scenes"], row["crashed"], row["timeout"]) == (2, 2, 1)
    assert row["median_chamfer_mm"] == 2.5 and row["mean_abs_count_error"] == 1.0


def test_pulltab_scenes_past_the_timeout_are_rows_and_the_run_ends(tmp_path, capsys):
    pytest.importorskip("torch")
    out = tmp_path / "pulltabs"
    argv = ["bench", "pulltabs", "--scenes", "2", "--seed", "7", "--masks", "truth"]
    argv += ["--max-tabs-per-scene", "1", "--workers", "2", "--scene-timeout", TIMEOUT_S]
    assert main([*argv, "--out", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "2 of 2 scenes not evaluated: scene 0 timeout, scene 1 timeout" in printed
    assert "0/0 tabs found" in printed
    rows = sorted(read_rows(out / "tabs.jsonl"), key=lambda r: r["index"])
    expected = [
        {"scene_index": i, "scene_seed": scene_seed(7, i), "reason": "timeout", "index": i}
        for i in range(2)
    ]
    assert rows == expected
    summary = json.loads((out / "summary.json").read_text())
    assert summary["failed_scenes"] == [{k: r[k] for k in r if k != "index"} for r in expected]
    assert (summary["tabs"], summary["found"]) == (0, 0)


def test_a_data_set_whose_every_scene_times_out_says_so(tmp_path):
    from tabgrasp.datasets import PullTabDataConfig, generate_pulltab_dataset

    config = PullTabDataConfig(poses_per_scene=1)
    with pytest.raises(RuntimeError, match="11 of which crashed or timed out"):
        generate_pulltab_dataset(
            1, 0, tmp_path, config, progress=False, workers=2, scene_timeout_s=float(TIMEOUT_S)
        )
