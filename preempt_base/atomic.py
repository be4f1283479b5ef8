"""Writing output files and folders atomically, with file-system failures as the project's error.

Every writer of the project goes through these helpers, so an output is either complete or
absent: a file is written to a temporary sibling in the same folder (same file system, so the
final :func:`os.replace` is atomic), flushed and ``fsync``-ed, then renamed over the target. A
failure at any point (disk full, read-only folder, a killed process) leaves the previous file,
or nothing, and never a truncated or 0-byte output. Folders of several outputs (a report, a
dataset) are built in a temporary sibling folder and renamed into place the same way.

File-system errors become :class:`preempt_base.OutputError` with the path and a plain-words reason
("no space left on the device", "read-only file system", ...), not a raw ``OSError``.

:func:`output_lock` is an exclusive, non-blocking advisory lock on an output, so two processes
writing the same output cannot both succeed; :func:`check_output` is the one overwrite policy
of the command line, checked before any work starts.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import sys
import tempfile
from collections.abc import Callable, Collection, Iterator
from pathlib import Path
from typing import IO

from preempt_base.errors import InvalidInputError, OutputError

__all__ = [
    "atomic_directory",
    "atomic_open",
    "atomic_save",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_output",
    "describe_os_error",
    "foreign_entries",
    "output_error",
    "output_lock",
    "recover_directory",
    "refuse_foreign_entries",
    "replace_directory",
]

_REASONS = {
    errno.ENOSPC: "no space left on the device",
    errno.EDQUOT: "disk quota exceeded",
    errno.EROFS: "read-only file system",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.ENAMETOOLONG: "path too long",
    errno.ENOTDIR: "a part of the path is a file, not a folder",
    errno.EISDIR: "the path is a folder, not a file",
    errno.EEXIST: "the path already exists",
    errno.ENOENT: "a folder on the path does not exist",
    errno.EIO: "input/output error",
}


def describe_os_error(error: OSError) -> str:
    """Plain-words reason of a file-system error (``strerror`` when the errno is not listed)."""
    return _REASONS.get(error.errno or -1, error.strerror or str(error))


def output_error(path: str | os.PathLike, error: OSError, action: str = "write") -> OutputError:
    """The project's error for a failed file-system operation on ``path``."""
    return OutputError(f"cannot {action} {path}: {describe_os_error(error)}")


def _fsync_dir(directory: Path) -> None:
    """Make a rename inside ``directory`` durable (best effort: not every file system allows it)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _temp_sibling(path: Path) -> Path:
    """A new, empty temporary file next to ``path`` that keeps its suffix.

    (writers such as matplotlib choose the format from it).
    """
    try:
        fd, name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".partial{path.suffix}", dir=path.parent)
    except OSError as error:
        raise output_error(path, error) from None
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    with contextlib.suppress(OSError):
        os.chmod(name, 0o666 & ~umask)  # mkstemp makes it private; outputs are not
    return Path(name)


def _ensure_parent(path: Path) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise OutputError(f"cannot write {path}: {path.parent} is a file, not a folder") from None
    except OSError as error:
        raise output_error(path, error, "create the folder of") from None


def _commit(tmp: Path, path: Path) -> None:
    if path.is_dir():
        raise OutputError(f"cannot write {path}: the path is a folder, not a file")
    os.replace(tmp, path)
    _fsync_dir(path.parent)


@contextlib.contextmanager
def _replacing(path: Path) -> Iterator[Path]:
    """A new temporary sibling of ``path`` that replaces it when the ``with`` block succeeds.

    A file-system error becomes the project's :class:`OutputError` naming ``path``; whatever
    happens, the temporary file does not outlive the block.
    """
    _ensure_parent(path)
    tmp = _temp_sibling(path)
    try:
        yield tmp
        _commit(tmp, path)
    except OSError as error:
        if isinstance(error, OutputError):
            raise
        raise output_error(path, error) from None
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def atomic_save(path: str | os.PathLike, write: Callable[[Path], object]) -> Path:
    """Let ``write(temp_path)`` produce the file, then move it to ``path`` atomically.

    ``write`` receives a temporary path in the same folder with the same suffix; an exception
    in it, or an empty result, leaves ``path`` as it was. Returns ``path``.

    Raises
    ------
    OutputError
        The file system refused (the message names the path and why), or ``write`` produced
        an empty file.
    """
    path = Path(path)
    with _replacing(path) as tmp:
        write(tmp)
        if tmp.stat().st_size == 0:
            raise OutputError(f"cannot write {path}: the writer produced an empty file")
        with open(tmp, "rb+") as handle:
            os.fsync(handle.fileno())
    return path


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns ``path`` (see :func:`atomic_save`)."""

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as handle:
            handle.write(data)
            handle.flush()

    if not data:
        # An empty output is legitimate here (atomic_save refuses empty files from writers):
        # the new temporary file is already empty.
        path = Path(path)
        with _replacing(path):
            pass
        return path
    return atomic_save(path, write)


def atomic_write_text(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically; returns ``path``."""
    return atomic_write_bytes(path, text.encode(encoding))


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w", *, encoding: str | None = "utf-8",
                newline: str | None = None) -> Iterator[IO]:
    """A file handle whose contents replace ``path`` only when the ``with`` block succeeds.

    ``mode`` is ``"w"`` (text) or ``"wb"`` (binary).
    """
    if mode not in ("w", "wb"):
        raise InvalidInputError(f"atomic_open mode must be 'w' or 'wb', got {mode!r}")
    kwargs = {} if mode == "wb" else {"encoding": encoding, "newline": newline}
    with _replacing(Path(path)) as tmp, open(tmp, mode, **kwargs) as handle:  # type: ignore[call-overload]
        yield handle
        handle.flush()
        os.fsync(handle.fileno())


def foreign_entries(path: str | os.PathLike, owned: Collection[str]) -> list[str]:
    """The names in the folder ``path`` that are not in ``owned``, sorted.

    ``owned`` lists the names a writer puts in its output folder; anything else was put there
    by someone else. Empty when ``path`` is not a folder.
    """
    path = Path(path)
    try:
        return sorted(entry.name for entry in path.iterdir() if entry.name not in owned)
    except (FileNotFoundError, NotADirectoryError):
        return []
    except OSError as error:
        raise output_error(path, error, "read") from None


def refuse_foreign_entries(path: str | os.PathLike, owned: Collection[str], what: str) -> None:
    """Refuse to replace the folder ``path`` when it holds entries ``what`` did not write.

    Replacing a folder deletes the old one whole; a file or folder a person (or another
    command) put inside it would go with it. So a folder is replaced only while it holds
    nothing but ``owned`` names.

    Raises
    ------
    InvalidInputError
        ``path`` holds other entries (the message lists up to ten of them).
    """
    foreign = foreign_entries(path, owned)
    if foreign:
        shown = ", ".join(foreign[:10]) + (f" and {len(foreign) - 10} more" if len(foreign) > 10 else "")
        raise InvalidInputError(
            f"{path} holds {shown}, which {what} did not write; it replaces only a folder of its "
            "own outputs, so nothing was changed: move them out or choose another folder"
        )


@contextlib.contextmanager
def atomic_directory(path: str | os.PathLike, *, replace: bool = False,
                     owned: Collection[str] | None = None, what: str = "this command") -> Iterator[Path]:
    """A temporary folder whose contents become ``path`` when the ``with`` block succeeds.

    When ``path`` does not exist (or is an empty folder), the whole folder appears at once.
    When it exists, ``replace=True`` swaps the whole folder; ``replace=False`` moves each new
    file over the old one (every file is replaced atomically; files the block did not write are
    kept). On an exception nothing of the new folder remains.

    ``owned`` (with ``replace=True``) names every entry the writer may put in ``path``: an
    existing folder holding anything else is not replaced (:func:`refuse_foreign_entries`,
    checked again just before the swap, with ``what`` naming the writer in the message).
    """
    path = Path(path)
    if replace and owned is not None:
        refuse_foreign_entries(path, owned, what)
    _ensure_parent(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f"cannot write {path}: the path is a file, not a folder")
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.partial-", dir=path.parent))
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)  # mkdtemp makes it private; the output is not
    except OSError as error:
        raise output_error(path, error, "create a folder next to") from None
    try:
        yield tmp
        _fsync_dir(tmp)
        if path.is_dir() and any(path.iterdir()):
            if replace:
                if owned is not None:
                    refuse_foreign_entries(path, owned, what)
                replace_directory(tmp, path)
            else:
                for item in sorted(tmp.iterdir()):
                    target = path / item.name
                    if target.is_dir() and not item.is_dir():
                        raise OutputError(f"cannot write {target}: the path is a folder, not a file")
                    if item.is_dir() and target.exists():
                        shutil.rmtree(target) if target.is_dir() else target.unlink()
                    os.replace(item, target)
        else:
            if path.is_dir():
                path.rmdir()
            os.rename(tmp, path)
        _fsync_dir(path.parent)
    except OSError as error:
        if isinstance(error, OutputError):
            raise
        raise output_error(path, error) from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _exchange(a: Path, b: Path) -> bool:
    """Swap two existing paths in one atomic step (Linux ``renameat2(RENAME_EXCHANGE)``).

    False where the system cannot, and nothing was changed.
    """
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.EINVAL, errno.ENOSYS, errno.EPERM):  # file system or kernel without it
        return False
    raise OSError(code, os.strerror(code), str(b))


def replace_directory(new: Path, target: Path) -> None:
    """Put the folder ``new`` in the place of the existing folder ``target`` and delete the old one.

    Atomic on Linux (an exchange): a crash leaves the old folder or the new one, never none.
    Elsewhere two renames; a crash between them leaves the old folder as ``.NAME.old-*/NAME``,
    which :func:`recover_directory` puts back.
    """
    if _exchange(new, target):
        shutil.rmtree(new, ignore_errors=True)  # holds the old contents now
        return
    old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
    os.rename(target, old / target.name)
    os.rename(new, target)
    shutil.rmtree(old, ignore_errors=True)


def recover_directory(target: str | os.PathLike) -> None:
    """Undo what a writer killed during :func:`replace_directory` or :func:`atomic_directory` left.

    Put an old folder back when the target is missing, and delete the temporaries. Call
    it only while holding :func:`output_lock` on ``target``.
    """
    target = Path(target)
    for old in sorted(target.parent.glob(f".{target.name}.old-*")):
        kept = old / target.name
        if not target.exists() and kept.is_dir():
            os.rename(kept, target)
        shutil.rmtree(old, ignore_errors=True)
    for partial in target.parent.glob(f".{target.name}.partial-*"):
        shutil.rmtree(partial, ignore_errors=True) if partial.is_dir() else partial.unlink(missing_ok=True)


def _lock_path(path: Path) -> Path:
    return path.parent / f".{path.name}.lock"


_HELD: dict[Path, int] = {}
"""Locks this process holds, with their nesting depth (a command and its writer may both ask)."""


@contextlib.contextmanager
def output_lock(path: str | os.PathLike) -> Iterator[Path]:
    """Hold an exclusive lock on the output ``path`` for the ``with`` block.

    The lock is ``flock`` on a hidden sibling file ``.NAME.lock``: the kernel releases it when
    the holder exits, even after ``kill -9``, so a stale lock never blocks a later run. A second
    process asking for the same output fails at once.

    Raises
    ------
    OutputError
        Another process holds the lock, or the lock file cannot be created.
    """
    path = Path(path)
    _ensure_parent(path)
    lock = _lock_path(path)
    key = lock.absolute()
    if key in _HELD:
        _HELD[key] += 1
        try:
            yield lock
        finally:
            _HELD[key] -= 1
        return
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: no advisory locks; atomic renames remain
        yield lock
        return
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError as error:
            raise output_error(lock, error, "create the lock file") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise OutputError(f"{path} is being written by another process (lock {lock}); "
                              "wait for it to finish or choose another output") from None
        except OSError as error:
            os.close(fd)
            raise output_error(lock, error, "lock") from None
        # The holder before us may have removed the lock file after we opened it: then our lock
        # is on an orphan inode and a third process could lock a new file; start again.
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(lock))
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    _HELD[key] = 1
    try:
        yield lock
    finally:
        del _HELD[key]
        with contextlib.suppress(OSError):
            lock.unlink()
        os.close(fd)


def _check_existing(path: Path, *, overwrite: bool, kind: str, flag: str) -> None:
    hint = f"pass --overwrite to replace it, or choose another {flag}"
    if kind == "dir" and path.exists() and not path.is_dir():
        raise InvalidInputError(f"{flag} {path} is a file; it must be a folder (or not exist yet)")
    if kind == "file" and path.is_dir():
        raise InvalidInputError(f"{flag} {path} is a folder; it must be a file name")
    if path.exists() and not overwrite:
        if kind == "file":
            raise InvalidInputError(f"{flag} {path} exists; {hint}")
        if any(path.iterdir()):
            raise InvalidInputError(f"{flag} {path} exists and is not empty; {hint}")


def check_output(path: str | os.PathLike, *, overwrite: bool, kind: str = "file",
                 flag: str = "--out") -> Path:
    """The command line's overwrite policy, checked before any work starts.

    An output that exists is refused unless ``overwrite`` (an empty folder does not count). The
    path must be of the right ``kind`` (``"file"`` or ``"dir"``), and its nearest existing
    parent must be a writable folder.

    Raises
    ------
    InvalidInputError
        The output exists (and not ``overwrite``), or it is of the wrong kind.
    OutputError
        The folder it would go into cannot be written (read-only, a file, path too long).
    """
    if kind not in ("file", "dir"):
        raise InvalidInputError(f"kind must be 'file' or 'dir', got {kind!r}")
    path = Path(path)
    try:
        max_name = os.pathconf(path.parent if path.parent.is_dir() else ".", "PC_NAME_MAX")
    except (OSError, ValueError):
        max_name = 255
    for part in path.parts:
        if len(os.fsencode(part)) > max_name:
            raise OutputError(f"cannot write {path}: path too long (a name longer than {max_name} bytes)")
    try:
        _check_existing(path, overwrite=overwrite, kind=kind, flag=flag)
    except OSError as error:
        if isinstance(error, OutputError):
            raise
        raise output_error(path, error) from None
    parent = path.parent.absolute()
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise OutputError(f"cannot write {path}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        try:
            read_only = bool(os.statvfs(parent).f_flag & os.ST_RDONLY)
        except OSError:
            read_only = False
        reason = "read-only file system" if read_only else "permission denied"
        raise OutputError(f"cannot write {path}: {reason} ({parent})")
    return path
