"""Leave-one-driver-out evaluation of the learned envelopes against the per-bin baseline.

Run: ``python benchmarks/envelope_eval.py [--data DIR] [--k-sigma K] [--folds N]``
(same as ``preempt bench envelope-eval``).
"""

from __future__ import annotations

import sys

from planner.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "envelope-eval", *sys.argv[1:]]))
