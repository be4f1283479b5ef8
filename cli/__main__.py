"""``python -m cli``: the ``preempt`` command."""

import sys

from cli import main

sys.exit(main())
