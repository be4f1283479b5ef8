"""`preempt peers install|info`: the field's planner and CriMe in their own environment."""

from __future__ import annotations

import argparse

from preempt_cli._common import Console, add_json, add_overwrite


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``peers`` subcommand.

    Parameters
    ----------
    sub
        The top-level subparsers.
    """
    parser = sub.add_parser(
        "peers", help="install or describe the peers' environment (CommonRoad's reactive planner, CriMe)",
        description="The planners of the field and CommonRoad's criticality measures cannot share the "
                    "project's environment (commonroad-clcs pins osqp~=0.6): they live in a venv of their "
                    "own, with the exact versions of benchmarks/peers/requirements.txt, and `preempt bench "
                    "commonroad DIR --peers reactive-planner` runs them there in a subprocess.")
    actions = parser.add_subparsers(dest="target", metavar="ACTION", required=True)
    install = actions.add_parser("install", help="create the peers' venv with the pinned requirements",
                                 description="Create a venv and install commonroad-reactive-planner and "
                                             "commonroad-crime at pinned versions (a few minutes; needs the "
                                             "package index). The folder appears only when the packages "
                                             "import. An existing one is refused unless --overwrite.")
    install.add_argument("--venv", default=None,
                         help="folder of the venv (default: peers-venv in the user's data folder, or "
                              "$PREEMPT_PEERS_VENV)")
    install.add_argument("--python", default=None,
                         help="CPython 3.11 interpreter that creates the venv (default: the running one)")
    add_overwrite(install)
    add_json(install)
    install.set_defaults(handler=_install)
    info = actions.add_parser("info", help="say what is installed where")
    info.add_argument("--venv", default=None, help="folder of the venv (default: as for install)")
    add_json(info)
    info.set_defaults(handler=_info)


def _describe(environment: object) -> str:
    from benchmarks.peers.environment import PeerEnvironment, install_hint

    if not isinstance(environment, PeerEnvironment) or not environment.installed:
        venv = environment.venv if isinstance(environment, PeerEnvironment) else None
        return f"not installed: {install_hint(venv)}"
    lines = [f"peers' environment: {environment.venv}", f"python: {environment.python} "
             f"({environment.python_version})"]
    lines += [f"  {name} {version}" for name, version in sorted(environment.packages.items())]
    return "\n".join(lines)


def _install(args: argparse.Namespace) -> int:
    from benchmarks.peers.environment import install_peers

    console = Console(args)
    environment = install_peers(args.venv, python=args.python, overwrite=args.overwrite, say=console.note)
    console.say(_describe(environment))
    console.summary({"command": "peers install", **environment.summary()})
    return 0


def _info(args: argparse.Namespace) -> int:
    from benchmarks.peers.environment import peer_environment

    console = Console(args)
    environment = peer_environment(args.venv)
    console.say(_describe(environment))
    console.summary({"command": "peers info", **environment.summary()})
    return 0
