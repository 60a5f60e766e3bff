"""benchmarks/final_look_first_pose.py asks look_again for the first pose alone."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import final_look_first_pose  # noqa: E402


def test_the_final_look_is_asked_for_the_first_pose_alone(monkeypatch):
    calls = []

    def recorder(scene, models, first, config=None, second_look=True, poses=None):
        calls.append((scene, models, first, config, second_look, poses))
        return "estimate", True

    monkeypatch.setattr(final_look_first_pose, "_look_again", recorder)
    # DetectedGoals.final_goal passes the source's final_second_look (True) and final_poses
    # positionally
    poses = ((-0.01, 0.03), (0.01, 0.03))
    assert final_look_first_pose.first_pose_look_again("s", "m", "f", "c", True, poses) == (
        "estimate",
        True,
    )
    assert calls == [("s", "m", "f", "c", False, None)]
