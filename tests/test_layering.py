"""Imports run one way: common <- vehicle <- scenarios <- constraints <- planner <- benchmarks <- cli."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ORDER = ("preempt_base", "vehicle", "scenarios", "study", "constraints", "planner", "benchmarks",
         "preempt_cli")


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


def _module_graph() -> dict[str, set[str]]:
    """Every project module and the project modules it imports, at any depth of the file."""
    modules: dict[str, Path] = {}
    for package in ORDER:
        for path in (ROOT / package).rglob("*.py"):
            parts = path.relative_to(ROOT).with_suffix("").parts
            modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        edges: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                edges.update(alias.name for alias in node.names if alias.name in modules)
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                for alias in node.names:
                    target = f"{node.module}.{alias.name}"
                    edges.add(target if target in modules else node.module)
        graph[name] = {e for e in edges if e in modules and e != name}
    return graph


def test_no_import_circle_between_files() -> None:
    # A package's __init__ importing its own modules is how it exports them; a module importing
    # its package's __init__ back, or two modules importing each other (even inside a function),
    # is a circle that works only by the order of imports.
    networkx = pytest.importorskip("networkx")
    graph = networkx.DiGraph([(a, b) for a, targets in _module_graph().items() for b in targets])
    cycles = sorted(sorted(c) for c in networkx.simple_cycles(graph) if len(c) > 1)
    assert not cycles, f"import circles between files: {cycles[:10]}"
