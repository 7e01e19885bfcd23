"""The argparse options the commands share, defined once (names, defaults, help), and the
``type=`` parsers of numeric options: plain decimal numbers only (no ``nan``, ``inf``,
``1_0`` or non-ASCII digits), within the option's range, else argparse's usage error
(exit status 2) naming the option, before any work."""

from __future__ import annotations

import argparse
import math
import os
import re
from collections.abc import Callable

import poecal
from poecal.errors import DataError
from poecal.io import NUMBER

__all__ = ["add_common", "add_model", "add_sigmas", "add_fit", "add_terms", "add_reports",
           "add_trust", "add_beyond_reach",
           "integer", "number", "positive_int", "nonnegative_int", "nonnegative_float",
           "add_seed", "MAX_ITERATIONS", "available_memory", "memory_check",
           "SIMULATED_ROW_BYTES"]

_INTEGER = re.compile(r"[+-]?[0-9]+")
#: The largest --max-iterations: a fit converges in tens of iterations.
MAX_ITERATIONS = 10_000


def integer(minimum: int | None = None, maximum: int | None = None) -> Callable[[str], int]:
    """An argparse ``type=``: a decimal integer from ``minimum`` to ``maximum``."""
    def parse(text: str) -> int:
        if not _INTEGER.fullmatch(text.strip()):
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}")
        if len(text.strip()) > 18:
            raise argparse.ArgumentTypeError(f"{text.strip()[:20]}... is too large")
        v = int(text)
        if minimum is not None and v < minimum:
            raise argparse.ArgumentTypeError(f"must be at least {minimum}, got {v}")
        if maximum is not None and v > maximum:
            raise argparse.ArgumentTypeError(f"must be at most {maximum}, got {v}")
        return v
    parse.__name__ = "integer"  # argparse names the type in its messages
    return parse


def number(minimum: float = -math.inf, maximum: float = math.inf, *,
           above: bool = False) -> Callable[[str], float]:
    """An argparse ``type=``: a finite decimal number from ``minimum`` (exclusive with
    ``above``) to ``maximum``."""
    def parse(text: str) -> float:
        v = float(text) if NUMBER.fullmatch(text.strip()) else math.nan
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"expected a finite decimal number, got {text!r}")
        if v < minimum or (above and v == minimum) or v > maximum:
            low = f"above {minimum:g}" if above else f"at least {minimum:g}"
            rng = low if maximum == math.inf else f"{low} and at most {maximum:g}"
            raise argparse.ArgumentTypeError(f"must be {rng}, got {text.strip()}")
        return v
    parse.__name__ = "number"
    return parse


positive_int = integer(1)
nonnegative_int = integer(0)
nonnegative_float = number(0.0)


def add_seed(p: argparse.ArgumentParser, default: int) -> None:
    p.add_argument("--seed", type=nonnegative_int, default=default,
                   help=f"random seed, 0 or more (default {default})")


#: Peak memory (bytes) per simulated measurement row, measured: ``poecal simulate`` of
#: 100,000 configurations peaks at 1.6 kB a row with 3 markers and 2.1 kB with poses.
SIMULATED_ROW_BYTES = 2200


def available_memory() -> int | None:
    """Memory (bytes) the system can give without swapping: Linux's MemAvailable, else the
    physical memory, else None (unknown)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, OSError, ValueError):
        return None


def memory_check(configurations: int, model: poecal.RobotModel, option: str, *,
                 kind: str | None = None, markers: list[str] | None = None) -> None:
    """Refuse (DataError naming ``option``) simulating ``configurations`` of ``model`` when
    the rows (one per pose, or per marker of ``markers``, default the model's) would need
    more than :func:`available_memory` (:data:`SIMULATED_ROW_BYTES` a row)."""
    pose = kind == "pose" or (kind is None and not model.markers)
    rows = configurations * (1 if pose else len(markers or model.markers) or 1)
    need, have = rows * SIMULATED_ROW_BYTES, available_memory()
    if have is not None and need > have:
        raise DataError(f"{rows:,} measurement rows would need about {need / 2**30:.3g} GiB of "
                        f"memory, more than the {have / 2**30:.3g} GiB available; simulate "
                        "fewer configurations (or several files, each with its own --seed)",
                        where=option)


def add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                   help="print nothing but warnings and errors; no progress bar")


def add_model(p: argparse.ArgumentParser, name: str = "model") -> None:
    p.add_argument(name, metavar=name.upper(),
                   help="robot model: a poecal .yaml/.json file (or a DH table file), a .urdf "
                        "file, or a built-in robot 'builtin:NAME' "
                        f"({', '.join(poecal.robots.names())})")
    p.add_argument("--base-link", help="URDF: first link of the chain (default: the root)")
    p.add_argument("--tip-link", help="URDF: last link of the chain (default: the only leaf)")
    p.add_argument("--marker-links", metavar="A,B,C",
                   help="URDF: links rigidly attached to the tip link that are tracker markers "
                        "(their names are the marker names of the data)")


def add_sigmas(p: argparse.ArgumentParser) -> None:
    # The bounds of a Measurements sigma (MIN_SIGMA to MAX_COORDINATE), in micro-units.
    sigma = number(1e-3, 1e12)
    p.add_argument("--sigma-position-um", type=sigma, default=10.0, metavar="UM",
                   help="a priori position standard deviation for rows without a "
                        "sigma_position column, micrometres, 1e-3 to 1e12 (default 10)")
    p.add_argument("--sigma-rotation-urad", type=sigma, default=100.0, metavar="URAD",
                   help="a priori rotation standard deviation for rows without a "
                        "sigma_rotation column, microradians, 1e-3 to 1e12 (default 100)")


def add_fit(p: argparse.ArgumentParser) -> None:
    p.add_argument("--parameters", default="full", choices=poecal.SUBSETS,
                   help="parameter set (default full: the minimal identifiable POE set, "
                        "4 per revolute + 2 per prismatic axis + tool or markers)")
    p.add_argument("--method", default="ils", choices=poecal.METHODS,
                   help="iterated least squares (the paper's, default) or Levenberg-Marquardt")
    p.add_argument("--loss", default="linear", choices=poecal.LOSSES,
                   help="robust loss per measurement (default linear)")
    add_sigmas(p)
    reg = p.add_mutually_exclusive_group()
    reg.add_argument("--register", dest="register", action="store_const", const=True,
                     default="auto", help="first fit the base frame to the data in closed form "
                                          "(default: only when that halves the error)")
    reg.add_argument("--no-register", dest="register", action="store_const", const=False,
                     help="never register the base frame first")
    p.add_argument("--max-iterations", type=integer(1, MAX_ITERATIONS), default=50, metavar="N",
                   help=f"solver iteration limit, 1 to {MAX_ITERATIONS} (default 50)")
    p.add_argument("--allow-deficient", action="store_true",
                   help="write the result even when the data determine fewer parameters than "
                        "generic data would (the undetermined ones stay at their start value)")


def add_terms(p: argparse.ArgumentParser) -> None:
    """Non-geometric terms, their load data and errors in the joint readings."""
    terms = p.add_mutually_exclusive_group()
    terms.add_argument("--terms", metavar="T1,T2",
                       help="non-geometric terms to fit on top of --parameters: "
                            f"{', '.join(poecal.TERMS)} (comma list)")
    terms.add_argument("--select", action="store_true",
                       help="choose the terms by k-fold cross-validation grouped by "
                            "configuration: an extension is kept only if it lowers the held-out "
                            "error by more than its standard error; prints the table")
    p.add_argument("--folds", type=integer(), default=5, metavar="K",
                   help="folds of --select (default 5)")
    p.add_argument("--payload", action="append", metavar="KG@X,Y,Z",
                   help="a point mass (kg) at X,Y,Z (tool frame, metres) for the compliance "
                        "term; repeatable (default: the URDF's inertials, else a unit load at "
                        "the wrist centre)")
    p.add_argument("--gravity", metavar="GX,GY,GZ",
                   help="gravity in the robot base frame, m/s^2 (default 0,0,-9.80665; "
                        "a wall or ceiling mount differs; with compliance terms, 0.1 to 100 "
                        "m/s^2 in magnitude)")
    p.add_argument("--sigma-joint-urad", metavar="URAD[,URAD...]",
                   help="standard deviation of the joint readings, microradians (micrometres "
                        "for prismatic joints), 0 or 1e-3 to 1e6, one value or one per joint: "
                        "fits with errors in variables (total least squares)")


def add_beyond_reach(p: argparse.ArgumentParser) -> None:
    p.add_argument("--allow-beyond-reach", action="store_true",
                   help="write a DH or MDH table even when its d or a are beyond the robot's "
                        "reach (nearly parallel axes: exact only in double precision; "
                        "default: refused, --to hayati keeps them small)")


def add_reports(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", metavar="SUMMARY.json", help="write the JSON summary")
    p.add_argument("--report", metavar="REPORT.html", help="write the HTML report")


def add_trust(p: argparse.ArgumentParser, *, strict: str | None = None,
              register: str | None = None) -> None:
    """``--strict`` (help: what it refuses) and ``validate``'s ``--register`` (help text)."""
    if strict is not None:
        p.add_argument("--strict", action="store_true", help=strict)
    if register is not None:
        p.add_argument("--register", action="store_true", help=register)
