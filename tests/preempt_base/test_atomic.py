"""Atomic writers: an output is complete or absent, and file-system failures are the project's error."""

from __future__ import annotations

import errno
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from preempt_base import InvalidInputError, OutputError
from preempt_base.atomic import (
    atomic_directory,
    atomic_open,
    atomic_save,
    atomic_write_text,
    check_output,
    output_lock,
)

ROOT = Path(__file__).resolve().parents[2]


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if ".partial" in p.name)


def test_write_replaces_whole_and_leaves_no_temporaries(tmp_path):
    target = tmp_path / "a" / "b.txt"
    atomic_write_text(target, "one")
    atomic_write_text(target, "two")
    assert target.read_text() == "two" and _leftovers(target.parent) == []


@pytest.mark.parametrize("fail_at", ["write", "replace"])
def test_a_failure_keeps_the_previous_file(tmp_path, monkeypatch, fail_at):
    target = tmp_path / "out.csv"
    target.write_text("previous")
    if fail_at == "replace":
        def full(*_args, **_kwargs):
            raise OSError(errno.ENOSPC, "No space left on device")
        monkeypatch.setattr(os, "replace", full)
        with pytest.raises(OutputError, match=rf"cannot write {target}: no space left on the device"):
            atomic_write_text(target, "new")
    else:
        with pytest.raises(RuntimeError), atomic_open(target) as handle:
            handle.write("half")
            raise RuntimeError("writer crashed")
    assert target.read_text() == "previous" and _leftovers(tmp_path) == []


def test_a_writer_that_produces_nothing_leaves_no_empty_file(tmp_path):
    target = tmp_path / "episode.gif"
    with pytest.raises(OutputError, match="empty file"):
        atomic_save(target, lambda tmp: None)
    assert not target.exists() and _leftovers(tmp_path) == []


def test_the_target_is_a_folder(tmp_path):
    (tmp_path / "x.png").mkdir()
    with pytest.raises(OutputError, match="is a folder, not a file"):
        atomic_write_text(tmp_path / "x.png", "data")


def test_the_parent_is_a_file(tmp_path):
    (tmp_path / "f").write_text("")
    with pytest.raises(OutputError, match=r"is a file, not a folder"):
        atomic_write_text(tmp_path / "f" / "x.txt", "data")


def test_a_name_too_long(tmp_path):
    with pytest.raises(OutputError, match="path too long"):
        atomic_write_text(tmp_path / ("n" * 300 + ".txt"), "data")
    with pytest.raises(OutputError, match="path too long"):
        check_output(tmp_path / ("n" * 300), overwrite=False, kind="dir")


def test_a_directory_appears_complete_or_not_at_all(tmp_path):
    target = tmp_path / "report"
    with pytest.raises(RuntimeError), atomic_directory(target) as tmp:
        (tmp / "table1.csv").write_text("a")
        raise RuntimeError("plot failed")
    assert not target.exists() and os.listdir(tmp_path) == []
    with atomic_directory(target) as tmp:
        (tmp / "table1.md").write_text("b")
    assert os.listdir(target) == ["table1.md"]
    with atomic_directory(target) as tmp:  # into an existing folder: file by file
        (tmp / "table1.csv").write_text("c")
    assert sorted(os.listdir(target)) == ["table1.csv", "table1.md"]
    with atomic_directory(target, replace=True) as tmp:
        (tmp / "only.txt").write_text("d")
    assert os.listdir(target) == ["only.txt"] and len(os.listdir(tmp_path)) == 1


@pytest.mark.parametrize(("make", "kind", "overwrite", "error", "match"), [
    ("file", "file", False, InvalidInputError, r"--out .* exists; pass --overwrite"),
    ("file", "dir", True, InvalidInputError, r"--out .* is a file; it must be a folder"),
    ("dir", "file", True, InvalidInputError, r"--out .* is a folder; it must be a file name"),
    ("full dir", "dir", False, InvalidInputError, r"exists and is not empty; pass --overwrite"),
])
def test_check_output_policy(tmp_path, make, kind, overwrite, error, match):
    path = tmp_path / "out"
    if make == "file":
        path.write_text("x")
    else:
        path.mkdir()
        (path / "f").write_text("data")
    with pytest.raises(error, match=match):
        check_output(path, overwrite=overwrite, kind=kind)


def test_check_output_allows_new_paths_and_empty_folders(tmp_path):
    (tmp_path / "empty").mkdir()
    check_output(tmp_path / "empty", overwrite=False, kind="dir")
    check_output(tmp_path / "new" / "deeper" / "m.json", overwrite=False, kind="file")


def test_the_lock_is_exclusive_across_processes_and_released_by_death(tmp_path):
    target = tmp_path / "study"
    holder = subprocess.Popen([sys.executable, "-c", textwrap.dedent(f"""
        import sys, time
        sys.path.insert(0, {str(ROOT)!r})
        from preempt_base.atomic import output_lock
        with output_lock({str(target)!r}):
            print("locked", flush=True)
            time.sleep(60)
        """)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(OutputError, match="is being written by another process"), output_lock(target):
            pass
    finally:
        holder.kill()  # SIGKILL: the kernel drops its lock
        holder.wait()
    with output_lock(target), output_lock(target):  # free again; re-entrant in one process
        pass


def test_replacing_a_folder_is_one_exchange_or_recoverable(tmp_path, monkeypatch):
    from preempt_base import atomic

    target, new = tmp_path / "data", tmp_path / "new"
    for folder, text in ((target, "old"), (new, "new")):
        folder.mkdir()
        (folder / "f").write_text(text)
    atomic.replace_directory(new, target)
    assert (target / "f").read_text() == "new" and sorted(os.listdir(tmp_path)) == ["data"]
    # Without an exchange (another OS), a crash between the two renames leaves the old folder
    # aside; recover_directory puts it back.
    monkeypatch.setattr(atomic, "_exchange", lambda a, b: False)
    new.mkdir()
    real_rename = os.rename
    calls = []

    def crash_on_second(src, dst):
        calls.append(src)
        if len(calls) == 2:
            raise KeyboardInterrupt("killed between the renames")
        real_rename(src, dst)
    monkeypatch.setattr(os, "rename", crash_on_second)
    with pytest.raises(KeyboardInterrupt):
        atomic.replace_directory(new, target)
    monkeypatch.setattr(os, "rename", real_rename)
    assert not target.exists()
    atomic.recover_directory(target)
    assert (target / "f").read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data", "new"]


@pytest.mark.parametrize("foreign", [[], ["notes.txt"], ["inside", "notes.txt"]])
def test_a_folder_is_replaced_only_while_it_holds_nothing_foreign(tmp_path, foreign):
    from preempt_base.atomic import foreign_entries

    target = tmp_path / "out"
    target.mkdir()
    (target / "own.txt").write_text("old")
    for name in foreign:
        (target / name).write_text("theirs")
    assert foreign_entries(target, {"own.txt"}) == sorted(foreign)
    if not foreign:
        with atomic_directory(target, replace=True, owned={"own.txt"}) as tmp:
            (tmp / "own.txt").write_text("new")
        assert (target / "own.txt").read_text() == "new"
        return
    message = re.escape(f"holds {', '.join(sorted(foreign))}, which the writer did not")
    with (pytest.raises(InvalidInputError, match=message),
          atomic_directory(target, replace=True, owned={"own.txt"}, what="the writer") as tmp):
        (tmp / "own.txt").write_text("new")
    assert sorted(p.name for p in target.iterdir()) == sorted(["own.txt", *foreign])
    assert (target / "own.txt").read_text() == "old"
