"""The report's section on image points: "Reprojection errors".

From the summary's image-point keys (:mod:`poecal.calibration.fit.pixels`): the camera's
intrinsics, per view (image) of each measurement set the RMS reprojection error of each
model in a table and a bar plot, the calibrated model's residual vectors drawn over the
image, the views flagged as outliers (RMS beyond ``view_outlier_factor`` times the median
view RMS) and the fit's outlier corners with their image and point.  Every number through
the page's ``num`` with its JSON key, as in :mod:`poecal.report.html`.
"""

from __future__ import annotations

import html
from typing import Protocol

from poecal.report import plots
from poecal.report.summary import lookup

__all__ = ["Page", "reprojection_section"]


class Page(Protocol):
    """What the section needs of the report page (:mod:`poecal.report.html`)."""

    s: dict

    def add(self, text: str) -> None: ...

    def num(self, key: str, unit: str = "", digits: int = 3, fixed: bool = False,
            places: int | None = None, bare: bool = False) -> str: ...

    def img(self, b64: str, alt: str) -> None: ...


def _esc(x) -> str:
    return html.escape(str(x), quote=True)


#: The error sets of a view: key and column label.
_SETS = (("before", "nominal"), ("after", "calibrated"), ("errors", "model"))


def reprojection_section(p: Page) -> None:
    """The section, for a summary of image points (``data.*.quantity`` "pixel")."""
    p.add("<h2>Reprojection errors</h2><p class=muted>Image points: each error is the "
          "distance in pixels between where the model projects a target point and where it "
          "was seen (projected minus measured pixel, u right, v down). A view is one image; "
          "it is flagged as an outlier when its RMS error is beyond the stated factor times "
          "the median RMS of the views (one image worse than the others: blur, a corner "
          "detected wrong, the joint readings of another image). Setup: "
          f"{_esc(p.s['data']['calibration'].get('setup', ''))}.</p>")
    if "camera" in p.s:
        _camera(p)
    titles = {"calibration": "calibration set" if "after" in p.s else "data",
              "holdout": "held-out set"}
    for key, block in p.s["data"].items():
        if block.get("views"):
            _views(p, key, titles.get(key, key))
    if p.s.get("outliers"):
        _corners(p)


def _camera(p: Page) -> None:
    cam = p.s["camera"]
    refined = cam["refined"] and cam.get("nominal") is not None
    head = "<th>given</th><th>calibrated</th>" if refined else "<th>value</th>"
    p.add(f"<h3>Camera</h3><p class=muted>OpenCV's model, {_esc(cam['distortion_model'])} "
          f"distortion; intrinsics {'refined by the fit' if cam['refined'] else 'held as given'}"
          f".</p><table><tr><th class=l>intrinsic</th>{head}</tr>")
    rows = [(k, f"{k}", "px", 6) for k in ("fx", "fy", "cx", "cy")] + [
        (lab, f"distortion.{i}", "", 3) for i, lab in enumerate(cam["distortion_labels"])]
    for label, key, unit, digits in rows:
        cells = ([f"camera.nominal.{key}"] if refined else []) + [f"camera.{key}"]
        p.add(f"<tr><td class=l>{_esc(label)}</td>"
              + "".join(f"<td>{p.num(k, unit, digits)}</td>" for k in cells) + "</tr>")
    size = (f"{p.num('camera.width')} × {p.num('camera.height')} px"
            if cam["width"] is not None else "unknown (the points' extent is drawn)")
    p.add(f"<tr><td class=l>image size</td><td colspan={2 if refined else 1}>{size}</td></tr>"
          "</table>")


def _views(p: Page, key: str, title: str) -> None:
    block = p.s["data"][key]
    views = block["views"]
    sets = [(k, label) for k, label in _SETS if k in views[0]]
    last = sets[-1][0]
    p.add(f"<h3>{_esc(title[:1].upper() + title[1:])}: per view</h3><table><tr>"
          "<th class=l>view</th><th>first line</th><th>points</th>"
          + "".join(f"<th>RMS {label}</th>" for _, label in sets)
          + f"<th>max {sets[-1][1]}</th><th>outlier</th></tr>")
    for i, v in enumerate(views):
        k = f"data.{key}.views.{i}"
        p.add(f"<tr{' class=bad' if v['outlier'] else ''}><td class=l>{_esc(v['name'])}</td>"
              f"<td>{p.num(k + '.row')}</td><td>{p.num(k + '.points')}</td>"
              + "".join(f"<td>{p.num(f'{k}.{s}.position_rms', 'px')}</td>" for s, _ in sets)
              + f"<td>{p.num(f'{k}.{last}.position_max', 'px')}</td>"
              f"<td>{'yes' if v['outlier'] else ''}</td></tr>")
    bad = [v["name"] for v in views if v["outlier"]]
    p.add(f"</table><p>Outlier views (RMS {sets[-1][1]} beyond "
          f"{p.num(f'data.{key}.view_outlier_factor')} × the median view RMS, "
          f"{p.num(f'data.{key}.view_median_rms', 'px')}): "
          f"{_esc(', '.join(bad)) if bad else 'none'}.</p>")
    p.img(plots.view_errors(block, title), f"{title} reprojection error per view")
    cam = p.s.get("camera") or {}
    size = (cam["width"], cam["height"]) if cam.get("width") is not None else None
    p.img(plots.reprojection_vectors(block, title, size), f"{title} reprojection vectors")


def _corners(p: Page) -> None:
    """The fit's outliers (per row: one target point in one image) with their image,
    point, measured pixel and error vector after the fit."""
    p.add("<h3>Outlier corners</h3><p class=muted>The fit's outliers (the Outliers section): "
          "each one target point in one image.</p><table><tr><th>file line</th>"
          "<th class=l>view</th><th class=l>point</th><th>measured (u, v)</th>"
          "<th>error (u, v)</th><th>error</th><th>a posteriori σ</th></tr>")
    d = "data.calibration"
    for i, out in enumerate(p.s["outliers"]):
        j = out["index"]
        uv = ", ".join(p.num(f"{d}.uv.{j}.{a}", "px", places=2, bare=True) for a in (0, 1))
        du = ", ".join(p.num(f"{d}.after.uv_error.{j}.{a}", "px", bare=True) for a in (0, 1))
        p.add(f"<tr><td>{p.num(f'outliers.{i}.row')}</td>"
              f"<td class=l>{_esc(lookup(p.s, f'{d}.view.{j}'))}</td>"
              f"<td class=l>{_esc(lookup(p.s, f'{d}.point_ids.{j}'))}</td>"
              f"<td>({uv}) px</td><td>({du}) px</td>"
              f"<td>{p.num(f'{d}.after.position.{j}', 'px')}</td>"
              f"<td>{p.num(f'outliers.{i}.normalized_error')}</td></tr>")
    p.add("</table>")
