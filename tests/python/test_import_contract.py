"""The package's import layers (pyproject.toml [tool.importlinter], also `make lint`).

kernels -> {sim, perception, models, planning, datasets, training} -> bench -> cli, with
perception and models never importing sim, planning never importing sim or bench, and nothing
but cli importing cli. The contract is checked on the package's sources, and on a copy of them
with a back edge planted, to show that it catches one.
"""

import ast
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


@pytest.fixture(scope="module")
def unplanted_report(tmp_path_factory):
    """lint-imports' report on an unchanged copy of the sources."""
    root = tmp_path_factory.mktemp("unplanted")
    copy_sources(root)
    return lint_imports(root)[1]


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
def test_contract_catches_a_planted_back_edge(
    tmp_path, unplanted_report, package, planted, contract
):
    sources = copy_sources(tmp_path)
    edge = f"tabgrasp.{package} -> {planted}"
    assert edge not in unplanted_report, unplanted_report

    init = sources / package / "__init__.py"
    init.write_text(init.read_text() + f"\nimport {planted}  # planted back edge\n")
    code, after = lint_imports(tmp_path)
    assert code != 0, after
    broken = after.split("Broken contracts", 1)[-1]
    assert contract in broken, after
    assert edge in broken, after


def _root_imports(path):
    """(line, names) of each `from <tabgrasp root> import names` in a module of the package."""
    module = path.relative_to(PACKAGE.parent).with_suffix("").parts
    package = module[:-1]  # the package a relative import starts from (also for __init__)
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                target = ".".join(base + ((node.module,) if node.module else ()))
            else:
                target = node.module
            if target == "tabgrasp":
                yield node.lineno, [alias.name for alias in node.names]
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name == "tabgrasp":
                    yield node.lineno, ["tabgrasp"]


def test_root_package_imports_are_only_the_compiled_module():
    """The contracts ignore imports of the bare `tabgrasp` (the import graph's name for
    `from . import _core`): below cli, such an import may bring in `_core` and nothing else."""
    offenders = []
    for path in sorted(PACKAGE.rglob("*.py")):
        relative = path.relative_to(PACKAGE)
        if relative.parts[0] in ("cli", "cli.py") or relative == Path("__init__.py"):
            continue
        for line, names in _root_imports(path):
            if set(names) - {"_core"}:
                offenders.append(f"{relative}:{line} imports {names} from the tabgrasp root")
    assert not offenders, (
        "import these from their own modules (tabgrasp.camera, tabgrasp.planning, ...), not from "
        "the package root, so that the import contract sees the edge:\n" + "\n".join(offenders)
    )
