"""``python -m preempt_cli``: the ``preempt`` command."""

import sys

from preempt_cli import main

sys.exit(main())
