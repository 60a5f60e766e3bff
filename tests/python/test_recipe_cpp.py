"""The shipped and the paper's planner: the header-only C++, the bindings and the Python task
loop plan the same trajectories on the cable clouds of 50 benchmark scenes, and those of the
reference.

``data/recipe_scenes.npz`` holds the first 50 scenes of benchmark seed 0: the observed cable
clouds (``clouds`` (P, 3), split by ``cloud_sizes`` into cables and by ``cables_per_scene``
into scenes), per scene ``vectors`` (7, 3) = k5, p0, p_p, p_f, gripper size, crop centre, crop
size and ``cable_radius``, and for ``tabgrasp`` and ``paper`` the reference plans
(``<planner>_trajectories`` split by ``<planner>_rows``, ``_status``, ``_message``), recorded
from the Python implementation of the recipe that ``include/tabgrasp/recipe.hpp`` replaces.
The C++ side is ``tests/cpp/recipe_replay.cpp``, built here.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from tabgrasp import PlannerConfig
from tabgrasp.planning.loop import observe, plan_once
from tabgrasp.planning.pregrasp import plan_approach
from tabgrasp.planning.strategies import strategy

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(__file__).with_name("data") / "recipe_scenes.npz"
# Planner name -> the recipe the replay program names.
RECIPES = {"tabgrasp": "shipped", "paper": "paper"}
TOLERANCE = 1e-9  # metres


class StoredObserver:
    """Hands the planner the recorded clouds of a scene."""

    def __init__(self, clouds: list[np.ndarray]) -> None:
        self.clouds = clouds

    def __call__(self, scene) -> tuple[list[np.ndarray], np.ndarray]:
        return self.clouds, np.zeros((0, 3))

    def true_cable(self, scene, index: int) -> int:
        return index


def _split(array: np.ndarray, sizes: np.ndarray) -> list[np.ndarray]:
    return np.split(array, np.cumsum(sizes)[:-1])


def _scenes():
    data = np.load(DATA)
    cables = _split(data["clouds"], data["cloud_sizes"])
    per_scene = np.cumsum(np.concatenate([[0], data["cables_per_scene"]]))
    references = {
        name: (_split(data[f"{name}_trajectories"], data[f"{name}_rows"]), data[f"{name}_status"])
        for name in RECIPES
    }
    for i, vectors in enumerate(data["vectors"]):
        k5, p0, pp, pf, gripper, crop_center, crop_size = vectors
        keypoints = np.zeros((1, 5, 3))
        keypoints[0, 4] = k5
        scene = SimpleNamespace(
            p0=p0,
            pp=pp,
            pf=pf,
            gripper_size=gripper,
            crop_center=crop_center,
            crop_size=crop_size,
            config=SimpleNamespace(cable_radius=float(data["cable_radius"][i])),
            keypoints=keypoints,
            target_cable=0,
            target_tip=k5,
        )
        reference = {
            name: (trajectories[i], str(status[i]))
            for name, (trajectories, status) in references.items()
        }
        yield scene, StoredObserver(cables[per_scene[i] : per_scene[i + 1]]), reference


def _compiler_command(output: Path) -> list[str] | None:
    compiler = os.environ.get("CXX") or shutil.which("c++") or shutil.which("g++")
    eigen = Path("/usr/include/eigen3")
    if compiler is None or not eigen.is_dir():
        return None
    source = ROOT / "tests" / "cpp" / "recipe_replay.cpp"
    return [
        compiler,
        "-O2",
        "-std=c++17",
        f"-I{ROOT / 'include'}",
        f"-I{eigen}",
        str(source),
        "-o",
        str(output),
    ]


@pytest.fixture(scope="module")
def replay(tmp_path_factory) -> Path:
    """The replay program: built in the C++ build tree when there is one (make test-cpp), else
    compiled here from the headers."""
    build = ROOT / os.environ.get("TABGRASP_CPP_BUILD", "build/cpp")
    if (build / "CMakeCache.txt").exists():
        subprocess.run(
            ["cmake", "--build", str(build), "--target", "tabgrasp_recipe_replay"],
            check=True,
            capture_output=True,
        )
        return build / "tests" / "cpp" / "tabgrasp_recipe_replay"
    output = tmp_path_factory.mktemp("replay") / "recipe_replay"
    command = _compiler_command(output)
    if command is None:
        pytest.skip("no C++ compiler with Eigen to build tests/cpp/recipe_replay.cpp")
    subprocess.run(command, check=True, capture_output=True)
    return output


def _case(recipe: str, scene, target: np.ndarray, obstacles: np.ndarray) -> str:
    numbers = [scene.p0, scene.pp, scene.pf, scene.gripper_size, scene.crop_size]
    numbers += [scene.crop_center - scene.pp, [scene.config.cable_radius], target, obstacles]
    body = " ".join(repr(float(x)) for block in numbers for x in np.ravel(block))
    return f"{recipe} {len(target)} {len(obstacles)}\n{body}\n"


def _read_plans(text: str) -> list[tuple[str, str, np.ndarray]]:
    lines, plans, at = text.splitlines(), [], 0
    while at < len(lines):
        _, status, rows = lines[at].split()
        message = lines[at + 1].removeprefix("message").strip()
        rows = int(rows)
        points = np.array(
            [[float(v) for v in line.split()] for line in lines[at + 2 : at + 2 + rows]]
        )
        plans.append((status, message, points.reshape(rows, 3)))
        at += 2 + rows
    return plans


def test_cpp_bindings_and_python_plan_the_reference_trajectories(replay):
    cases, expected = [], []
    worst = 0.0
    for scene, observer, reference in _scenes():
        target_points, obstacle_points, _ = observe(scene, strategy("paper"), observer)
        for name, recipe in RECIPES.items():
            old_trajectory, old_status = reference[name]
            looped, _ = plan_once(scene, strategy(name), scene.p0, observer)
            config = PlannerConfig.shipped() if recipe == "shipped" else PlannerConfig.paper()
            config = replace(
                config,
                crop_size=tuple(scene.crop_size),
                crop_offset=tuple(scene.crop_center - scene.pp),
            )
            bound = plan_approach(
                target_points,
                obstacle_points,
                scene.p0,
                scene.pp,
                scene.gripper_size,
                config,
                cable_radius=scene.config.cable_radius,
                final_goal=scene.pf,
            )
            for plan in (looped, bound):
                assert plan.status == old_status
                assert plan.trajectory.shape == old_trajectory.shape
                worst = max(worst, float(np.abs(plan.trajectory - old_trajectory).max()))
            assert looped.message == bound.message
            cases.append(_case(recipe, scene, target_points, obstacle_points))
            expected.append((old_status, looped.message, old_trajectory))
    assert len(cases) == 2 * 50
    run = subprocess.run(
        [str(replay)],
        input=f"{len(cases)}\n" + "".join(cases),
        capture_output=True,
        text=True,
        check=True,
    )
    replayed = _read_plans(run.stdout)
    assert len(replayed) == len(expected)
    for (status, message, trajectory), (old_status, old_message, old_trajectory) in zip(
        replayed, expected
    ):
        assert (status, message) == (old_status, old_message)
        assert trajectory.shape == old_trajectory.shape
        worst = max(worst, float(np.abs(trajectory - old_trajectory).max()))
    assert worst < TOLERANCE, f"trajectories differ by up to {worst:.3g} m"
