"""MPC cycle time per QP backend against the IPOPT NMPC and a setup-every-cycle OSQP.

Run: ``python benchmarks/solver_timing.py [--horizons 25 50 100 200] [--steps 200] [--out DIR]``
(same as ``preempt bench solver``); writes ``DIR/solver_timing.csv`` and ``DIR/solver_timing.png``.
"""

from __future__ import annotations

import sys

from planner.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "solver", *sys.argv[1:]]))
