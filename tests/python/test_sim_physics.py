"""The scene physics of issue 26: physical ties, exact sampled slack, harm measured in every
run, and the paper-replication model kept bit for bit (docs/decisions/0019)."""

from __future__ import annotations

import hashlib
import json

import mujoco
import numpy as np
import pytest

pytest.importorskip("mujoco")

from tabgrasp.sim import SceneConfig, make_scene  # noqa: E402

FAITHFUL = SceneConfig.faithful()
SEED = 3
# The first two scenes of `run_planning(5, 0, ["paper", "tabgrasp"])` recorded before the
# faithful physics existed: (reason, tip error, steps, sha256 of the record's fields that do
# not time anything, JSON with sorted keys, first 16 hex digits).
REPLICATION_RECORDS = {
    (1484405855, "paper"): ("success", 0.00010913257508489954, 550, "6048d1caea4f01af"),
    (1484405855, "tabgrasp"): ("success", 9.01594460161953e-05, 717, "6c64332448b36844"),
    (1982462498, "paper"): ("success", 0.00010084708357813735, 550, "a7f602b248ce04ad"),
    (1982462498, "tabgrasp"): ("success", 0.00010150254098558553, 631, "533e7fa9eade80bb"),
}
_RECORD_KEYS = (
    "planner replans expansions plan_status target_chosen_right success reason tip_error "
    "obstacles_above peak_contact_force max_obstacle_displacement max_end_drift "
    "physically_sane sim_steps sim_time_s path_length_m seed target_port"
).split()


def _pull(timestep: float, force: float, seconds: float = 0.5, cable: int = 0):
    """Pull cable ``cable``'s last capsule along the tie axis towards the module; returns
    (the held point's move along the pull, m; the tie's slide, m; the config)."""
    scene = make_scene(SEED, FAITHFUL.replace(timestep=timestep))
    scene.reset()
    last = scene._last_bodies[cable]
    direction = np.array([-float(scene._cable_sides[cable]), 0.0, 0.0])
    before = scene.held_points()[cable].copy()
    for _ in range(int(round(seconds / timestep))):
        scene.data.xfrc_applied[last, :3] = force * direction
        mujoco.mj_step(scene.model, scene.data)
    moved = float((scene.held_points()[cable] - before) @ direction)
    slide = float(scene.data.qpos[scene._tie_slide_qpos[cable]])
    return moved, slide, scene.config


@pytest.mark.parametrize("timestep", [0.001, 0.0005])
def test_tie_holds_below_the_slip_force(timestep):
    assert FAITHFUL.tie_slip_force > 0.3
    moved, slide, _ = _pull(timestep, 0.3)
    assert abs(moved) < 5e-4
    assert abs(slide) < 5e-4


def test_tie_slides_above_the_slip_force_within_its_slack():
    moved, slide, config = _pull(0.001, 2.0 * FAITHFUL.tie_slip_force)
    assert moved > 0.5 * config.tie_slide_range  # it slid, towards the module
    assert slide <= config.tie_slide_range + 5e-4  # bounded by the slack beyond the tie


def test_slack_is_sampled_and_realised_exactly():
    scene = make_scene(SEED, FAITHFUL)
    low, high = FAITHFUL.cable_slack_range
    requested = scene.cable_slack_requested
    assert ((requested >= low) & (requested <= high)).all()
    assert np.ptp(requested) > 0.0  # per cable, not one value
    nominal = scene.cable_slack_m / scene.cable_slack  # routing length of each cable
    assert np.abs(scene.cable_slack_m - requested * nominal).max() < 1e-3
    # the chain really is that long: boot end to held point along the built joints
    for points, length in zip(scene.cable_points(), nominal * (1.0 + requested)):
        assert np.linalg.norm(np.diff(points[2:], axis=0), axis=1).sum() == pytest.approx(
            length, abs=1e-3
        )
    # and the ends are in their ties after settling
    assert np.linalg.norm(scene.held_points() - scene.cable_ends, axis=1).max() < 2e-3
    # the other random draws are those of the same seed under the replication model
    replication = make_scene(SEED, SceneConfig.paper_replication())
    assert replication.occupied_ports == scene.occupied_ports
    # (the ends too, but for those within the tie's play of its rim, moved inwards)
    moved = np.linalg.norm(replication.cable_ends - scene.cable_ends, axis=1)
    assert moved.max() <= np.sqrt(2.0) * FAITHFUL.tie_play + 1e-9


def test_harm_fields_filled_and_an_over_force_push_is_harm():
    scene = make_scene(SEED, FAITHFUL)
    settled = scene.evaluate()
    n = scene.n_cables
    for name in ("tie_tension_n", "cable_contact_force_n", "min_bend_radius_m", "cable_slack_m"):
        assert len(getattr(settled, name)) == n
    assert settled.tie_end_inside and not settled.harm
    assert settled.max_tie_end_offset_m < 2e-3
    assert min(settled.min_bend_radius_m) > FAITHFUL.cable_min_bend_radius
    record = settled.to_dict()
    json.dumps(record)
    assert record["physics"] == "faithful"

    # Planted: press an obstacle's rigid connector boot 2.5 mm deeper than it lets the box go
    # (the servo then pushes with about kp * 2.5 mm = 10 N).
    obstacle = next(i for i in range(n) if i != scene.target_cable)
    front = scene._boot_points[obstacle][0]  # the module front, on the boot's axis
    top = FAITHFUL.cable_radius + 0.5 * FAITHFUL.gripper_height  # tip height on the boot
    above = front + np.array([0.0, -0.001, top + 0.004])
    scene.reset()
    scene.place_gripper(above)
    scene.move_gripper(np.array([above, above - [0.0, 0.0, 0.0065]]))
    pushed = scene.evaluate(goal=scene.gripper_tip)  # the tip test passes by construction
    assert pushed.max_servo_force_n > FAITHFUL.cable_force_limit
    assert max(pushed.cable_contact_force_n) > FAITHFUL.cable_force_limit
    assert pushed.harm and f"force:cable{obstacle}" in pushed.harm_events
    assert pushed.physically_sane and pushed.reason == "harm"


def test_paper_replication_equals_the_published_records():
    from tabgrasp.bench.planning import run_scene, scene_seed

    for index in range(2):
        seed = scene_seed(0, index)
        records = run_scene(seed, ["paper", "tabgrasp"], SceneConfig.paper_replication())
        for record in records:
            old = {k: v for k, v in record.items() if k in _RECORD_KEYS}
            digest = hashlib.sha256(json.dumps(old, sort_keys=True).encode()).hexdigest()[:16]
            reason, tip_error, steps, expected = REPLICATION_RECORDS[seed, record["planner"]]
            assert (record["reason"], record["tip_error"], record["sim_steps"]) == (
                reason,
                tip_error,
                steps,
            )
            assert digest == expected


def test_bench_records_the_physics():
    from tabgrasp.bench import run_planning

    summary = run_planning(1, 0, ["straight"], physics="faithful", progress=False)
    assert summary["run"]["physics"] == "faithful"
