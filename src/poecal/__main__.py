"""``python -m poecal ...`` runs the command-line interface (through :mod:`poecal_cli`,
which handles Ctrl-C and SIGTERM from the first import on: ``import poecal``, which
ran before this module, imported nothing heavy)."""

import sys

import poecal_cli

sys.exit(poecal_cli.main())
