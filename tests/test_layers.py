"""The package's layers are a checked contract: ``lint-imports`` passes, and breaking a rule fails it.

The contracts live in pyproject.toml ([tool.importlinter]). The controller
package must import no robotics library and nothing of the plant side; a layer
never imports one above it; no module imports itself through a cycle.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LINT = shutil.which("lint-imports") or str(Path(sys.executable).with_name("lint-imports"))


def _lint(tree: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    return subprocess.run(
        [LINT, "--config", str(tree / "pyproject.toml"), "--no-cache"],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


def _copy_tree(tmp_path: Path) -> Path:
    tree = tmp_path / "tree"
    shutil.copytree(ROOT / "pinadapt", tree / "pinadapt", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tree / "pyproject.toml")
    return tree


def test_the_import_contracts_hold():
    result = _lint(ROOT)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "0 broken" in result.stdout


@pytest.mark.parametrize(
    "module,line,contract",
    [
        ("control/law.py", "import pinocchio", "The controller never sees the plant"),
        ("control/controller.py", "from pinadapt.plant import robot", "Layers"),
        ("plant/bounds.py", "from pinadapt.design import paper", "Layers"),
        ("sim/result.py", "from pinadapt.viz import figures", "Layers"),
    ],
)
def test_breaking_a_contract_fails_the_check(tmp_path, module, line, contract):
    tree = _copy_tree(tmp_path)
    path = tree / "pinadapt" / module
    path.write_text(path.read_text() + f"\n{line}  # deliberate violation\n")
    result = _lint(tree)
    assert result.returncode != 0, result.stdout
    broken = [ln for ln in result.stdout.splitlines() if ln.endswith("BROKEN")]
    assert any(ln.startswith(contract) for ln in broken), result.stdout


def test_no_import_cycle_between_modules():
    grimp = pytest.importorskip("grimp")
    graph = grimp.build_graph("pinadapt", exclude_type_checking_imports=True)
    mods = sorted(m for m in graph.modules if m.startswith("pinadapt"))
    cycles = [
        (a, b)
        for a in mods
        for b in graph.find_modules_directly_imported_by(a)
        if b.startswith("pinadapt") and b != a and graph.chain_exists(importer=b, imported=a)
    ]
    assert cycles == []
