"""Compiled CasADi functions, built once per machine and shared by every process.

The MPC's functions (QP assembly, consistency and speed checks, corridor look-up) are CasADi
graphs that run fastest as C compiled for the host. Compiling them takes seconds per function;
this module does it once and keeps the shared objects in the user's cache folder, so a new
process loads them in milliseconds.

An entry is keyed by everything that changes the machine code: the CasADi version, the SHA-256
of the generated C source, the compiler (resolved path and ``--version``), the flags and, for
``-march=native``, the host's instruction set (the CPU flags of ``/proc/cpuinfo``, or what
the compiler itself resolves ``-march=native`` to). Its folder holds ``function.so`` and
``entry.json`` (the key's parts and the shared object's SHA-256). An entry is loaded with
:func:`casadi.external` only when its metadata match and its checksum holds; otherwise (a
torn, truncated or foreign entry, or one that fails to load) it is rebuilt.

Building is safe with any number of processes at once: each builds in a private folder under
the cache's own ``tmp/`` (the generated C, the compiler's temporaries and the shared object),
then renames the finished folder into place; the loser of the race loads the winner's entry.
Nothing goes into the system temp folder, the private folder is removed in ``finally``, and the
folders of builders that died (``kill -9``: the pid is gone, or the folder is older than
:attr:`CacheSettings.stale_after_s`) are removed by the next process that uses the cache, as
are the old files earlier versions left in the system temp folder's ``preempt-jit/``. The
cache keeps under :attr:`CacheSettings.max_bytes`, evicting the least recently used entries.

The folder is ``platformdirs.user_cache_dir("preemptive-planner")/compiled``
(``~/.cache/preemptive-planner/compiled`` on Linux), or ``$PREEMPT_CACHE_DIR`` when set.
``$PREEMPT_COMPILER`` names the C compiler (``none`` disables compiling); without it ``gcc``,
then ``cc``, is taken from the ``PATH``. Without a compiler the interpreted CasADi functions
are used (same results, slower) and one warning per process says how to install one.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import math
import os
import re
import shutil
import subprocess
import tempfile
import time
import warnings
import zipfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from preempt_base import InvalidInputError, OutputError
from preempt_base.scratch import process_alive

__all__ = [
    "CACHE_DIR_ENV",
    "COMPILER_ENV",
    "CacheEntry",
    "CacheInfo",
    "CacheSettings",
    "CompiledCache",
    "Compiler",
    "compiled_function",
    "default_cache",
    "find_compiler",
]

CACHE_DIR_ENV = "PREEMPT_CACHE_DIR"
"""Environment variable that overrides the cache folder."""
COMPILER_ENV = "PREEMPT_COMPILER"
"""Environment variable naming the C compiler; ``none`` (or empty) disables compiling."""
INSTALL_HINT = ("install a C compiler (Debian/Ubuntu: apt-get install gcc; Fedora: dnf install gcc; "
                "macOS: xcode-select --install) or set PREEMPT_COMPILER")
"""What the no-compiler warning tells the user to do."""

_LAYOUT = "v1"  # the entry format; a new format gets a new folder, the old one is cleared by `clear`
_LIBRARY, _METADATA = "function.so", "entry.json"
_BUILD_PREFIX = "build-"


def _default_directory() -> Path:
    override = os.environ.get(CACHE_DIR_ENV)
    if override:
        return Path(override).expanduser()
    import platformdirs  # imported here: only the cache's location needs it

    return Path(platformdirs.user_cache_dir("preemptive-planner")) / "compiled"


@dataclass(frozen=True)
class CacheSettings:
    """Where the compiled functions live and how they are built."""

    directory: Path = field(default_factory=_default_directory)
    """The cache folder (created on first use)."""
    max_bytes: int = 256 * 1024 * 1024
    """Size cap of all entries [bytes]; the least recently used are evicted above it."""
    stale_after_s: float = 1800.0
    """A build folder older than this [s] is removed even if its pid is alive (pid reuse)."""
    flag_sets: tuple[tuple[str, ...], ...] = (("-O3", "-march=native"), ("-O2",))
    """Compiler flags, tried in order (a compiler that rejects the first gets the next).

    -O3 with the host's instruction set took the QP assembly from 19.5 to 16.6 us against
    -O2 (N = 50)."""
    compile_timeout_s: float = 600.0
    """Longest a single compilation may take [s] before it counts as failed."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "directory", Path(self.directory))
        if not isinstance(self.max_bytes, int) or self.max_bytes <= 0:
            raise InvalidInputError(
                f"max_bytes must be a positive integer number of bytes, got {self.max_bytes!r}")
        for name in ("stale_after_s", "compile_timeout_s"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not value > 0:
                raise InvalidInputError(f"{name} must be a positive number of seconds, got {value!r}")
        if not self.flag_sets or not all(isinstance(f, tuple) and all(isinstance(x, str) for x in f)
                                         for f in self.flag_sets):
            raise InvalidInputError("flag_sets must be a non-empty tuple of tuples of compiler flags, "
                                    f"got {self.flag_sets!r}")


@dataclass(frozen=True)
class CacheEntry:
    """One compiled function in the cache (a line of ``preempt cache info``)."""

    name: str
    """The function's name (the MPC's functions carry their horizon in it)."""
    entry_id: str
    """The entry's folder name: 40 hex digits of the SHA-256 of its key (CasADi version,
    generated source, compiler, flags, instruction set), so entries of one name differ in one
    of those."""
    size_bytes: int
    """Size of the entry's files [bytes]."""
    built_unix_s: float
    """When it was built [s since the epoch]; NaN when its metadata does not say."""
    last_used_unix_s: float
    """When a process last loaded or built it [s since the epoch]: the size cap drops the
    least recently used first."""
    casadi: str
    """The CasADi version that generated its code ("" when its metadata does not say)."""


@dataclass(frozen=True)
class CacheInfo:
    """What the cache holds (``preempt cache info``)."""

    directory: str
    """The cache folder."""
    entries: int
    """Number of complete entries."""
    total_bytes: int
    """Size of all entries [bytes]."""
    max_bytes: int
    """The size cap [bytes]."""
    compiler: str | None
    """The compiler used (path and version), or None when none is available."""
    builds_in_progress: int
    """Private build folders present (running builders, or dead ones not yet cleaned)."""
    names: tuple[str, ...]
    """The functions' names, one per entry, sorted."""
    entry_list: tuple[CacheEntry, ...] = ()
    """Every entry, the most recently used first."""


@dataclass(frozen=True)
class Compiler:
    """A C compiler found on this machine."""

    path: str
    """Resolved path of the executable."""
    version: str
    """First line of ``--version``."""


@functools.cache
def _probe_compiler(command: str) -> Compiler | None:
    path = shutil.which(command)
    if path is None:
        return None
    try:
        out = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=30, check=True)
    except (OSError, subprocess.SubprocessError):
        return None
    return Compiler(os.path.realpath(path), out.stdout.splitlines()[0].strip() if out.stdout else "")


def find_compiler() -> Compiler | None:
    """The C compiler to use: ``$PREEMPT_COMPILER``, else ``gcc`` or ``cc`` on the PATH; None if none."""
    requested = os.environ.get(COMPILER_ENV)
    if requested is not None:
        return None if requested.strip().lower() in ("", "none") else _probe_compiler(requested.strip())
    for command in ("gcc", "cc"):
        found = _probe_compiler(command)
        if found is not None:
            return found
    return None


@functools.cache
def _cpu_fingerprint() -> str:
    """The machine and the CPU's instruction-set flags (``/proc/cpuinfo``), hashed."""
    import platform

    flags = ""
    with contextlib.suppress(OSError):
        found = re.search(r"^(flags|Features)\s*:(.*)$", Path("/proc/cpuinfo").read_text(), re.MULTILINE)
        flags = " ".join(sorted(found.group(2).split())) if found else ""
    return hashlib.sha256(f"{platform.machine()} {flags}".encode()).hexdigest()


@functools.cache
def _instruction_set(compiler_path: str) -> str:
    """A fingerprint of what ``-march=native`` means on this host.

    The compiler's own resolution (``-Q --help=target``) is exact; where it cannot tell
    (another compiler), the CPU flags are used.
    """
    try:
        out = subprocess.run([compiler_path, "-march=native", "-Q", "--help=target"], capture_output=True,
                             text=True, timeout=30, check=True)
        if out.stdout.strip():
            return hashlib.sha256(out.stdout.encode()).hexdigest()
    except (OSError, subprocess.SubprocessError):
        pass
    return _cpu_fingerprint()


def _folder_bytes(path: Path) -> int:
    total = 0
    with contextlib.suppress(OSError):
        for child in path.iterdir():
            with contextlib.suppress(OSError):
                total += child.stat().st_size
    return total


class CompiledCache:
    """The per-machine cache of compiled CasADi functions (see the module docstring).

    Parameters
    ----------
    settings
        Folder, size cap and build settings; the defaults if None.
    """

    def __init__(self, settings: CacheSettings | None = None) -> None:
        self.settings = settings if settings is not None else CacheSettings()
        self._cleaned = False
        self.last_error = ""
        """The compiler's message of the last failed build ("" if none failed)."""

    @property
    def _root(self) -> Path:
        return self.settings.directory / _LAYOUT

    @property
    def _tmp(self) -> Path:
        return self.settings.directory / "tmp"

    # Public ----------------------------------------------------------------------------------
    def function(self, function: ca.Function) -> ca.Function | None:
        """The compiled version of ``function`` (same name, inputs and outputs), or None.

        None when no compiler is available or every flag set failed to compile; the caller
        keeps the interpreted function (:func:`compiled_function` does, with the warning).

        Raises
        ------
        OutputError
            The cache folder cannot be created or written.
        """
        compiler = find_compiler()
        if compiler is None:
            return None
        self._prepare()
        name = function.name()
        generator = ca.CodeGenerator(f"{name}.c")
        generator.add(function)
        source = generator.dump()
        source_hash = hashlib.sha256(source.encode()).hexdigest()
        for flags in self.settings.flag_sets:
            key = self._key(name, source_hash, compiler, flags)
            entry = self._root / hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:40]
            loaded = self._load(entry, key)
            if loaded is None and self._build(entry, key, source, compiler, flags):
                loaded = self._load(entry, key)
            if loaded is not None:
                return loaded
        return None

    def array(self, name: str, key: Mapping[str, object], compute: Callable[[], np.ndarray]) -> np.ndarray:
        """A precomputed array of this machine: loaded if stored under ``key``, else computed and stored.

        For tables that are slow to compute at start-up (the MPC's terminal weights: one
        Riccati equation per speed). The key is completed with the NumPy and SciPy versions
        and the CPU (LAPACK's kernels differ between CPUs in the last bits), so the loaded
        array is bit for bit what ``compute`` gives on this machine. A file that does not
        load or holds another key is replaced; a cache that cannot be written only costs the
        computation.
        """
        import scipy

        full = {"name": name, "key": dict(key), "numpy": np.__version__, "scipy": scipy.__version__,
                "cpu": _cpu_fingerprint(), "layout": _LAYOUT}
        text = json.dumps(full, sort_keys=True, default=repr)
        digest = hashlib.sha256(text.encode()).hexdigest()[:40]
        path = self.settings.directory / f"arrays-{_LAYOUT}" / f"{digest}.npz"
        try:
            with np.load(path, allow_pickle=False) as stored:
                if str(stored["key"]) == text:
                    values = np.array(stored["values"])
                    with contextlib.suppress(OSError):
                        os.utime(path)
                    return values
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
            pass  # absent, torn or foreign: computed again below
        values = np.asarray(compute())
        with contextlib.suppress(OSError):
            self._prepare()
            path.parent.mkdir(parents=True, exist_ok=True)
            self._tmp.mkdir(parents=True, exist_ok=True)
            fd, tmp_name = tempfile.mkstemp(prefix=f"{_BUILD_PREFIX}{os.getpid()}-", suffix=".npz",
                                            dir=self._tmp)
            try:
                with os.fdopen(fd, "wb") as handle:
                    np.savez(handle, key=np.array(text), values=values)
                os.replace(tmp_name, path)
            finally:
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(tmp_name)
        return values

    def info(self) -> CacheInfo:
        """What the cache holds now."""
        listed = [self._entry(entry) for entry in self._entries()]
        listed.sort(key=lambda e: (-(0.0 if math.isnan(e.last_used_unix_s) else e.last_used_unix_s),
                                   e.name, e.entry_id))
        compiler = find_compiler()
        builds = len(list(self._tmp.glob(f"{_BUILD_PREFIX}*"))) if self._tmp.is_dir() else 0
        return CacheInfo(str(self.settings.directory), len(listed), sum(e.size_bytes for e in listed),
                         self.settings.max_bytes,
                         None if compiler is None else f"{compiler.path} ({compiler.version})",
                         builds, tuple(sorted(e.name for e in listed)), tuple(listed))

    def _entry(self, entry: Path) -> CacheEntry:
        """What ``info`` says of one entry; a field its metadata lacks reads "?", "" or NaN."""
        meta = self._metadata(entry) or {}
        key = meta.get("key")
        casadi = key.get("casadi", "") if isinstance(key, dict) else ""
        built = meta.get("built_unix_s")
        try:
            last_used = (entry / _METADATA).stat().st_mtime  # touched on every load (_load)
        except OSError:
            last_used = math.nan
        return CacheEntry(str(meta.get("name", "?")), entry.name, _folder_bytes(entry),
                          float(built) if isinstance(built, int | float) else math.nan,
                          last_used, str(casadi))

    def clear(self) -> int:
        """Remove every entry, stored array and stale build folder; returns how many entries and arrays.

        A process that has a removed entry loaded keeps using it (the mapping outlives the file).
        """
        removed = 0
        if self.settings.directory.is_dir():
            for layout in self.settings.directory.iterdir():
                if layout.name == "tmp" or not layout.is_dir():
                    continue
                for entry in list(layout.iterdir()):
                    if entry.is_dir():
                        self._discard(entry)
                    else:
                        with contextlib.suppress(OSError):
                            entry.unlink()
                    removed += 1
                with contextlib.suppress(OSError):
                    layout.rmdir()
        self._clean_stale_builds()
        return removed

    # Key and metadata ------------------------------------------------------------------------
    @staticmethod
    def _key(name: str, source_hash: str, compiler: Compiler, flags: tuple[str, ...]) -> dict[str, object]:
        return {"name": name, "casadi": ca.CasadiMeta.version(), "source_sha256": source_hash,
                "compiler": compiler.path, "compiler_version": compiler.version, "flags": list(flags),
                "instruction_set": _instruction_set(compiler.path) if "-march=native" in flags else "",
                "layout": _LAYOUT}

    @staticmethod
    def _metadata(entry: Path) -> dict[str, object] | None:
        try:
            meta = json.loads((entry / _METADATA).read_text())
        except (OSError, ValueError):
            return None
        return meta if isinstance(meta, dict) else None

    def _entries(self) -> list[Path]:
        if not self._root.is_dir():
            return []
        return [e for e in self._root.iterdir() if e.is_dir() and (e / _METADATA).is_file()]

    # Load and build --------------------------------------------------------------------------
    def _load(self, entry: Path, key: dict[str, object]) -> ca.Function | None:
        """The entry's function if its metadata and checksum hold and it loads; else None.

        A present but bad entry is discarded, so the caller rebuilds it.
        """
        if not entry.is_dir():
            return None
        meta = self._metadata(entry)
        library = entry / _LIBRARY
        try:
            valid = (meta is not None and meta.get("key") == key
                     and meta.get("sha256") == hashlib.sha256(library.read_bytes()).hexdigest())
        except OSError:
            valid = False
        if valid:
            try:
                loaded = ca.external(str(key["name"]), str(library))
            except RuntimeError:
                loaded = None
            if loaded is not None:
                with contextlib.suppress(OSError):
                    os.utime(entry / _METADATA)  # last use, for the LRU eviction
                return loaded
        self._discard(entry)
        return None

    def _build(self, entry: Path, key: dict[str, object], source: str, compiler: Compiler,
               flags: tuple[str, ...]) -> bool:
        """Compile ``source`` into ``entry``; True when ``entry`` holds a build (ours or a rival's)."""
        try:
            self._tmp.mkdir(parents=True, exist_ok=True)
            self._root.mkdir(parents=True, exist_ok=True)
            build = Path(tempfile.mkdtemp(prefix=f"{_BUILD_PREFIX}{os.getpid()}-", dir=self._tmp))
        except OSError as error:
            raise OutputError(f"cannot write the compiled-code cache {self.settings.directory}: "
                              f"{error.strerror or error}") from None
        try:
            c_file, library = build / f"{key['name']}.c", build / _LIBRARY
            c_file.write_text(source)
            # The compiler's own temporaries go into the private folder too (TMPDIR), so a
            # killed build leaves nothing in the system temp folder; -pipe avoids most of them.
            env = dict(os.environ, TMPDIR=str(build), TMP=str(build), TEMP=str(build))
            command = [compiler.path, "-fPIC", "-shared", "-pipe", *flags, str(c_file), "-o", str(library),
                       "-lm"]
            try:
                subprocess.run(command, capture_output=True, timeout=self.settings.compile_timeout_s,
                               check=True, env=env, cwd=build)
            except (OSError, subprocess.SubprocessError) as error:
                stderr = getattr(error, "stderr", None)
                text = stderr.decode(errors="replace") if isinstance(stderr, bytes) else ""
                self.last_error = text.strip() or str(error)
                return False
            c_file.unlink()
            data = library.read_bytes()
            meta = {"key": key, "name": key["name"], "sha256": hashlib.sha256(data).hexdigest(),
                    "bytes": len(data), "built_unix_s": time.time()}
            (build / _METADATA).write_text(json.dumps(meta, indent=1, sort_keys=True))
            try:
                os.rename(build, entry)  # atomic; fails if a rival's entry is already there
            except OSError:
                return entry.is_dir()
            self._evict()
            return True
        finally:
            shutil.rmtree(build, ignore_errors=True)

    def _discard(self, entry: Path) -> None:
        """Remove an entry: renamed into tmp/ first, so no loader ever sees half of it."""
        with contextlib.suppress(OSError):
            self._tmp.mkdir(parents=True, exist_ok=True)
            trash = Path(tempfile.mkdtemp(prefix=f"{_BUILD_PREFIX}{os.getpid()}-discard-", dir=self._tmp))
            os.rename(entry, trash / "entry")
            shutil.rmtree(trash, ignore_errors=True)

    def _evict(self) -> None:
        """Drop the least recently used entries while the cache is above its cap."""
        entries = self._entries()
        sizes = {e: _folder_bytes(e) for e in entries}
        total = sum(sizes.values())
        if total <= self.settings.max_bytes:
            return

        def last_use(entry: Path) -> float:
            try:
                return (entry / _METADATA).stat().st_mtime
            except OSError:
                return 0.0

        for entry in sorted(entries, key=last_use):
            if total <= self.settings.max_bytes:
                break
            self._discard(entry)
            total -= sizes[entry]

    # Stale builds ----------------------------------------------------------------------------
    def _prepare(self) -> None:
        if not self._cleaned:
            self._cleaned = True
            self._clean_stale_builds()
            self._clean_legacy_folder()

    def _clean_legacy_folder(self) -> None:
        """Empty the system temp folder's ``preempt-jit/`` that earlier versions filled.

        They compiled there in every process and never removed the files. Only files older
        than :attr:`CacheSettings.stale_after_s` go (a process of an earlier version may still
        be compiling there; one that loaded a shared object keeps its mapping).
        """
        legacy = Path(tempfile.gettempdir()) / "preempt-jit"
        if not legacy.is_dir():
            return
        now = time.time()
        with contextlib.suppress(OSError):
            for child in legacy.iterdir():
                with contextlib.suppress(OSError):
                    if now - child.stat().st_mtime > self.settings.stale_after_s:
                        child.unlink()
            legacy.rmdir()  # only when it is empty

    def _clean_stale_builds(self) -> None:
        """Remove build folders of dead builders, or older than :attr:`CacheSettings.stale_after_s`."""
        if not self._tmp.is_dir():
            return
        now = time.time()
        for child in self._tmp.iterdir():
            match = re.match(rf"{_BUILD_PREFIX}(\d+)-", child.name)
            try:
                age_s = now - child.stat().st_mtime
            except OSError:
                continue
            dead = match is None or not process_alive(int(match.group(1)))
            if dead or age_s > self.settings.stale_after_s:
                if child.is_dir():
                    shutil.rmtree(child, ignore_errors=True)
                else:
                    with contextlib.suppress(OSError):
                        child.unlink()


_CACHES: dict[Path, CompiledCache] = {}
_WARNED = False


def default_cache() -> CompiledCache:
    """The cache at the default folder (``$PREEMPT_CACHE_DIR`` read on every call)."""
    directory = _default_directory()
    if directory not in _CACHES:
        _CACHES[directory] = CompiledCache(CacheSettings(directory=directory))
    return _CACHES[directory]


def compiled_function(function: ca.Function) -> ca.Function:
    """``function`` compiled through :func:`default_cache`, or itself when that is not possible.

    Without a compiler, when compiling fails or when the cache folder cannot be written, the
    interpreted function is returned, with one warning per process that names the reason and
    what to do.
    """
    global _WARNED
    cache = default_cache()
    unwritable = None
    try:
        compiled = cache.function(function)
    except OutputError as error:  # a read-only home folder must not stop the planner
        compiled, unwritable = None, error
    if compiled is not None:
        return compiled
    if not _WARNED:
        _WARNED = True
        found = find_compiler()
        if unwritable is not None:
            reason = f"{unwritable} (set {CACHE_DIR_ENV} to a writable folder)"
        elif found is None:
            reason = "no C compiler found"
        else:
            last = cache.last_error.splitlines()[-1] if cache.last_error else "no message"
            reason = f"compiling with {found.path} failed ({last})"
        warnings.warn(f"{reason}: the MPC runs its CasADi functions interpreted (same results, several "
                      f"times slower); {INSTALL_HINT}", RuntimeWarning, stacklevel=3)
    return function
