"""`preempt cache info | clear | build`: the per-machine cache of the MPC's compiled code.

``build`` compiles what ``Planner(...)`` with the default settings needs (the default vehicle's
MPC functions and its terminal-weight table), so a CI image or a container built with it starts
planning in about a second (see :mod:`planner.compiled_cache`).
"""

from __future__ import annotations

import argparse
import math
import time

from preempt_cli._common import Console, add_json


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``cache`` subcommand and its actions."""
    parser = sub.add_parser("cache", help="show, clear or fill the per-machine cache of compiled code",
                            description="The MPC's CasADi functions are compiled to C once per machine "
                                        "and kept in the user's cache folder (PREEMPT_CACHE_DIR overrides "
                                        "it). `build` fills it ahead, e.g. when building a CI image.")
    actions = parser.add_subparsers(dest="target", metavar="ACTION", required=True)
    for name, handler, text in (
            ("info", _info, "where the cache is, what it holds and the compiler used"),
            ("clear", _clear, "remove every cached entry (running processes keep theirs)"),
            ("build", _build, "compile the default planner's functions now")):
        action = actions.add_parser(name, help=text)
        add_json(action)
        action.set_defaults(handler=handler)


def build_default_functions() -> float:
    """Compile (or load) everything ``Planner(...)`` with default settings needs; returns seconds.

    The default vehicle (:class:`vehicle.VehicleParams`) and ``PlannerSettings().mpc``: the
    controller's construction builds every compiled function and the terminal-weight table.
    """
    from planner import MpcController, PlannerSettings
    from vehicle import VehicleParams

    started = time.perf_counter()
    MpcController(VehicleParams(), PlannerSettings().mpc)
    return time.perf_counter() - started


def _format_bytes(count: int) -> str:
    return f"{count / 1024 ** 2:.1f} MiB"


def _local_time(unix_s: float) -> str:
    """A time of the epoch as the machine's local date and minute, or "?" when unknown."""
    if not math.isfinite(unix_s):
        return "?"
    return time.strftime("%Y-%m-%d %H:%M", time.localtime(unix_s))


def _info(args: argparse.Namespace) -> int:
    from planner.compiled_cache import default_cache

    info = default_cache().info()
    console = Console(args)
    console.say(f"folder:    {info.directory}")
    console.say(f"entries:   {info.entries} "
                f"({_format_bytes(info.total_bytes)} of {_format_bytes(info.max_bytes)})")
    console.say(f"compiler:  {info.compiler or 'none found (the MPC runs interpreted)'}")
    if info.builds_in_progress:
        console.say(f"builds:    {info.builds_in_progress} in progress (or left by a killed process)")
    if info.entry_list:
        console.say(f"  {'last used':<17} {'built':<17} {'size':>9}  {'CasADi':<7} {'name':<22} id")
    for entry in info.entry_list:
        console.say(f"  {_local_time(entry.last_used_unix_s):<17} {_local_time(entry.built_unix_s):<17} "
                    f"{entry.size_bytes / 1024:>6.0f} kB  {entry.casadi or '?':<7} {entry.name:<22} "
                    f"{entry.entry_id[:12]}")
    console.summary({"command": "cache info", "result": info})
    return 0


def _clear(args: argparse.Namespace) -> int:
    from planner.compiled_cache import default_cache
    from preempt_base.atomic import output_error

    cache = default_cache()
    try:
        removed = cache.clear()
    except OSError as error:
        raise output_error(cache.settings.directory, error, "clear") from None
    console = Console(args)
    console.say(f"removed {removed} entries from {cache.settings.directory}")
    console.summary({"command": "cache clear", "result": {"directory": str(cache.settings.directory),
                                                          "removed": removed}})
    return 0


def _build(args: argparse.Namespace) -> int:
    from planner.compiled_cache import default_cache, find_compiler

    console = Console(args)
    cache = default_cache()
    if find_compiler() is None:
        from planner.compiled_cache import INSTALL_HINT

        console.note(f"preempt cache build: no C compiler found; nothing to build ({INSTALL_HINT})")
        console.summary({"command": "cache build", "result": {"directory": str(cache.settings.directory),
                                                              "built": False, "seconds": 0.0}})
        return 1
    seconds = build_default_functions()
    info = cache.info()
    console.say(f"default planner's functions ready in {seconds:.1f} s: {info.entries} entries "
                f"({_format_bytes(info.total_bytes)}) in {info.directory}")
    console.summary({"command": "cache build", "result": {"directory": info.directory, "built": True,
                                                          "seconds": seconds, "entries": info.entries}})
    return 0
