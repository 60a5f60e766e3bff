"""The whole cable perception pipeline on a rendered scene, and the planner fed by it."""

import numpy as np
import pytest

from tabgrasp.bench.observers import BenchPerceptionObserver, scan_camera
from tabgrasp.bench.perception import evaluate_scene
from tabgrasp.perception.cables import PerceptionConfig
from tabgrasp.planning.loop import run_strategy
from tabgrasp.planning.strategies import strategy
from tabgrasp.sim import make_scene

SEED = 4
# Every test renders and perceives a whole scene (about 40 s and more each on 2 cores).
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def scene():
    return make_scene(SEED)


def test_local_perception_meets_its_accuracy_targets_on_one_scene():
    (record,) = evaluate_scene(SEED, [PerceptionConfig(scan="local")])
    assert record["chamfer_mm"] < 2.0
    assert record["completeness_near"] > 0.9
    assert record["purity"] > 0.9
    assert record["mask_iou"] == 1.0  # ground-truth masks


def test_the_planner_fed_by_perception_chooses_the_true_target_and_succeeds(scene):
    config = PerceptionConfig(scan="local")
    observer = BenchPerceptionObserver(config, scan_camera(config))
    truth = run_strategy(scene, strategy("tabgrasp"))
    perceived = run_strategy(scene, strategy("tabgrasp"), observer=observer)
    assert perceived["target_chosen_right"]
    # Both succeed on this seed (measured): an equality of two failures would hide a
    # perception that broke the plan and a planner that broke on the truth alike.
    assert (truth["success"], truth["reason"]) == (True, "success")
    assert (perceived["success"], perceived["reason"]) == (True, "success")
    # The same state is perceived once: a second planner reuses it.
    before = observer.last
    run_strategy(scene, strategy("paper"), observer=observer)
    assert observer.last is before
    clouds, extra = observer(scene)
    assert len(clouds) >= 3 and all(c.shape[1] == 3 for c in clouds)
    assert np.isfinite(extra).all()


RENDER_THEN_PLAN = """
from tabgrasp._runtime import has_rendered, worker_context
from tabgrasp.bench.planning import run_planning
from tabgrasp.sim import gantry_pose, make_scene

scene = make_scene({seed})
assert not has_rendered() and worker_context().get_start_method() == "fork"
scene.render(gantry_pose(scene.keypoints[scene.target_cable][4], 0.2, (0.0, 0.05)))
assert has_rendered() and worker_context().get_start_method() == "spawn"
summary = run_planning(2, {seed}, ["tabgrasp"], workers=2, perception="local", progress=False)
print("planned", summary["planners"]["tabgrasp"]["scenes"])
"""


def test_perception_workers_of_a_process_that_rendered_finish():
    """Bug fixed: workers forked from a process that had rendered hung at their first render
    (they inherit the GL context, not Mesa's threads); such a process now spawns them."""
    import subprocess
    import sys

    result = subprocess.run(
        [sys.executable, "-c", RENDER_THEN_PLAN.format(seed=SEED)],
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert "planned 2" in result.stdout
