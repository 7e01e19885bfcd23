"""``poecal``: the command-line entry point.

Exit status: 0 on success, 2 on bad input or a request that cannot be carried
out (one line ``poecal: error: <file>: <row/field>: <problem>`` on stderr),
130 when interrupted (Ctrl-C), 1 on an internal error (a bug: please report it;
set ``POECAL_TRACEBACK=1`` to see the traceback).
"""

from __future__ import annotations

import argparse
import os
import sys
import traceback

import poecal
from poecal.cli import (
    analyze,
    calibrate,
    compensate,
    convert,
    demo,
    fk,
    join,
    plan,
    simulate,
    validate,
)
from poecal.cli.arguments import add_common
from poecal.errors import PoecalError

__all__ = ["main", "build_parser", "COMMANDS"]

COMMANDS = (demo, simulate, calibrate, validate, analyze, plan, compensate, convert, fk, join)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="poecal",
        description="Kinematic calibration of serial robot arms with the product-of-exponentials "
                    "formula (Okamura & Park). Lengths in metres and angles in radians unless an "
                    "option name says otherwise (--noise-um, --perturb-deg).",
        epilog="Run 'poecal COMMAND --help' for the options of a command. Built-in robots are "
               f"named builtin:NAME ({', '.join(poecal.robots.names())}).",
    )
    parser.add_argument("--version", action="version", version=f"poecal {poecal.__version__}")
    parser.add_argument("-q", "--quiet", action="store_true",
                        help="print nothing but warnings and errors; no progress bar")
    common = argparse.ArgumentParser(add_help=False)
    add_common(common)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands")
    sub.required = True
    for mod in COMMANDS:
        mod.register(sub, common)
    return parser


def _error(message: str) -> None:
    print(f"poecal: error: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """Run ``poecal`` with ``argv`` (default ``sys.argv[1:]``); returns the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # --help, --version (0) or a usage error (2)
        return int(e.code or 0)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        _error("interrupted; no output was written")
        return 130
    except PoecalError as e:
        _error(str(e))
        return 2
    except OSError as e:
        where = f"{e.filename}: " if e.filename else ""
        _error(f"{where}{e.strerror or e}")
        return 2
    except Exception as e:  # a bug, not bad input
        if os.environ.get("POECAL_TRACEBACK"):
            traceback.print_exc()
        _error(f"internal error ({type(e).__name__}: {e}); please report it "
               "(set POECAL_TRACEBACK=1 for the traceback)")
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
