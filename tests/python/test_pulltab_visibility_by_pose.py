"""benchmarks/pulltab_visibility_by_pose.py: shares whose answer is known, and a real render."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import pulltab_visibility_by_pose as visibility  # noqa: E402


def test_shares_per_pose_and_port_group():
    """Four tabs (ports 0 and 16 at the edges, 5 and 9 in the middle), two poses."""
    seen = np.ones((4, 2, 2, 5), dtype=bool)
    seen[0, 0, 1, 4] = False  # edge tab: k5 hidden in one view of the first pose
    seen[1, :, :, 4] = False  # middle tab: k5 hidden everywhere
    seen[2, 1, 0, 0] = False  # edge tab: k1 hidden in one view of the second pose
    result = visibility.summarize(seen, np.array([0, 5, 16, 9]), [3.0, 5.0])
    edge, middle = result["groups"]["edge_ports"], result["groups"]["middle_ports"]
    assert edge["tabs"] == 2 and middle["tabs"] == 2
    assert edge["k5_both_views"] == [0.5, 1.0]
    assert edge["k5_one_view_or_more"] == [1.0, 1.0]
    assert edge["goals_both_views"] == [0.5, 0.5]
    assert middle["k5_both_views"] == [0.5, 0.5] and middle["k5_one_view_or_more"] == [0.5, 0.5]
    assert result["groups"]["all"]["k5_both_views"] == [0.5, 0.75]
    with pytest.raises(ValueError, match="poses"):
        visibility.summarize(seen, np.array([0, 5, 16, 9]), [3.0])
    with pytest.raises(ValueError, match="one port per tab"):
        visibility.summarize(seen, np.array([0, 5]), [3.0, 5.0])


def test_a_rig_far_above_sees_nothing_and_the_shipped_pose_sees_the_target():
    """The gantry only translates: 15 cm above the tip at 0.2 m the tab lies 37 degrees below
    the optical axis, outside the 22.5 degree half field of view, so no key point is seen;
    from the benchmark's pose the target tab's hinge corners are in view."""
    from tabgrasp.bench import scene_seed
    from tabgrasp.bench.pulltabs import NOMINAL_TIP, PullTabBenchConfig
    from tabgrasp.sim import SceneConfig, gantry_pose, make_scene
    from tabgrasp.switch import port_hinge

    scene = make_scene(scene_seed(0, 0), SceneConfig(tab_model="parametric"))
    tab = scene.target_cable
    hinge = port_hinge(scene, scene.occupied_ports[tab])
    rig = PullTabBenchConfig().rig
    far_above = scene.render(gantry_pose(hinge + NOMINAL_TIP, 0.2, (0.0, 0.15)), rig)
    assert not visibility.tab_visibility(far_above, scene.keypoints[tab], tab).any()
    shipped = scene.render(gantry_pose(hinge + NOMINAL_TIP, 0.2, (0.0, 0.03)), rig)
    seen = visibility.tab_visibility(shipped, scene.keypoints[tab], tab)
    assert seen.shape == (2, 5) and seen.sum() > 0


def test_after_the_plan_the_gripper_is_at_the_target_when_the_rig_looks(monkeypatch):
    # Truth: the simulated tip of the plan on the simulator's goals (99 % within 1 mm over
    # 200 scenes, RESULTS.md section 4), read at the moment of each render.
    from tabgrasp.sim import Scene

    renders = []
    original = Scene.render

    def spy(self, *args, **kwargs):
        renders.append((np.linalg.norm(self.gripper_tip - self.pp), kwargs.get("show_gripper")))
        return original(self, *args, **kwargs)

    monkeypatch.setattr(Scene, "render", spy)
    data = visibility.collect(1, 0, [3.0], 0.2, target_only=True, after_plan=True)
    assert data["seen"].shape == (1, 1, 2, 5) and data["tip_error"].shape == (1,)
    assert data["tip_error"][0] < 1e-3
    assert renders and all(gap < 1e-3 and shown for gap, shown in renders)
    monkeypatch.setattr(Scene, "render", original)
    before = visibility.collect(1, 0, [3.0], 0.2, target_only=True)
    assert "tip_error" not in before and before["port"][0] == data["port"][0]
    with pytest.raises(ValueError, match="target_only"):
        visibility.collect(1, 0, [3.0], 0.2, after_plan=True)
