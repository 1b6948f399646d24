"""``python -m flexarm_pin.cli``: the ``flexarm`` command."""

import sys

from flexarm_pin.cli import main

sys.exit(main())
