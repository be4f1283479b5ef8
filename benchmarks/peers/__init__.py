"""The field's planner and criticality judge, run in their own environment beside the project.

CommonRoad's sampling-based reactive planner (``commonroad-reactive-planner``, package
``commonroad_rp``) and its criticality measures (``commonroad-crime``) need commonroad-clcs,
which pins ``osqp~=0.6``, while the project needs OSQP 1.x: they live in a separate virtual
environment (:mod:`benchmarks.peers.environment`, made by ``preempt peers install``) and are run
there as scripts in a subprocess (:mod:`benchmarks.peers.runner`), exchanging only CommonRoad XML
and JSON files through a scratch folder. The scripts in ``scripts/`` are package data, never
imported by the project.
"""

from benchmarks.peers.environment import (
    PEERS,
    PeerEnvironment,
    default_peers_venv,
    install_hint,
    install_peers,
    peer_environment,
    requirements_path,
)
from benchmarks.peers.runner import CrimeMeasures, PeerRun, run_crime, run_peer

__all__ = ["PEERS", "CrimeMeasures", "PeerEnvironment", "PeerRun", "default_peers_venv", "install_hint",
           "install_peers", "peer_environment", "requirements_path", "run_crime", "run_peer"]
