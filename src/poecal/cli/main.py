"""``poecal``: the command-line entry point.

Exit status:

* 0 on success;
* 2 on bad input or a request that cannot be carried out (one line
  ``poecal: error: <file>: <row/field>: <problem>`` on stderr, or for a bad
  command line ``poecal: error: <command>: <option>: <problem> (see 'poecal
  <command> --help')``; control characters
  in file names are escaped, so it is always one line), also when standard output
  is closed (``>&-``), and with ``calibrate --strict`` when the fit did not converge;
* 3 when ``analyze`` finds the data deficient (rank below the expected rank; the
  analysis is printed as usual);
* 4 when ``check`` finds a configuration or a move that collides (what collides is
  printed as usual);
* 130 when interrupted (Ctrl-C, SIGINT) and 143 when terminated (SIGTERM: a
  ``timeout``, a cancelled CI job); both clean up alike: the files the run had
  created are removed and the message says what was removed or kept, and which
  stream output was cut short (``interrupted; no output was written`` only if
  nothing was); a signal once every output is in place removes nothing and says
  so (``terminated (SIGTERM) after the outputs were written: s.csv, t.yaml``);
* 141 (128 + SIGPIPE), silently, when whoever reads standard output stops reading
  (``poecal fk ... | head -1``);
* 1 on an internal error (a bug: please report it; set ``POECAL_TRACEBACK=1`` to see
  the traceback).

The console script and ``python -m poecal`` start in :mod:`poecal_cli`, which
handles the two signals before the heavy imports; :func:`main` (the function the
tests call) installs the handlers that raise ``KeyboardInterrupt`` /
:class:`poecal.errors.Terminated` for its duration (a repeat within 2 s, during the
cleanup, is ignored) and restores the previous handlers when it returns.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Iterator

import poecal
from poecal.cli import (
    analyze,
    calibrate,
    check,
    compensate,
    convert,
    demo,
    detect,
    fk,
    join,
    plan,
    simulate,
    validate,
)
from poecal.cli.arguments import add_common
from poecal.cli.context import OUTPUT_OPTIONS, cleanup_note, committed
from poecal.cli.outputs import options_named
from poecal.errors import PoecalError, Terminated, one_line
from poecal.io import printable

__all__ = ["main", "build_parser", "COMMANDS"]

COMMANDS = (demo, simulate, calibrate, validate, analyze, plan, check, compensate, convert, fk,
            join, detect)


class _Parser(argparse.ArgumentParser):
    """argparse with poecal's one-line errors: ``poecal: error: COMMAND: --opt: problem``
    (argparse's own prints the whole usage first), status 2."""

    def error(self, message: str):  # type: ignore[override]
        command = self.prog.removeprefix("poecal").strip()
        where = f"{command}: " if command else ""
        hint = f"poecal {command} --help" if command else "poecal --help"
        _error(f"{where}{message.removeprefix('argument ')} (see '{hint}')")
        self.exit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="poecal",
        description="Kinematic calibration of serial robot arms with the product-of-exponentials "
                    "formula (Okamura & Park). Lengths in metres and angles in radians unless an "
                    "option name says otherwise (--noise-um, --perturb-deg). '-' as a file name "
                    "is standard output (outputs) or standard input (one input).",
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
    for p in sub.choices.values():  # how each output option is spelled, for messages
        p.set_defaults(output_options={
            a.dest: "/".join(a.option_strings) or a.metavar or a.dest
            for a in p._actions if a.dest in OUTPUT_OPTIONS})
    return parser


def _output_options(args: argparse.Namespace) -> dict[str, str]:
    """Each output as given -> the option that names it (``-o/--output``, ``OUT``)."""
    return {str(getattr(args, dest)): label
            for dest, label in getattr(args, "output_options", {}).items()
            if getattr(args, dest, None) is not None}


def _error(message: str) -> None:
    with contextlib.suppress(OSError, ValueError, AttributeError):
        print(f"poecal: error: {one_line(printable(message))}", file=sys.stderr, flush=True)


@contextlib.contextmanager
def _signals() -> Iterator[None]:
    """SIGINT -> KeyboardInterrupt, SIGTERM -> Terminated, once; then restore."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    fired: list[float] = []

    def handler(signum, frame):
        if fired and time.monotonic() - fired[-1] < 2.0:  # stopping: let the cleanup finish
            return
        fired.append(time.monotonic())
        raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)


def _stdout_closed() -> bool:
    if sys.stdout is None:
        return True
    try:
        fd = sys.stdout.fileno()
    except Exception:  # a capture without a descriptor: open
        return False
    try:
        os.fstat(fd)
    except OSError:
        return True
    return False


def _silence_stdout() -> None:
    """After a broken pipe: no second error when Python flushes stdout at exit."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)


def _stopped(e: BaseException, what: str, done: list[str]) -> str:
    """The message for a run stopped by a signal: what its cleanup did, or that every
    output was already in place, or (only then) that nothing was written."""
    note = cleanup_note(e)
    if note:
        return f"{what}; {note}"
    if done:
        return f"{what} after the outputs were written: {', '.join(done)}"
    return f"{what}; no output was written"


def main(argv: list[str] | None = None) -> int:
    """Run ``poecal`` with ``argv`` (default ``sys.argv[1:]``); returns the exit status."""
    if _stdout_closed():
        _error("standard output is closed; redirect it instead (e.g. >/dev/null)")
        return 2
    with _signals(), committed() as done:
        try:
            parser = build_parser()
            try:
                args = parser.parse_args(argv)
            except SystemExit as e:  # --help, --version (0) or a usage error (2)
                return int(e.code or 0)
            with options_named(_output_options(args)):
                status = int(args.func(args) or 0)
            sys.stdout.flush()  # a broken pipe shows here, not at exit
            return status
        except Terminated as e:
            _error(_stopped(e, "terminated (SIGTERM)", done))
            return 143
        except KeyboardInterrupt as e:
            _error(_stopped(e, "interrupted", done))
            return 130
        except BrokenPipeError:
            _silence_stdout()
            return 141
        except PoecalError as e:
            note = cleanup_note(e)
            _error(f"{e}; {note}" if note else str(e))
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
