"""``python -m warpwater`` runs the ``warpwater`` command."""

import sys

from .cli.main import main

sys.exit(main())
