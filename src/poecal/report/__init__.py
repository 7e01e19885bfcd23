"""Calibration reports: the JSON summary and the self-contained HTML page rendered from it."""

from poecal.report.html import render_html
from poecal.report.summary import calibration_summary, geometry, lookup, validation_summary

__all__ = ["calibration_summary", "validation_summary", "geometry", "render_html", "lookup",
           "write_report"]


def write_report(summary: dict, outputs, *, json_path=None, html_path=None) -> None:
    """Write the JSON summary and/or the HTML report through ``outputs`` (atomic)."""
    import json

    if json_path is not None:
        outputs.write_text(json_path, json.dumps(summary, indent=2, allow_nan=False) + "\n")
    if html_path is not None:
        outputs.write_text(html_path, render_html(summary))
