"""The goals' rule (tabgrasp.grasp_goals): p_p under k5 and under the boot's ceiling.

Truths: closed-form goals of synthetic key points, and the simulated gripper on a scene whose
tab rises to its tip: from the ceiling the straight move reaches p_f, from the fixed drop's
height the target cable's boot stops it (where the config puts the boot's front).
"""

from __future__ import annotations

import numpy as np
import pytest

from tabgrasp.bench.planning import scene_seed
from tabgrasp.grasp_goals import GoalRule, grasp_goals
from tabgrasp.planning.loop import run_strategy
from tabgrasp.planning.strategies import strategy
from tabgrasp.sim import SceneConfig, make_scene
from tabgrasp.switch import port_hinge

RULE = GoalRule(pregrasp_drop=0.012, ceiling_below_hinge=0.01)
HINGE = np.array([0.02, -0.015, 0.0117])  # the ceiling at z = 1.7 mm


def tab(k5_z: float) -> np.ndarray:
    """k1..k5 of a 35 mm tab at the hinge, its tip at height ``k5_z`` (m)."""
    return np.array(
        [
            [0.016, -0.015, 0.0117],
            [0.024, -0.015, 0.0117],
            [0.018, -0.045, 0.5 * (0.0117 + k5_z)],
            [0.022, -0.045, 0.5 * (0.0117 + k5_z)],
            [0.020, -0.050, k5_z],
        ]
    )


def test_a_low_tip_gives_the_fixed_drop_and_a_high_tip_the_ceiling():
    pp, pf = grasp_goals(tab(0.011), RULE, HINGE)
    np.testing.assert_allclose(pp, [0.020, -0.050, 0.011 - 0.012], atol=1e-15)
    np.testing.assert_allclose(pf, [0.020, -0.015, 0.011 - 0.012], atol=1e-15)
    pp, pf = grasp_goals(tab(0.018), RULE, HINGE)
    np.testing.assert_allclose(pp, [0.020, -0.050, 0.0017], atol=1e-15)
    np.testing.assert_allclose(pf, [0.020, -0.015, 0.0017], atol=1e-15)
    # the ceiling follows the hinge: the robot's estimated switch pose moves it
    pp, _ = grasp_goals(tab(0.018), RULE, HINGE + [0.0, 0.0, 0.0005])
    assert pp[2] == pytest.approx(0.0022, abs=1e-15)


def test_the_rule_of_a_config_is_its_geometry():
    config = SceneConfig()
    rule = GoalRule.from_config(config)
    assert rule.pregrasp_drop == config.pregrasp_drop
    # 4.25 mm to the boot's axis, 1 mm boot radius, 3 mm half gripper, 1 mm clearance
    assert rule.ceiling_below_hinge == pytest.approx(0.00925, abs=1e-15)
    looser = GoalRule.from_config(config.replace(pregrasp_boot_clearance=0.002))
    assert looser.ceiling_below_hinge == pytest.approx(0.01025, abs=1e-15)


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match=r"\(5, 3\)"):
        grasp_goals(np.zeros((4, 3)), RULE, HINGE)
    with pytest.raises(ValueError, match="hinge"):
        grasp_goals(tab(0.011), RULE, [0.0, np.nan, 0.0])
    with pytest.raises(ValueError, match="hinge"):
        grasp_goals(tab(0.011), RULE, [0.0, 0.0])
    with pytest.raises(ValueError, match="pregrasp_drop"):
        GoalRule(-0.001, 0.01)
    with pytest.raises(ValueError, match="ceiling_below_hinge"):
        GoalRule(0.012, np.inf)
    with pytest.raises(ValueError, match="pregrasp_boot_clearance"):
        SceneConfig(pregrasp_boot_clearance=-0.001)


@pytest.mark.slow
def test_from_the_ceiling_the_gripper_reaches_pf_and_from_the_drop_the_boot_stops_it():
    config = SceneConfig(tab_model="parametric", cable_rest_shape="straight")
    scene = make_scene(scene_seed(4242, 1), config)  # its tab rises: p_p is at the ceiling
    hinge = port_hinge(scene, scene.target_port)
    k5 = scene.keypoints[scene.target_cable][4]
    dropped = k5[2] - config.pregrasp_drop
    ceiling = hinge[2] - GoalRule.from_config(config).ceiling_below_hinge
    assert dropped > ceiling + 0.002 and scene.pp[2] == pytest.approx(ceiling, abs=1e-15)
    run = run_strategy(scene, strategy("tabgrasp"), keep_path=True)
    assert run["success"], run["reason"]
    scene.move_gripper(np.vstack([scene.gripper_tip, scene.pf]), hold_time=0.1)
    assert np.linalg.norm(scene.gripper_tip - scene.pf) < 1e-3
    # the fixed drop's p_f: the same plan, up at p_p (under the tab), then in at that height
    scene.reset()
    assert run_strategy(scene, strategy("tabgrasp"))["success"]
    high_pp = scene.pp + [0.0, 0.0, dropped - ceiling]
    high_pf = scene.pf + [0.0, 0.0, dropped - ceiling]
    scene.move_gripper(np.vstack([scene.gripper_tip, high_pp, high_pf]), hold_time=0.1)
    boot_front = -(config.module_standout + config.cable_boot_length + config.cable_radius)
    assert scene.gripper_tip[1] == pytest.approx(boot_front, abs=1e-3)
    assert high_pf[1] - scene.gripper_tip[1] > 0.015
