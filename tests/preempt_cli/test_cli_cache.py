"""`preempt cache info | clear | build` on a cache folder of the test's own."""

from __future__ import annotations

import json
from pathlib import Path

import casadi as ca
import pytest

import planner.compiled_cache as cc
from planner.compiled_cache import CacheSettings, CompiledCache
from preempt_cli import EXIT_FAILURE, EXIT_OK, main


@pytest.fixture
def cache_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv(cc.CACHE_DIR_ENV, str(tmp_path / "cache"))
    return tmp_path / "cache"


@pytest.mark.skipif(cc.find_compiler() is None, reason=f"needs a C compiler: {cc.INSTALL_HINT}")
def test_info_lists_the_entries_and_clear_removes_them(
        cache_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    x = ca.SX.sym("x")
    cache = CompiledCache(CacheSettings(directory=cache_dir, flag_sets=(("-O1",),)))
    for k in range(2):
        assert cache.function(ca.Function(f"cli_probe_{k}", [x], [x + k])) is not None
    assert main(["cache", "info", "--json"]) == EXIT_OK
    info = json.loads(capsys.readouterr().out)["result"]
    assert info["directory"] == str(cache_dir)
    assert info["entries"] == 2 and info["names"] == ["cli_probe_0", "cli_probe_1"]
    assert info["total_bytes"] > 0 and info["compiler"]
    assert main(["cache", "info"]) == EXIT_OK
    text = capsys.readouterr().out
    assert f"folder:    {cache_dir}" in text and "cli_probe_1" in text
    assert main(["cache", "clear", "--json"]) == EXIT_OK
    assert json.loads(capsys.readouterr().out)["result"]["removed"] == 2
    assert main(["cache", "info", "--json"]) == EXIT_OK
    assert json.loads(capsys.readouterr().out)["result"]["entries"] == 0


def test_build_without_a_compiler_fails_with_the_install_hint(
        cache_dir: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv(cc.COMPILER_ENV, "none")
    assert main(["cache", "build"]) == EXIT_FAILURE
    assert "no C compiler found" in capsys.readouterr().err
    assert main(["cache", "info", "--json"]) == EXIT_OK
    assert json.loads(capsys.readouterr().out)["result"]["compiler"] is None
    assert not cache_dir.exists()
