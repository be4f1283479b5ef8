"""Imports run one way: common <- vehicle <- scenarios <- constraints <- planner <- benchmarks <- cli."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ORDER = ("common", "vehicle", "scenarios", "constraints", "planner", "benchmarks", "cli")


def _imported_packages(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names & set(ORDER)


@pytest.mark.parametrize("package", ORDER)
def test_no_tier_imports_a_tier_above_it(package: str) -> None:
    above = set(ORDER[ORDER.index(package) + 1:])
    offenders = {str(path.relative_to(ROOT)): sorted(_imported_packages(path) & above)
                 for path in (ROOT / package).rglob("*.py") if _imported_packages(path) & above}
    assert not offenders, f"{package} imports from a tier above it: {offenders}"


def test_the_order_is_checked_on_a_real_upward_import(tmp_path: Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text("from benchmarks import run_episode\nimport planner.stack\n", encoding="utf-8")
    assert _imported_packages(bad) == {"benchmarks", "planner"}
