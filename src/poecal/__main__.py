"""``python -m poecal ...`` runs the command-line interface."""

import sys

from poecal.cli.main import main

sys.exit(main())
