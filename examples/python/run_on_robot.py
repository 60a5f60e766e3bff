"""The robot's job through the library: look at the target tab, perceive the cables, choose a
start in front of the cables seen, plan the push, move, look again, move to the final estimate,
grasp the tab, pull the module out and seat it again. No import of ``tabgrasp.bench``.

Here the robot is the simulator (:class:`tabgrasp.sim.SimulatedRobot` gives its cameras as a
``capture(T_world_rig) -> views`` callable); on hardware, pass your own capture and gripper.

    python examples/python/run_on_robot.py --seed 3
"""

from __future__ import annotations

import argparse

from tabgrasp.grasp_goals import GoalRule
from tabgrasp.perception.cables import PerceptionConfig, PerceptionObserver
from tabgrasp.planning.goals import PLANNED_CORRECTION_ABOVE, DetectedGoals, SceneWithGoals
from tabgrasp.planning.loop import perceived_start, run_strategy
from tabgrasp.planning.strategies import strategy
from tabgrasp.switch import port_hinge


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=3, help="scene seed")
    parser.add_argument("--planner", default="tabgrasp")
    args = parser.parse_args()

    from tabgrasp.models import CableSegmenter

    goals = DetectedGoals()
    segmenter = CableSegmenter.load()

    from tabgrasp.sim import SceneConfig, SimulatedRobot, loop_appearance, make_scene
    from tabgrasp.sim.reseat import run_reseat
    from tabgrasp.sim.reseat_config import ReseatConfig

    scene = make_scene(args.seed, SceneConfig(tab_model="parametric", reseat=ReseatConfig()))
    robot = SimulatedRobot(scene, appearance=loop_appearance(scene))
    hinge = port_hinge(scene, scene.target_port)  # the switch model: where the port is

    rule = GoalRule.from_config(scene.config)  # p_p, p_f from the key points and the hinge
    estimate = goals.first_look(robot.capture, hinge, rule)
    if not estimate.found:
        print("the target tab was not found")
        return 1
    print(f"first look: p_p {estimate.pp.round(4)} m, {estimate.poses} rig poses")

    cables = PerceptionObserver(
        PerceptionConfig(scan="local", masks="learned"),
        capture_for=lambda planned: SimulatedRobot(planned, show_gripper=False).capture,
        segmenter=segmenter,
    )
    planned = SceneWithGoals(scene, estimate)  # the planner sees the estimates, not the truth
    start, free = perceived_start(planned, cables)  # in front of the cables the scan saw
    scene.set_start(start)  # on hardware: move the gripper there through free space
    print(f"start p_0 {start.round(4)} m ({'free' if free else 'no free start seen'})")
    record = run_strategy(
        planned,
        strategy(args.planner),
        keep_path=True,
        observer=cables,
        final_goal=goals.final_goal_hook(robot.capture, hinge, rule),
        plan_correction_above=PLANNED_CORRECTION_ABOVE,  # a longer correction is planned
    )
    print(
        f"plan {record['plan_status']}, final look moved the goal "
        f"{record.get('final_look_correction_mm', 0.0):.2f} mm; the simulator's check: "
        f"{'success' if record['success'] else record['reason']}"
    )
    if "executed_path" not in record:
        return 1
    # to p_f, grasp at the final look's key points, pull out, push back, retreat
    reseat = run_reseat(
        scene,
        scene.evaluate(),
        record["executed_path"],
        pf=planned.pf,
        keypoints=planned.estimate.keypoints,
    )
    stages = ", ".join(f"{name} {'yes' if ok else 'no'}" for name, ok in reseat.stages.items())
    print(f"reseat: {stages}; the module came out {1e3 * reseat.module_max_out_m:.1f} mm")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
