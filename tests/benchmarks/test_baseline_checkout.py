"""The baseline folder check shared by the side-by-side benchmarks."""
from __future__ import annotations

from pathlib import Path

import pytest

from benchmarks.baseline_checkout import baseline_root, package_in, require_package
from preempt_base import InvalidInputError


def test_a_folder_holding_what_is_needed_is_returned_resolved(tmp_path: Path) -> None:
    (tmp_path / "planner").mkdir()
    (tmp_path / "planner" / "__init__.py").write_text("")
    (tmp_path / "benchmarks").mkdir()
    assert baseline_root(tmp_path / "planner" / "..", ("planner/__init__.py", "benchmarks/")) == tmp_path


@pytest.mark.parametrize(("files", "folders", "missing"), [
    ((), (), "planner/__init__.py, benchmarks/$"),
    ((), ("planner",), "planner/__init__.py, benchmarks/$"),
    # a file where a folder is needed, and a folder where a file is
    (("benchmarks",), ("planner/__init__.py",), "planner/__init__.py, benchmarks/$"),
    ((), ("planner", "benchmarks"), "planner/__init__.py$"),
    (("planner/__init__.py",), (), "benchmarks/$"),
])
def test_what_is_missing_is_named(tmp_path: Path, files: tuple[str, ...], folders: tuple[str, ...],
                                  missing: str) -> None:
    for folder in folders:
        (tmp_path / folder).mkdir(parents=True)
    for file in files:
        (tmp_path / file).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / file).write_text("")
    with pytest.raises(InvalidInputError, match=f"must be a source folder holding planner/__init__.py, "
                                                f"benchmarks/ .*it lacks {missing}"):
        baseline_root(tmp_path, ("planner/__init__.py", "benchmarks/"))


def test_a_baseline_package_is_found_under_the_name_it_had(tmp_path: Path) -> None:
    for name in ("common", "planner", "cli"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "__init__.py").write_text("")
    (tmp_path / "study").mkdir()  # a folder that is not a package
    assert package_in(tmp_path, "preempt_base") == "common"
    assert package_in(tmp_path, "preempt_cli") == "cli"
    assert package_in(tmp_path, "planner") == "planner"
    assert package_in(tmp_path, "study") is None  # split out later: no figure there


def test_a_package_a_benchmark_runs_is_required(tmp_path: Path) -> None:
    (tmp_path / "cli").mkdir()
    (tmp_path / "cli" / "__init__.py").write_text("")
    assert require_package(tmp_path, "preempt_cli") == "cli"
    with pytest.raises(InvalidInputError, match=r"holding benchmarks/: a checkout of the project$"):
        require_package(tmp_path, "benchmarks")
    with pytest.raises(InvalidInputError, match=r"holding preempt_base/ \(or common/, its earlier name\)"):
        require_package(tmp_path, "preempt_base")
