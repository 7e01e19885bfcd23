"""The argparse options the commands share, defined once (names, defaults, help)."""

from __future__ import annotations

import argparse

import poecal

__all__ = ["add_common", "add_model", "add_sigmas", "add_fit", "add_terms", "add_reports"]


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
    p.add_argument("--sigma-position-um", type=float, default=10.0, metavar="UM",
                   help="a priori position standard deviation for rows without a "
                        "sigma_position column, micrometres (default 10)")
    p.add_argument("--sigma-rotation-urad", type=float, default=100.0, metavar="URAD",
                   help="a priori rotation standard deviation for rows without a "
                        "sigma_rotation column, microradians (default 100)")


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
    p.add_argument("--max-iterations", type=int, default=50, metavar="N",
                   help="solver iteration limit (default 50)")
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
    p.add_argument("--folds", type=int, default=5, metavar="K",
                   help="folds of --select (default 5)")
    p.add_argument("--payload", action="append", metavar="KG@X,Y,Z",
                   help="a point mass (kg) at X,Y,Z (tool frame, metres) for the compliance "
                        "term; repeatable (default: the URDF's inertials, else a unit load at "
                        "the wrist centre)")
    p.add_argument("--gravity", metavar="GX,GY,GZ",
                   help="gravity in the robot base frame, m/s^2 (default 0,0,-9.80665; "
                        "a wall or ceiling mount differs)")
    p.add_argument("--sigma-joint-urad", metavar="URAD[,URAD...]",
                   help="standard deviation of the joint readings, microradians (micrometres "
                        "for prismatic joints), one value or one per joint: fits with errors "
                        "in variables (total least squares)")


def add_reports(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", metavar="SUMMARY.json", help="write the JSON summary")
    p.add_argument("--report", metavar="REPORT.html", help="write the HTML report")
