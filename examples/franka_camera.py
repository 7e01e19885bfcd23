"""Calibrate a Franka Research 3 from real eye-in-hand camera data.

Data: ``../shared/data/franka-camera/camera_in_board.csv`` (114 configurations,
measured camera pose in the checkerboard frame; see ``../shared/README.md``).
The prediction of a measurement is ``board_T_base @ f(q) @ flange_T_camera``:
the model's ``base`` is the robot base in the board frame and its tool frame
``M`` is the camera.  Both unknown frames start from the guesses in the data's
README and are calibrated with the arm.

Run from any folder (the data are found next to the repository, relative to this
file)::

    .venv/bin/python examples/franka_camera.py [path/to/camera_in_board.csv]

It prints 5-fold cross-validated held-out errors before and after calibration
for three parameter sets, then the term selection of ``poecal calibrate --select``
(compliance, transmission-error harmonics, by 5-fold cross-validation grouped by
configuration) on the full set.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import poecal
from poecal.lie import se3, so3

DATA = Path(__file__).resolve().parents[1].parent / "shared/data/franka-camera/camera_in_board.csv"

#: Camera pose noise is at the millimetre / milliradian level (a checkerboard
#: seen by a D405), not a laser tracker's micrometres.
SIGMAS = poecal.Sigmas(position_m=1e-3, rotation_rad=3e-3)


def starting_model() -> poecal.RobotModel:
    """The nominal FR3 with the README's guesses for the camera and board frames."""
    arm = poecal.robots.load("fr3")
    flange_T_camera = se3.from_rotation_translation(so3.exp([0.0, 0.0, np.pi / 2]),
                                                    [0.0945, -0.009, 0.04055])
    base_T_board = se3.from_rotation_translation(np.eye(3), [0.66025, -0.5905, -0.0097])
    return arm.replace(name="FR3 + D405 eye-in-hand (nominal)", home=arm.home @ flange_T_camera,
                       base=se3.inverse(base_T_board), markers=())


def main(argv: list[str]) -> int:
    with poecal.one_line_warnings():  # "poecal: warning: ...", as the command line prints
        return _run(Path(argv[0]) if argv else DATA)


def _run(path: Path) -> int:
    model = starting_model()
    meas = poecal.load_measurements(path, model)
    print(f"{len(meas)} configurations from {path}")
    print(f"{'parameters':>18s}  {'held-out RMS before':>20s}  {'after (5-fold CV)':>18s}"
          f"  {'rotation after':>14s}")
    for parameters in ("offsets+tool", "offsets+base+tool", "full"):
        cv = poecal.cross_validate(model, meas, k=5, parameters=parameters, sigmas=SIGMAS)
        print(f"{parameters:>18s}  {cv.before.position_rms * 1e3:17.2f} mm  "
              f"{cv.after.position_rms * 1e3:15.2f} mm  "
              f"{np.rad2deg(cv.after.rotation_rms):11.3f} deg")
    sel = poecal.select_terms(model, meas, k=5, sigmas=SIGMAS)
    print(f"\nterm selection ({sel.k}-fold CV grouped by configuration, full set):")
    print(f"{'terms':>22s}  {'parameters':>10s}  {'identifiable':>12s}  {'CV RMS':>9s}  "
          f"{'CV max':>9s}  chosen")
    for i, c in enumerate(sel.candidates):
        print(f"{c.name:>22s}  {c.n_parameters:10d}  {c.rank:>5d}/{c.n_parameters:<6d}  "
              f"{c.cv_position_rms * 1e3:6.3f} mm  {c.cv_position_max * 1e3:6.3f} mm  "
              f"{'yes' if i == sel.chosen else ''}")
    print("chosen:", ", ".join(sel.terms) if sel.terms else "geometric only")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
