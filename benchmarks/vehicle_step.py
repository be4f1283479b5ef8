"""Per-call cost of the NumPy plant step and the CasADi linearisation.

Run: ``python benchmarks/vehicle_step.py [--calls N]`` (same as ``preempt bench vehicle``).
"""

from __future__ import annotations

import sys

from planner.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "vehicle", *sys.argv[1:]]))
