"""``python -m marl.app``: the ``marl`` command."""

import sys

from marl.app.cli import main

sys.exit(main())
