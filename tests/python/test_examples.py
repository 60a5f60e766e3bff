"""The robot-side example runs through the library alone and reaches its goal."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLE = Path(__file__).parents[2] / "examples" / "python" / "run_on_robot.py"


def test_the_robot_example_imports_nothing_from_the_benchmarks():
    tree = ast.parse(EXAMPLE.read_text())
    modules = [node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)]
    plain = [node for node in ast.walk(tree) if isinstance(node, ast.Import)]
    modules += [alias.name for node in plain for alias in node.names]
    assert modules and not any(m.startswith("tabgrasp.bench") for m in modules)


@pytest.mark.slow
def test_the_robot_example_perceives_plans_and_reseats():
    # seed 3: the first look finds the tab and the simulator's check passes (checked by hand)
    run = subprocess.run(
        [sys.executable, str(EXAMPLE), "--seed", "3"], capture_output=True, text=True, timeout=600
    )
    assert run.returncode == 0, run.stderr[-2000:]
    assert "first look: p_p" in run.stdout
    assert "the simulator's check: success" in run.stdout
    assert "disconnected yes, reseated yes" in run.stdout  # the module went out and back
