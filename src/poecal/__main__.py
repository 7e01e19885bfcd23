"""``python -m poecal ...`` runs the command-line interface (through :mod:`poecal_cli`,
which handles Ctrl-C and SIGTERM from the first import on)."""

import sys

import poecal_cli

sys.exit(poecal_cli.main())
