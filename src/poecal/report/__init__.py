"""Calibration reports: the JSON summary and the self-contained HTML page rendered from it."""

from __future__ import annotations

from poecal.report import jsontext
from poecal.report.html import render_html
from poecal.report.summary import (
    Header,
    InputRecord,
    calibration_summary,
    lookup,
    to_jsonable,
    validation_summary,
)

__all__ = ["calibration_summary", "validation_summary", "render_html", "json_text", "lookup",
           "to_jsonable", "Header", "InputRecord"]


def json_text(summary: dict) -> str:
    """The summary as strict JSON text (``allow_nan=False``), indented, with a final newline.

    Written in bulk (:func:`poecal.report.jsontext.dumps`): the layout, strings and
    values of ``json.dumps(to_jsonable(summary), indent=2, allow_nan=False)``, its
    number lists written whole by orjson."""
    return jsontext.dumps(summary) + "\n"
