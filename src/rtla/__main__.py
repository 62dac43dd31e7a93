"""``python -m rtla`` runs the command line."""

import sys

from rtla.cli import main

sys.exit(main())
