"""``python -m cli``: the ``seeing-eye`` command."""

import sys

from cli import main

sys.exit(main())
