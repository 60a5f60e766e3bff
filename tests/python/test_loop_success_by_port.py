"""benchmarks/loop_success_by_port.py on planning records whose answer is known."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import loop_success_by_port as by_port  # noqa: E402


def test_counts_per_port_and_edge_against_middle(tmp_path):
    # port 0 (edge): 1 of 2 succeed; port 9: 2 of 2; port 17 (edge): 0 of 1, k5 not found
    rows = [(0, True, 0.3), (0, False, 1.4), (9, True, 0.2), (9, True, 0.5), (17, False, None)]
    lines = []
    for seed, (port, success, k5) in enumerate(rows):
        errors = None if k5 is None else [0.1, 0.1, 0.2, 0.2, k5]
        record = {"planner": "tabgrasp", "seed": seed, "success": success, "target_port": port}
        lines.append(json.dumps({**record, "keypoint_error_mm": errors}))
    (tmp_path / "scenes.jsonl").write_text("\n".join(lines) + "\n")
    records = list(by_port.load_run(tmp_path, "tabgrasp").values())
    summary = by_port.summarise(records)
    assert summary["ports"][0] == {
        "port": 0,
        "scenes": 2,
        "successes": 1,
        "k5_within_0_9_mm": 1,
        "success_rate": 0.5,
    }
    edge, middle = summary["places"]["edge"], summary["places"]["middle"]
    assert (edge["scenes"], edge["successes"], edge["k5_within_0_9_mm"]) == (3, 1, 1)
    assert (middle["scenes"], middle["successes"], middle["k5_within_0_9_mm"]) == (2, 2, 2)
    assert summary["edge_share_of_failures"] == 1.0
    assert summary["ports"][5]["success_rate"] is None  # no scene there
    by_port.plot(summary, tmp_path / "by_port.png")
    assert (tmp_path / "by_port.png").stat().st_size > 0
    with pytest.raises(ValueError, match="outside a row"):
        by_port.summarise([{"target_port": 18, "success": True}])


def test_a_final_look_counts_the_k5_the_gripper_ended_on():
    # The first detection 1.4 mm off, the final look 0.3 mm: the goal used was the second.
    record = {"success": True, "target_port": 0, "keypoint_error_mm": [0.1] * 4 + [1.4]}
    assert not by_port.k5_within(record)
    assert by_port.k5_within({**record, "final_look_k5_error_mm": 0.3})
    assert not by_port.k5_within({**record, "keypoint_error_mm": [None] * 5})
