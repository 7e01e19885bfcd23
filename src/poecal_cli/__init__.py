"""The ``poecal`` console script and ``python -m poecal``: signals handled from the start.

This module imports nothing but ``os``, ``signal`` and ``sys``, so it runs before
numpy, scipy and poecal are imported (about half a second).  :func:`install` makes
SIGINT (Ctrl-C) and SIGTERM during that start-up print the usual one line
(``poecal: error: interrupted; no output was written``) and exit at once with
status 130 or 143 -- nothing has been opened yet, so there is nothing to clean up.
:func:`poecal.cli.main.main` then replaces these handlers with ones that raise
``KeyboardInterrupt`` / :class:`poecal.errors.Terminated`, so an interrupted run
removes what it had written; once that cleanup is done, a run stopped by a signal
flushes its streams and leaves with ``os._exit`` (130/143), skipping the interpreter's
teardown.  ``python -m poecal`` reaches :func:`main` from ``poecal/__main__.py``;
``import poecal``, which runs first, imports nothing heavy (its names are imported
on first use), and the library imports nothing of this launcher.
"""

from __future__ import annotations

import os
import signal
import sys

__all__ = ["install", "main"]

_EXITS = {signal.SIGINT: ("interrupted", 130), signal.SIGTERM: ("terminated (SIGTERM)", 143)}


def _at_startup(signum: int, frame: object) -> None:
    what, status = _EXITS.get(signum, ("stopped", 128 + signum))
    try:
        os.write(2, f"poecal: error: {what}; no output was written\n".encode())
    finally:
        os._exit(status)


def install() -> None:
    """Handle SIGINT and SIGTERM as "exit now" until the command takes over."""
    for sig in _EXITS:
        signal.signal(sig, _at_startup)


def _stdout_closed() -> bool:
    try:
        os.fstat(1)
    except OSError:
        return True
    return False


def main() -> int:
    """The console script: signal handling first, then the command line."""
    install()
    if _stdout_closed():  # before any import could open a file as descriptor 1
        os.write(2, b"poecal: error: standard output is closed; redirect it instead "
                    b"(e.g. >/dev/null)\n")
        return 2
    from poecal.cli.main import main as run

    status = run()
    for sig in _EXITS:  # done: a late signal must not claim that nothing was written
        signal.signal(sig, signal.SIG_IGN)
    if status in (130, 143):  # stopped by a signal, cleaned up: skip the interpreter's
        for stream in (sys.stdout, sys.stderr):  # teardown, which a signal that came in
            try:  # the middle of a C call has been seen to abort (exit -6)
                stream.flush()
            except (OSError, ValueError, AttributeError):
                pass
        os._exit(status)
    return status
