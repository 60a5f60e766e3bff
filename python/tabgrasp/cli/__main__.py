"""``python -m tabgrasp.cli``: the ``tabgrasp`` command."""

import sys

from . import main

sys.exit(main())
