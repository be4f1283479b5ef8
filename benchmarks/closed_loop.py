"""Closed-loop benchmark of the four policies on identical episodes.

Run: ``python benchmarks/closed_loop.py [--episodes 500] [--out DIR] [--executor dask --address HOST:PORT]``
(same as ``preempt bench closed-loop``).
"""

from __future__ import annotations

import sys

from planner.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "closed-loop", *sys.argv[1:]]))
