"""Wall-clock time of the full simulated study (24 drivers x 8 scenarios) plus the analysis.

Run: ``python benchmarks/study_timing.py [--drivers N] [--seed N]`` (same as ``preempt bench study``).
"""

from __future__ import annotations

import sys

from planner.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "study", *sys.argv[1:]]))
