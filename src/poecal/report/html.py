"""The self-contained HTML report, rendered from the summary dict only.

Every number in the page is produced by :func:`_num` from a dotted key into the
summary, and carries that key (``data-key``), the exact value (``data-value``)
and the display unit (``data-unit``), so a test -- or a reader -- can check the
page against the JSON.  Figures are embedded PNGs; no script, no network.
"""

from __future__ import annotations

import html
import math

from poecal.report import plots
from poecal.report.summary import lookup

__all__ = ["render_html", "UNIT_SCALE"]

#: Display unit -> factor from the SI value in the summary.
UNIT_SCALE = {"": 1.0, "m": 1.0, "mm": 1e3, "um": 1e6, "rad": 1.0, "mrad": 1e3, "urad": 1e6,
              "deg": 180.0 / math.pi}
_UNIT_TEXT = {"um": "µm", "urad": "µrad", "deg": "°"}

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:2em auto;
max-width:1100px;color:#222;line-height:1.4}
h1{font-size:1.6em;margin-bottom:0}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;
margin-top:2em}table{border-collapse:collapse;margin:.5em 0;font-size:.9em}
td,th{border:1px solid #ddd;padding:.25em .6em;text-align:right}th{background:#f4f4f4}
td.l,th.l{text-align:left}tr.bad td{background:#fff3cd}
tr.good td{background:#d1e7dd}.headline{font-size:1.3em;
background:#eef5ff;padding:.6em 1em;border-left:4px solid #4f81bd}
.muted{color:#777}code{background:#f4f4f4;padding:0 .2em}img{max-width:100%}
"""


def _esc(x) -> str:
    return html.escape(str(x), quote=True)


class _Page:
    def __init__(self, summary: dict):
        self.s = summary
        self.parts: list[str] = []

    def add(self, text: str) -> None:
        self.parts.append(text)

    def num(self, key: str, unit: str = "", digits: int = 4) -> str:
        """A number from the summary, tagged with its key, exact value and unit."""
        v = lookup(self.s, key)
        if v is None:
            return f'<span data-key="{_esc(key)}" data-value="null">–</span>'
        if isinstance(v, bool):
            return f'<span data-key="{_esc(key)}" data-value="{str(v).lower()}">{v}</span>'
        if isinstance(v, int):
            return f'<span data-key="{_esc(key)}" data-value="{v}">{v}</span>'
        shown = f"{v * UNIT_SCALE[unit]:.{digits}g}"
        u = _UNIT_TEXT.get(unit, unit)
        return (f'<span data-key="{_esc(key)}" data-value="{v!r}" data-unit="{unit}">'
                f'{shown}{" " + u if u else ""}</span>')

    def img(self, b64: str, alt: str) -> None:
        self.add(f'<p><img alt="{_esc(alt)}" src="data:image/png;base64,{b64}"></p>')


def _stats_table(p: _Page, rows: list[tuple[str, str]]) -> None:
    """Rows of ``(label, key prefix)`` of ErrorStats dicts."""
    has_rot = any(lookup(p.s, f"{k}.rotation_rms") is not None for _, k in rows)
    head = "<tr><th class=l>set</th><th>n</th><th>position RMS</th><th>position max</th>"
    head += "<th>position mean</th>" + ("<th>rotation RMS</th><th>rotation max</th>"
                                        if has_rot else "") + "</tr>"
    p.add("<table>" + head)
    for label, k in rows:
        cells = [p.num(f"{k}.n"), p.num(f"{k}.position_rms", "mm"),
                 p.num(f"{k}.position_max", "mm"), p.num(f"{k}.position_mean", "mm")]
        if has_rot:
            cells += [p.num(f"{k}.rotation_rms", "mrad"), p.num(f"{k}.rotation_max", "mrad")]
        p.add(f"<tr><td class=l>{_esc(label)}</td>" + "".join(f"<td>{c}</td>" for c in cells)
              + "</tr>")
    p.add("</table>")


def _data_figures(p: _Page, key: str, title: str) -> None:
    block = p.s["data"][key]
    names = [j["name"] for j in p.s.get("geometry", {}).get("joints", [])] or [
        f"q{i + 1}" for i in range(len(block["q"][0]))]
    p.img(plots.error_histograms(block, title), f"{title} error histograms")
    p.img(plots.per_pose_errors(block, title), f"{title} per-measurement errors")
    p.img(plots.errors_vs_joints(block, names, title), f"{title} errors against joints")


def _identifiability(p: _Page) -> None:
    s = p.s
    p.add("<h2>Identifiability</h2><table>")
    for label, key, unit in (("parameters estimated", "identifiability.parameters", ""),
                             ("numerical rank", "identifiability.rank", ""),
                             ("rank with generic data", "identifiability.expected_rank", ""),
                             ("condition number (scaled)", "identifiability.condition_number",
                              "")):
        p.add(f"<tr><td class=l>{label}</td><td>{p.num(key, unit)}</td></tr>")
    for o in ("O1", "O2", "O3", "O4", "O5"):
        p.add(f"<tr><td class=l>observability index {o}</td>"
              f"<td>{p.num(f'identifiability.observability.{o}')}</td></tr>")
    p.add("</table>")
    dirs = s["identifiability"].get("unidentifiable_directions", [])
    if dirs:
        p.add("<p>Unidentifiable directions (kept at their starting value):</p><ul>"
              + "".join(f"<li>{_esc(d)}</li>" for d in dirs) + "</ul>")
    else:
        p.add("<p>Every estimated parameter is identifiable from these data.</p>")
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
                  f"<td>{p.num(key + '.position_std_rms', 'um')}</td>"
                  f"<td>{p.num(key + '.position_std_max', 'um')}</td></tr>")
        p.add("</table>")
    p.img(plots.singular_values(s["identifiability"]["singular_values"],
                                s["identifiability"]["rank"]), "singular values")


def _parameters(p: _Page) -> None:
    p.add("<h2>Parameters</h2><p class=muted>Axis, tool and base parameters are deviations "
          "from the starting model (nominal 0). Lengths in mm, angles in mrad. Highlighted rows "
          "are not separately identifiable.</p><table><tr><th class=l>parameter</th>"
          "<th>nominal</th><th>calibrated</th><th>change</th><th>std. error</th>"
          "<th>identifiable</th></tr>")
    for i, row in enumerate(p.s["parameter_table"]):
        u = {"m": "mm", "rad": "mrad"}.get(row["unit"], "")
        cls = "" if row["identifiable"] else " class=bad"
        p.add(f"<tr{cls}><td class=l>{_esc(row['parameter'])}</td>"
              + "".join(f"<td>{p.num(f'parameter_table.{i}.{k}', u)}</td>"
                        for k in ("nominal", "calibrated", "change", "std_error"))
              + f"<td>{'yes' if row['identifiable'] else 'no'}</td></tr>")
    p.add("</table>")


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
              f"</td><td>{p.num(k + '.rank')}</td><td>{p.num(k + '.cv_position_rms', 'mm')}</td>"
              f"<td>{p.num(k + '.cv_position_max', 'mm')}</td>"
              f"<td>{p.num(k + '.fit_position_rms', 'mm')}</td>"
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
              f"<td>{held or _vec(p, k + '.position_std', 'mm')}</td>"
              f"<td>{held or _vec(p, k + '.rotation_std', 'mrad')}</td>"
              f"<td>{p.num(k + '.before.position_rms', 'mm', 3)}</td>"
              f"<td>{p.num(k + '.after.position_rms', 'mm', 3)}</td></tr>")
    p.add("</table>")


def _vec(p: _Page, key: str, unit: str) -> str:
    n = len(lookup(p.s, key))
    return "(" + ", ".join(p.num(f"{key}.{i}", unit, 6) for i in range(n)) + ")"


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
               f"<td>{p.num(k + '.point_change_m', 'mm')}</td>")
        ou = "mm" if j["type"] == "prismatic" else "mrad"
        p.add(f"<tr><td class=l>{_esc(j['name'])} ({_esc(j['type'])})</td>"
              f"<td class=l>{_vec(p, k + '.axis_nominal', '')}</td>"
              f"<td class=l>{_vec(p, k + '.axis_calibrated', '')}</td>"
              f"<td>{p.num(k + '.axis_change_rad', 'mrad')}</td>{pts}"
              f"<td>{p.num(k + '.offset_calibrated', ou)}</td></tr>")
    p.add("</table><table><tr><th class=l>frame</th><th class=l>position nominal</th>"
          "<th class=l>position calibrated</th><th>moved</th><th>rotated</th></tr>")
    for name in ("tool", "base"):
        k = f"geometry.{name}"
        p.add(f"<tr><td class=l>{name}</td><td class=l>{_vec(p, k + '.position_nominal', 'mm')}"
              f"</td><td class=l>{_vec(p, k + '.position_calibrated', 'mm')}</td>"
              f"<td>{p.num(k + '.position_change_m', 'mm')}</td>"
              f"<td>{p.num(k + '.rotation_change_rad', 'mrad')}</td></tr>")
    p.add("</table>")
    if g["markers"]:
        p.add("<table><tr><th class=l>marker</th><th class=l>nominal (tool frame)</th>"
              "<th class=l>calibrated</th><th>moved</th></tr>")
        for i, m in enumerate(g["markers"]):
            k = f"geometry.markers.{i}"
            p.add(f"<tr><td class=l>{_esc(m['name'])}{' (fixed)' if m['fixed'] else ''}</td>"
                  f"<td class=l>{_vec(p, k + '.position_nominal', 'mm')}</td>"
                  f"<td class=l>{_vec(p, k + '.position_calibrated', 'mm')}</td>"
                  f"<td>{p.num(k + '.change_m', 'mm')}</td></tr>")
        p.add("</table>")


def _convergence(p: _Page) -> None:
    s = p.s
    p.add(f"<h2>Convergence</h2><p>{p.num('iterations')} iterations, converged: "
          f"{p.num('converged')} ({_esc(s['message'])}); variance factor "
          f"{p.num('variance_factor')} (about 1 when the a priori sigmas are right).</p>")
    p.img(plots.convergence(s["history"]), "convergence")
    p.add("<table><tr><th>iteration</th><th>cost</th><th>step (scaled)</th></tr>")
    for i in range(len(s["history"])):
        p.add(f"<tr><td>{p.num(f'history.{i}.iteration')}</td>"
              f"<td>{p.num(f'history.{i}.cost')}</td><td>{p.num(f'history.{i}.step')}</td></tr>")
    p.add("</table>")


def _outliers(p: _Page) -> None:
    out = p.s["outliers"]
    p.add("<h2>Outliers</h2>")
    if not out:
        p.add("<p>No measurement's scaled residual exceeds the outlier threshold.</p>")
        return
    p.add("<table><tr><th>file line</th><th>scaled error (σ)</th></tr>")
    for i in range(len(out)):
        p.add(f"<tr><td>{p.num(f'outliers.{i}.row')}</td>"
              f"<td>{p.num(f'outliers.{i}.scaled_error')}</td></tr>")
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
    opts = {**s.get("options", {}), **s.get("cli_options", {})}
    for k, v in opts.items():
        p.add(f"<tr><td class=l>{_esc(k)}</td><td class=l><code>{_esc(v)}</code></td></tr>")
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
        p.add(f"<p class=headline>{'held-out' if held else 'calibration-set'} position error: "
              f"{p.num(before + '.position_rms', 'mm', 3)} RMS → "
              f"{p.num(after + '.position_rms', 'mm', 3)} RMS</p>")
        p.add("<h2>Errors</h2>")
        rows = [("calibration set, nominal", "before"), ("calibration set, calibrated", "after")]
        if held:
            rows += [("held-out set, nominal", "holdout.before"),
                     ("held-out set, calibrated", "holdout.after")]
        _stats_table(p, rows)
        _data_figures(p, "calibration", "calibration set")
        if held:
            _data_figures(p, "holdout", "held-out set")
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
        p.add(f"<p class=headline>position error: {p.num('errors.position_rms', 'mm', 3)} RMS, "
              f"max {p.num('errors.position_max', 'mm', 3)}</p><h2>Errors</h2>")
        _stats_table(p, [("data", "errors")])
        _data_figures(p, "calibration", "data")
    _inputs(p)
    p.add("</body></html>")
    return "\n".join(p.parts)
