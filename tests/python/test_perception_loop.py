"""The whole cable perception pipeline on a rendered scene, and the planner fed by it."""

import numpy as np
import pytest

from tabgrasp.bench.perception import PerceptionConfig, PerceptionObserver, evaluate_scene
from tabgrasp.bench.strategies import run_strategy, strategy
from tabgrasp.sim import make_scene

SEED = 4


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
    observer = PerceptionObserver(PerceptionConfig(scan="local"))
    truth = run_strategy(scene, strategy("tabgrasp"))
    perceived = run_strategy(scene, strategy("tabgrasp"), observer=observer)
    assert perceived["target_chosen_right"]
    assert perceived["success"] == truth["success"]
    # The same state is perceived once: a second planner reuses it.
    before = observer.last
    run_strategy(scene, strategy("paper"), observer=observer)
    assert observer.last is before
    clouds, extra = observer(scene)
    assert len(clouds) >= 3 and all(c.shape[1] == 3 for c in clouds)
    assert np.isfinite(extra).all()
