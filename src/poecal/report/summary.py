"""The JSON summary of a run: the result's own JSON form plus a header saying what ran.

Everything the HTML report shows is in this dictionary first; the HTML is
rendered from it (:mod:`poecal.report.html`), so the report and the JSON can
never disagree.  The result part is built by the result types themselves
(:meth:`poecal.CalibrationResult.as_dict`, keys documented in
:mod:`poecal.calibration.schema`); this module adds :class:`Header`.  All numbers
are SI (metres, radians); non-finite numbers become ``null`` (strict JSON).
"""

from __future__ import annotations

import datetime as _dt
from collections.abc import Sequence
from typing import Any, TypedDict

import poecal
from poecal.calibration.fit.results import DataErrors, registration_dict, validation_as_dict
from poecal.report.jsontext import to_jsonable

__all__ = ["Header", "InputRecord", "header", "calibration_summary", "validation_summary",
           "to_jsonable", "lookup"]


class InputRecord(TypedDict):
    """An input of the run."""

    role: str  #: "model", "data" or "holdout"
    path: str  #: absolute path (a byte that is not UTF-8 as ``\\xNN``), or ``builtin:NAME``
    sha256: str | None  #: of the bytes read; null for built-ins


class Header(TypedDict):
    """What ran: the first keys of every summary."""

    command: str  #: "calibrate", "validate" or "demo"
    poecal_version: str
    created: str  #: ISO 8601, UTC, seconds
    inputs: list[InputRecord]
    cli_options: dict  #: the command's options as given


def lookup(summary: dict, key: str) -> Any:
    """``lookup(s, "after.position_rms")`` -- a dotted path into the summary."""
    node = summary
    for part in key.split("."):
        node = node[int(part)] if isinstance(node, list) else node[part]
    return node


def header(command: str, inputs: Sequence[InputRecord], options: dict | None) -> Header:
    return {
        "command": command,
        "poecal_version": poecal.__version__,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "inputs": list(inputs),
        "cli_options": dict(options or {}),
    }


def calibration_summary(result: poecal.CalibrationResult, *,
                        inputs: Sequence[InputRecord] = (), options: dict | None = None,
                        command: str = "calibrate",
                        selection: poecal.Selection | None = None) -> dict:
    """:class:`Header` + :meth:`CalibrationResult.as_dict` (+ ``selection``), JSON-ready."""
    extra = {} if selection is None else {"selection": selection.as_dict()}
    return to_jsonable({**header(command, inputs, options), **result.as_dict(), **extra})


def validation_summary(model: poecal.RobotModel, meas: poecal.Measurements, *,
                       inputs: Sequence[InputRecord] = (), options: dict | None = None,
                       given: poecal.RobotModel | None = None) -> dict:
    """:class:`Header` + the errors of ``model`` on ``meas`` (no fit), JSON-ready.

    ``given``: the model as read, when ``model`` is its base refitted to ``meas``
    (``validate --register``; the ``registration`` key).
    """
    data = DataErrors(meas, after=poecal.measurement_errors(model, meas))
    reg = None if given is None else registration_dict(given, model, meas)
    return to_jsonable({**header("validate", inputs, options),
                        **validation_as_dict(model, data, reg)})
