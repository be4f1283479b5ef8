"""Training time on the study and the per-call time of envelope generation.

Run: ``python benchmarks/envelope_timing.py [--data DIR] [--calls N]``
(same as ``preempt bench envelope-timing``).
"""

from __future__ import annotations

import sys

from planner.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "envelope-timing", *sys.argv[1:]]))
