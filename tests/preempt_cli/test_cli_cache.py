"""`preempt cache info | clear | build` on a cache folder of the test's own."""

from __future__ import annotations

import json
import math
import os
import time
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


@pytest.mark.skipif(cc.find_compiler() is None, reason=f"needs a C compiler: {cc.INSTALL_HINT}")
def test_info_lists_each_entry_most_recently_used_first(
        cache_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    x = ca.SX.sym("x")
    cache = CompiledCache(CacheSettings(directory=cache_dir, flag_sets=(("-O1",),)))
    # Two builds of one name (different code) and one other function; the first is loaded again
    # last, so it is the most recently used.
    first = ca.Function("cli_same", [x], [x + 1])
    for function in (first, ca.Function("cli_same", [x], [x + 2]), ca.Function("cli_other", [x], [x])):
        assert cache.function(function) is not None
    entries = sorted((cache_dir / "v1").iterdir(), key=lambda e: (e / "entry.json").stat().st_mtime)
    an_hour_ago = time.time() - 3600.0
    for age, entry in enumerate(reversed(entries)):  # distinct use times an hour ago, a minute apart
        os.utime(entry / "entry.json", (an_hour_ago - 60.0 * age,) * 2)
    reloading = CompiledCache(CacheSettings(directory=cache_dir, flag_sets=(("-O1",),)))
    assert reloading.function(first) is not None

    assert main(["cache", "info", "--json"]) == EXIT_OK
    listed = json.loads(capsys.readouterr().out)["result"]["entry_list"]
    assert [e["name"] for e in listed] == ["cli_same", "cli_other", "cli_same"]
    assert len({e["entry_id"] for e in listed}) == 3
    assert listed[0]["last_used_unix_s"] > listed[1]["last_used_unix_s"] > listed[2]["last_used_unix_s"]
    for e in listed:
        folder = cache_dir / "v1" / e["entry_id"]
        assert e["size_bytes"] == sum(f.stat().st_size for f in folder.iterdir())
        assert e["casadi"] == ca.CasadiMeta.version()
        assert abs(e["built_unix_s"] - time.time()) < 600.0
    assert main(["cache", "info"]) == EXIT_OK
    lines = capsys.readouterr().out.splitlines()
    header = next(i for i, line in enumerate(lines) if line.split()[:2] == ["last", "used"])
    rows = lines[header + 1:]
    assert [row.split()[-2] for row in rows] == ["cli_same", "cli_other", "cli_same"]
    assert [row.split()[-1] for row in rows] == [e["entry_id"][:12] for e in listed]


def test_info_of_an_entry_without_metadata_fields(cache_dir: Path) -> None:
    entry = cache_dir / "v1" / ("0" * 40)
    entry.mkdir(parents=True)
    (entry / "entry.json").write_text("{}")
    info = CompiledCache(CacheSettings(directory=cache_dir)).info()
    assert info.names == ("?",)
    (listed,) = info.entry_list
    assert (listed.name, listed.casadi, listed.size_bytes) == ("?", "", 2)
    assert math.isnan(listed.built_unix_s) and math.isfinite(listed.last_used_unix_s)
