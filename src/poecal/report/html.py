"""The self-contained HTML report, rendered from the summary dict only.

Every number in the page is produced by ``_Page.num`` from a dotted key into the summary, and
carries that key (``data-key``), the exact value (``data-value``) and the unit it is shown in
(``data-unit``, a code of :data:`UNIT_SCALE`), so a test -- or a reader -- can check the page
against the JSON. The shown text is for a reader (:mod:`poecal.report.numbers`): 3 significant
digits, µm/mm and µrad/mrad by size, coordinates to 1 µm, round-off as 0 or ``< 1 nm``, never
``-0``; the JSON keeps full precision. Figures are embedded PNGs; one script, the 3D view's
(:mod:`poecal.report.view3d`, plotly.js inline); no network.
"""

from __future__ import annotations

import html
import re

from poecal import numbers
from poecal.calibration.fit.compliance_notes import NEGATIVE_SIGMAS
from poecal.report import plots, view3d
from poecal.report.reprojection import reprojection_section
from poecal.report.settings import settings_rows
from poecal.report.summary import lookup

__all__ = ["render_html", "UNIT_SCALE"]

#: Display unit -> factor from the SI value in the summary.
UNIT_SCALE = numbers.SCALE

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:2em auto;
max-width:1100px;color:#222;line-height:1.4}
h1{font-size:1.6em;margin-bottom:0}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;
margin-top:2em}table{border-collapse:collapse;margin:.5em 0;font-size:.9em}
td,th{border:1px solid #ddd;padding:.25em .6em;text-align:right;
font-variant-numeric:tabular-nums}th{background:#f4f4f4}
td.l,th.l{text-align:left}tr.bad td{background:#fff3cd}
tr.good td{background:#d1e7dd}.headline{font-size:1.3em;
background:#eef5ff;padding:.6em 1em;border-left:4px solid #4f81bd}
.muted{color:#555}code{background:#f4f4f4;padding:0 .2em}img{max-width:100%}
@page{size:A4;margin:12mm}
@media print{body{margin:0;max-width:none;font-size:10pt}table{font-size:8pt}
tr,img{break-inside:avoid}thead{display:table-header-group}h2,h3{break-after:avoid}}
"""


def _esc(x) -> str:
    return html.escape(str(x), quote=True)


#: Parameter unit (SI, as in the JSON) -> (unit of the value columns, of the std error).
_PARAMETER_UNITS = {"m": ("mm", "length"), "rad": ("mrad", "angle"), "1": ("", ""),
                    "m/N": ("um/N", "um/N"), "rad/(N m)": ("urad/(N m)", "urad/(N m)")}
_SI_IN_LABEL = re.compile(r"\s*\((?:m|rad|m per N|rad per N m)\)$|, (?:m|rad)\)$"
                          r"|\s*\(rad per \(N m (of the unit load)\)\)$")


_NEGATIVE_ZERO = re.compile(r"-0\.00(?![0-9])")


def parameter_label(label: str) -> str:
    """A parameter's label without its SI unit, which the value cells state.

    >>> parameter_label("joint j1: axis tilt about (+0.00, +1.00, +0.00) (rad)")
    'joint j1: axis tilt about (+0.00, +1.00, +0.00)'
    >>> parameter_label("joint j2: axis shift along (-0.00, +0.00, +1.00) (m)")
    'joint j2: axis shift along (+0.00, +0.00, +1.00)'
    >>> parameter_label("marker smr1: x (tool frame, m)")
    'marker smr1: x (tool frame)'
    >>> parameter_label("joint j2: compliance (rad per (N m of the unit load))")
    'joint j2: compliance (of the unit load)'
    """
    def keep(m: re.Match) -> str:
        if m.group(1):
            return f" ({m.group(1)})"
        return ")" if m.group(0).startswith(",") else ""

    return _SI_IN_LABEL.sub(keep, _NEGATIVE_ZERO.sub("+0.00", label))


class _Page:
    def __init__(self, summary: dict):
        self.s = summary
        self.parts: list[str] = []

    def add(self, text: str) -> None:
        self.parts.append(text)

    def num(self, key: str, unit: str = "", digits: int = 3, fixed: bool = False,
            places: int | None = None, bare: bool = False) -> str:
        """A number from the summary, tagged with its key, exact value and shown unit.

        ``unit`` is a code of :data:`numbers.SCALE` or ``"length"``/``"angle"`` (µm or
        mm, µrad or mrad by size); ``fixed`` keeps a stated unit below the round-off
        floor; ``places`` gives fixed decimals instead of significant digits; ``bare``
        leaves the unit symbol out (a vector prints it once).
        """
        v = lookup(self.s, key)
        if v is None:
            return f'<span data-key="{_esc(key)}" data-value="null">–</span>'
        if isinstance(v, bool):
            shown = "yes" if v else "no"
            return f'<span data-key="{_esc(key)}" data-value="{str(v).lower()}">{shown}</span>'
        if isinstance(v, int):
            return f'<span data-key="{_esc(key)}" data-value="{v}">{v}</span>'
        if places is not None:
            shown, u = numbers.decimals(v * UNIT_SCALE[unit], places), unit
        else:
            shown, u = numbers.reading(v, unit, digits, fixed=fixed)
        text = shown if bare else numbers.quantity(shown, u)
        return (f'<span data-key="{_esc(key)}" data-value="{v!r}" data-unit="{u}">'
                f'{_esc(text)}</span>')

    def img(self, b64: str, alt: str) -> None:
        self.add(f'<p><img alt="{_esc(alt)}" src="data:image/png;base64,{b64}"></p>')


def _unit(p: _Page, key: str) -> str:
    """The unit an ErrorStats dict's ``position_*`` show in: px for image points' reprojection
    errors (its ``quantity`` "pixel"), else µm or mm by size."""
    return "px" if (lookup(p.s, key) or {}).get("quantity") == "pixel" else "length"


def _stats_table(p: _Page, rows: list[tuple[str, str]]) -> None:
    """Rows of ``(label, key prefix)`` of ErrorStats dicts."""
    has_rot = any(lookup(p.s, f"{k}.rotation_rms") is not None for _, k in rows)
    w = "reprojection" if _unit(p, rows[0][1]) == "px" else "position"
    head = f"<tr><th class=l>set</th><th>n</th><th>{w} RMS</th><th>{w} max</th>"
    head += f"<th>{w} mean</th>" + ("<th>rotation RMS</th><th>rotation max</th>"
                                    if has_rot else "") + "</tr>"
    p.add("<table>" + head)
    for label, k in rows:
        u = _unit(p, k)
        cells = [p.num(f"{k}.n"), p.num(f"{k}.position_rms", u),
                 p.num(f"{k}.position_max", u), p.num(f"{k}.position_mean", u)]
        if has_rot:
            cells += [p.num(f"{k}.rotation_rms", "angle"), p.num(f"{k}.rotation_max", "angle")]
        p.add(f"<tr><td class=l>{_esc(label)}</td>" + "".join(f"<td>{c}</td>" for c in cells)
              + "</tr>")
    p.add("</table>")


def _data_figures(p: _Page, key: str, title: str) -> None:
    block = p.s["data"][key]
    joints = p.s.get("geometry", {}).get("joints", [])
    names = [j["name"] for j in joints] or [f"q{i + 1}" for i in range(len(block["q"][0]))]
    p.img(plots.error_histograms(block, title), f"{title} error histograms")
    p.img(plots.per_pose_errors(block, title), f"{title} per-measurement errors")
    if plots.has_rotation(block):  # pose data: the rotation errors too
        p.img(plots.error_histograms(block, title, "rotation"),
              f"{title} rotation error histograms")
        p.img(plots.per_pose_errors(block, title, "rotation"),
              f"{title} per-measurement rotation errors")
    p.img(plots.errors_vs_joints(block, names, title, [j["type"] for j in joints]),
          f"{title} errors against joints")


def _identifiability(p: _Page) -> None:
    s = p.s
    p.add("<h2>Identifiability</h2><table>")
    for label, key in (("parameters estimated", "identifiability.parameters"),
                       ("numerical rank", "identifiability.rank"),
                       ("rank with generic data", "identifiability.expected_rank")):
        p.add(f"<tr><td class=l>{label}</td><td>{p.num(key)}</td></tr>")
    p.add("<tr><td class=l>condition number (scaled)</td>"
          f"<td>{p.num('identifiability.condition_number', digits=4)}</td></tr>")
    for o in ("O1", "O2", "O3", "O4", "O5"):
        p.add(f"<tr><td class=l>observability index {o}"
              f"{' (1 / the condition number)' if o == 'O2' else ''}</td>"
              f"<td>{p.num(f'identifiability.observability.{o}')}</td></tr>")
    p.add("</table><p class=muted>The one condition number: largest over smallest nonzero "
          "singular value of the scaled identification Jacobian at the calibrated model. "
          "<code>poecal analyze</code> prints it at the model it is given (the nominal, "
          "before any fit), so its figure differs slightly; O2 is its inverse.</p>")
    dirs = s["identifiability"].get("unidentifiable_directions", [])
    if dirs:
        p.add("<p>Unidentifiable directions (kept at their starting value):</p><ul>"
              + "".join(f"<li>{_esc(d)}</li>" for d in dirs) + "</ul>")
    else:
        p.add("<p>Every estimated parameter is identifiable from these data.</p>")
    hints = s["identifiability"].get("hints", [])
    if hints:
        p.add("<p>Why some parameters are left out or not determined:</p><ul>"
              + "".join(f"<li>{_esc(h)}</li>" for h in hints) + "</ul>")
    if s["identifiability"]["rank"] < s["identifiability"]["expected_rank"]:
        p.add("<p class=headline>The data see fewer directions than generic data would: "
              "measure more varied configurations.</p>")
    pa = s.get("predicted_accuracy", {})
    if pa:
        p.add("<p>Predicted accuracy of the calibrated model (1σ position of the tool point, "
              "from the parameter covariance):</p><table><tr><th class=l>configurations</th>"
              "<th>n</th><th>RMS</th><th>max</th></tr>")
        for k in pa:
            key = f"predicted_accuracy.{k}"
            p.add(f"<tr><td class=l>{_esc(k)}</td><td>{p.num(key + '.configurations')}</td>"
                  f"<td>{p.num(key + '.position_std_rms', 'length')}</td>"
                  f"<td>{p.num(key + '.position_std_max', 'length')}</td></tr>")
        p.add("</table>")
    p.img(plots.singular_values(s["identifiability"]["singular_values"],
                                s["identifiability"]["rank"]), "singular values")


def _parameters(p: _Page) -> None:
    p.add("<h2>Parameters</h2><p class=muted>Axis, tool and base parameters are deviations "
          "from the starting model (nominal 0). Lengths in mm, angles in mrad (to 0.1 µm and "
          "0.1 µrad); standard errors in µm or µrad below 1 mm or 1 mrad. Highlighted rows "
          "are not separately identifiable.</p><table><tr><th class=l>parameter</th>"
          "<th>nominal</th><th>calibrated</th><th>change</th><th>std. error</th>"
          "<th>identifiable</th></tr>")
    for i, row in enumerate(p.s["parameter_table"]):
        u, auto = _PARAMETER_UNITS.get(row["unit"], (row["unit"], row["unit"]))
        places = 4 if u in ("mm", "mrad") else None  # 0.1 µm, 0.1 µrad: below any std error
        cls = "" if row["identifiable"] else " class=bad"
        k = f"parameter_table.{i}"
        p.add(f"<tr{cls}><td class=l>{_esc(parameter_label(row['parameter']))}"
              f"{_negative_compliance(row)}</td>"
              + "".join(f"<td>{p.num(f'{k}.{c}', u, 4, places=places)}</td>"
                        for c in ("nominal", "calibrated", "change"))
              + f"<td>{p.num(f'{k}.std_error', auto)}</td>"
              + f"<td>{'yes' if row['identifiable'] else 'no'}</td></tr>")
    p.add("</table>")


def _negative_compliance(row: dict) -> str:
    """A mark for a compliance that came out negative (physically impossible): beyond
    NEGATIVE_SIGMAS standard errors it is a warning too, else noise about a stiff joint."""
    if ": compliance" not in row["parameter"] or not row["identifiable"] \
            or not row["calibrated"] < 0:
        return ""
    if row["calibrated"] < -NEGATIVE_SIGMAS * row["std_error"]:
        return " <b>(negative: physically impossible, see the warning)</b>"
    return (f" (negative but within {NEGATIVE_SIGMAS:g} standard errors of 0: stiffer than "
            "these data resolve, read as 0)")


def _selection(p: _Page) -> None:
    sel = p.s["selection"]
    p.add(f"<h2>Term selection</h2><p class=muted>{p.num('selection.k')}-fold cross-validation "
          "grouped by configuration. Kept: the fewest parameters whose held-out mean squared "
          "position error is within one standard error of the best.</p><table><tr>"
          "<th class=l>terms</th><th>parameters</th><th>identifiable</th><th>CV RMS</th>"
          "<th>CV max</th><th>fit RMS</th><th>chosen</th></tr>")
    for i, row in enumerate(sel["candidates"]):
        k = f"selection.candidates.{i}"
        cls = " class=good" if row["chosen"] else ""
        p.add(f"<tr{cls}><td class=l>{_esc(row['name'])}</td><td>{p.num(k + '.parameters')}"
              f"</td><td>{p.num(k + '.rank')}</td>"
              f"<td>{p.num(k + '.cv_position_rms', 'length')}</td>"
              f"<td>{p.num(k + '.cv_position_max', 'length')}</td>"
              f"<td>{p.num(k + '.fit_position_rms', 'length')}</td>"
              f"<td>{'yes' if row['chosen'] else ''}</td></tr>")
    p.add("</table>")


def _stations(p: _Page) -> None:
    p.add("<h2>Stations</h2><p class=muted>Where the instrument stood, as the station frame in "
          "the measurement frame; the reference station's pose is held, every other one was "
          "located in closed form and refined with the robot. Standard errors (1 sigma) of the "
          "position per measurement-frame axis and of the rotation about the station's own "
          "axes.</p><table><tr><th class=l>station</th><th>readings</th><th>position</th>"
          "<th>position std error</th><th>rotation std error</th><th>RMS before</th>"
          "<th>RMS after</th></tr>")
    for i, st in enumerate(p.s["stations"]):
        k = f"stations.{i}"
        held = "reference (held)" if st["reference"] else None
        p.add(f"<tr><td class=l>{_esc(st['name'])}</td><td>{p.num(k + '.readings')}</td>"
              f"<td>{_vec(p, k + '.position', 'mm')}</td>"
              f"<td>{held or _vec(p, k + '.position_std', 'length')}</td>"
              f"<td>{held or _vec(p, k + '.rotation_std', 'angle')}</td>"
              f"<td>{p.num(k + '.before.position_rms', _unit(p, k + '.before'))}</td>"
              f"<td>{p.num(k + '.after.position_rms', _unit(p, k + '.after'))}</td></tr>")
    p.add("</table>")


def _vec(p: _Page, key: str, unit: str) -> str:
    """A coordinate vector in one stated unit, fixed decimals: ``(452.1, 0, -5) mm``.

    ``unit="length"``/``"angle"`` picks µm or mm (µrad or mrad) by the largest component.
    """
    values = lookup(p.s, key)
    if unit in ("length", "angle"):
        big = max((abs(v) for v in values if v is not None), default=0.0)
        unit = numbers.reading(big, unit)[1] if big >= numbers.LENGTH_FLOOR_M else (
            "mm" if unit == "length" else "mrad")
    places = numbers.VECTOR_PLACES.get(unit, 5)
    body = ", ".join(p.num(f"{key}.{i}", unit, places=places, bare=True)
                     for i in range(len(values)))
    u = numbers.unit_text(unit)
    return f"({body}) {u}" if u else f"({body})"


def _geometry(p: _Page) -> None:
    g = p.s["geometry"]
    p.add("<h2>Geometry</h2><p class=muted>Joint axes in the robot base frame at home; the "
          "point is the point of the axis nearest the base origin (mm). Change: angle between "
          "the axes, distance of the nominal point from the calibrated axis.</p>"
          "<table><tr><th class=l>joint</th><th class=l>axis nominal</th>"
          "<th class=l>axis calibrated</th><th>tilt</th><th class=l>point nominal</th>"
          "<th class=l>point calibrated</th><th>shift</th><th>offset</th></tr>")
    for i, j in enumerate(g["joints"]):
        k = f"geometry.joints.{i}"
        pts = ("<td class=l>–</td><td class=l>–</td><td>–</td>" if "point_nominal" not in j else
               f"<td class=l>{_vec(p, k + '.point_nominal', 'mm')}</td>"
               f"<td class=l>{_vec(p, k + '.point_calibrated', 'mm')}</td>"
               f"<td>{p.num(k + '.point_change_m', 'length')}</td>")
        ou = "length" if j["type"] == "prismatic" else "angle"
        p.add(f"<tr><td class=l>{_esc(j['name'])} ({_esc(j['type'])})</td>"
              f"<td class=l>{_vec(p, k + '.axis_nominal', '')}</td>"
              f"<td class=l>{_vec(p, k + '.axis_calibrated', '')}</td>"
              f"<td>{p.num(k + '.axis_change_rad', 'angle')}</td>{pts}"
              f"<td>{p.num(k + '.offset_calibrated', ou)}</td></tr>")
    p.add("</table><table><tr><th class=l>frame</th><th class=l>position nominal</th>"
          "<th class=l>position calibrated</th><th>moved</th><th>rotated</th></tr>")
    kept = {e["frame"]: e for e in p.s.get("kept_fixed", [])}
    for name in ("tool", "base"):
        k = f"geometry.{name}"
        label = name + (f" (kept at {kept[name]['kept_at']})" if name in kept else "")
        p.add(f"<tr><td class=l>{_esc(label)}</td>"
              f"<td class=l>{_vec(p, k + '.position_nominal', 'mm')}"
              f"</td><td class=l>{_vec(p, k + '.position_calibrated', 'mm')}</td>"
              f"<td>{p.num(k + '.position_change_m', 'length')}</td>"
              f"<td>{p.num(k + '.rotation_change_rad', 'angle')}</td></tr>")
    p.add("</table>")
    if kept:
        p.add("<p>Kept fixed (not fitted), so their change above is no check:</p><ul>"
              + "".join(f"<li>{_esc(e['text'])}</li>" for e in kept.values()) + "</ul>")
    if g["markers"]:
        p.add("<table><tr><th class=l>marker</th><th class=l>nominal (tool frame)</th>"
              "<th class=l>calibrated</th><th>moved</th></tr>")
        for i, m in enumerate(g["markers"]):
            k = f"geometry.markers.{i}"
            p.add(f"<tr><td class=l>{_esc(m['name'])}{' (fixed)' if m['fixed'] else ''}</td>"
                  f"<td class=l>{_vec(p, k + '.position_nominal', 'mm')}</td>"
                  f"<td class=l>{_vec(p, k + '.position_calibrated', 'mm')}</td>"
                  f"<td>{p.num(k + '.change_m', 'length')}</td></tr>")
        p.add("</table>")


def _convergence(p: _Page) -> None:
    s = p.s
    p.add(f"<h2>Convergence</h2><p>{p.num('iterations')} iterations, converged: "
          f"{p.num('converged')} ({_esc(s['message'])}); variance factor "
          f"{p.num('variance_factor')} (about 1 when the a priori sigmas are right; outliers "
          f"are judged against the a posteriori sigma, {p.num('outlier_scale')} times the a "
          "priori one).</p>")
    p.img(plots.convergence(s["history"]), "convergence")
    p.add("<table><tr><th>iteration</th><th>cost</th><th>step (scaled)</th></tr>")
    for i in range(len(s["history"])):
        p.add(f"<tr><td>{p.num(f'history.{i}.iteration')}</td>"
              f"<td>{p.num(f'history.{i}.cost', digits=4)}</td>"
              f"<td>{p.num(f'history.{i}.step')}</td></tr>")
    p.add("</table>")


def _outliers(p: _Page) -> None:
    out = p.s["outliers"]
    p.add("<h2>Outliers</h2>")
    if not out:
        p.add("<p>No measurement's scaled residual exceeds the outlier threshold.</p>")
        return
    p.add("<table><tr><th>file line</th><th>scaled error (a priori σ)</th>"
          "<th>a posteriori σ</th></tr>")
    for i in range(len(out)):
        p.add(f"<tr><td>{p.num(f'outliers.{i}.row')}</td>"
              f"<td>{p.num(f'outliers.{i}.scaled_error')}</td>"
              f"<td>{p.num(f'outliers.{i}.normalized_error')}</td></tr>")
    p.add("</table>")


def _inputs(p: _Page) -> None:
    s = p.s
    p.add("<h2>Inputs</h2><table><tr><th class=l>role</th><th class=l>file</th>"
          "<th class=l>SHA-256</th></tr>")
    for inp in s["inputs"]:
        p.add(f"<tr><td class=l>{_esc(inp['role'])}</td><td class=l><code>{_esc(inp['path'])}"
              f"</code></td><td class=l><code>{_esc(inp['sha256'] or '–')}</code></td></tr>")
    p.add("</table><table>")
    p.add(f"<tr><td class=l>poecal version</td><td class=l>{_esc(s['poecal_version'])}</td></tr>"
          f"<tr><td class=l>created</td><td class=l>{_esc(s['created'])}</td></tr>")
    p.add("</table><h2>Settings</h2><table>")
    for label, text in settings_rows(s):
        p.add(f"<tr><td class=l>{_esc(label)}</td><td class=l>{_esc(text)}</td></tr>")
    p.add("</table>")


def render_html(summary: dict) -> str:
    """The report page for a calibration or validation summary."""
    p = _Page(summary)
    s = summary
    calib = "parameter_table" in s
    title = "poecal calibration report" if calib else "poecal validation report"
    p.add(f"<!DOCTYPE html><html lang=en><head><meta charset=utf-8><title>{title}</title>"
          f"<style>{_CSS}</style></head><body>")
    p.add(f"<h1>{title}</h1><p class=muted>{_esc(s['model_name'])} · {_esc(s['kind'])} data · "
          f"{p.num('poses')} measurements · poecal {_esc(s['poecal_version'])} · "
          f"{_esc(s['created'])}</p>")
    if calib:
        held = "holdout" in s
        k = "holdout" if held else ""
        before = f"{k}.before" if held else "before"
        after = f"{k}.after" if held else "after"
        u = _unit(p, after)
        p.add(f"<p class=headline>{'held-out' if held else 'calibration-set'} "
              f"{'reprojection' if u == 'px' else 'position'} error: "
              f"{p.num(before + '.position_rms', u)} RMS → {p.num(after + '.position_rms', u)}"
              " RMS</p>")
        for w in s.get("warnings", []):
            p.add(f"<p class=headline>Warning: {_esc(w)}</p>")
        p.add("<h2>Errors</h2>")
        nominal = "nominal (base registered)" if s.get("registered") else "nominal"
        rows = [(f"calibration set, {nominal}", "before"),
                ("calibration set, calibrated", "after")]
        if held:
            rows += [(f"held-out set, {nominal}", "holdout.before"),
                     ("held-out set, calibrated", "holdout.after")]
        _stats_table(p, rows)
        _data_figures(p, "calibration", "calibration set")
        if held:
            _data_figures(p, "holdout", "held-out set")
        if u == "px":
            reprojection_section(p)
        if "selection" in s:
            _selection(p)
        if s.get("stations"):
            _stations(p)
        _identifiability(p)
        _parameters(p)
        _geometry(p)
        _convergence(p)
        _outliers(p)
    else:
        u = _unit(p, "errors")
        p.add(f"<p class=headline>{'reprojection' if u == 'px' else 'position'} error: "
              f"{p.num('errors.position_rms', u)} RMS, max {p.num('errors.position_max', u)}</p>")
        if "registration" in s:
            p.add("<p>Registered first: the base frame (and the poses of the stations "
                  f"{_esc(', '.join(s['registration']['stations']) or 'none')}) refitted to "
                  f"the data, nothing else; the base moved "
                  f"{p.num('registration.base_shift_m', 'length')} and turned "
                  f"{p.num('registration.base_rotation_rad', 'angle')}; before it, "
                  f"{p.num('registration.before.position_rms', _unit(p, 'registration.before'))}"
                  " RMS.</p>")
        p.add("<h2>Errors</h2>")
        _stats_table(p, [("data", "errors")])
        _data_figures(p, "calibration", "data")
        if u == "px":
            reprojection_section(p)
    p.add(view3d.view3d_section(s))
    _inputs(p)
    p.add("</body></html>")
    return "\n".join(p.parts)
