"""The package's import layers (pyproject.toml [tool.importlinter], also `make lint`).

kernels -> {sim, perception, models, planning, datasets, training} -> bench -> cli, with
perception and models never importing sim, planning never importing sim or bench, and nothing
but cli importing cli. The contract is checked on the package's sources, and on a copy of them
with a back edge planted, to show that it catches one.
"""

import shutil
import site
import subprocess
import sys
from pathlib import Path

import pytest

importlinter = pytest.importorskip(
    "importlinter", reason="import-linter is in the test extra: pip install -e '.[test]'"
)

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "pyproject.toml"
PACKAGE = ROOT / "python" / "tabgrasp"

# lint-imports in a Python started without site (-S): the editable install's import hook would
# otherwise resolve `tabgrasp` to the working tree whatever the path says.
RUNNER = (
    "import sys; sys.path[:0] = sys.argv[1].split('|'); sys.argv = ['lint-imports'] + sys.argv[2:]"
    "\nfrom importlinter.cli import lint_imports_command; lint_imports_command()"
)


def lint_imports(source_root):
    """Runs lint-imports on the `tabgrasp` package below `source_root`: (exit code, output)."""
    paths = [str(source_root), str(Path(importlinter.__file__).resolve().parents[1])]
    paths += site.getsitepackages()
    command = [sys.executable, "-S", "-c", RUNNER, "|".join(paths), str(CONFIG)]
    result = subprocess.run(
        command + ["--no-cache", "--no-logo"],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=source_root,
    )
    return result.returncode, result.stdout + result.stderr


def copy_sources(destination):
    """The package's .py files (no weights, no compiled module) under destination/tabgrasp."""
    for source in PACKAGE.rglob("*.py"):
        if "__pycache__" in source.parts:
            continue
        target = destination / "tabgrasp" / source.relative_to(PACKAGE)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(source, target)
    return destination / "tabgrasp"


def test_package_keeps_the_import_contract():
    code, output = lint_imports(PACKAGE.parent)
    assert code == 0, (
        "tabgrasp's import layers are broken (pyproject.toml [tool.importlinter]; "
        "run `make lint` or `lint-imports` for the same report):\n" + output
    )


@pytest.mark.parametrize(
    ("package", "planted", "contract"),
    [
        ("perception", "tabgrasp.bench", "layers: kernels"),
        ("perception", "tabgrasp.sim", "perception never imports sim"),
        ("planning", "tabgrasp.bench", "planning never imports sim or bench"),
        ("sim", "tabgrasp.cli", "nothing but cli imports cli"),
    ],
)
def test_contract_catches_a_planted_back_edge(tmp_path, package, planted, contract):
    sources = copy_sources(tmp_path)
    importer = f"tabgrasp.{package}"
    edge = f"{importer} -> {planted}"

    code, before = lint_imports(tmp_path)
    assert edge not in before, before

    init = sources / package / "__init__.py"
    init.write_text(init.read_text() + f"\nimport {planted}  # planted back edge\n")
    code, after = lint_imports(tmp_path)
    assert code != 0, after
    broken = after.split("Broken contracts", 1)[-1]
    assert contract in broken, after
    assert edge in broken, after
