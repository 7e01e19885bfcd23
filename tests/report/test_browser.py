"""The report opened in a real headless browser (issue 23 §3).

Playwright drives Debian's Chromium (``make browser`` installs it; ``.ci/run`` calls that
target), never a browser downloaded by Playwright itself.  Each report -- the tracker
demo's and the camera demo's -- must load with no console error and no request leaving the
file, show every figure (a loaded PNG whose screenshot is not one flat colour), draw the 3D
view into a WebGL canvas with content, and print to a PDF whose tables and figures fit the
page width (laid out as print media at the A4 page's printable width).

Where no Chromium can be found (``POECAL_CHROMIUM``, else ``chromium`` / ``chromium-browser``
on the PATH) or Playwright is not installed, the tests are skipped and say which.
"""

from __future__ import annotations

import io
import os
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

#: A4 at 96 CSS px per inch, less the report's 12 mm print margins (its @page rule).
A4_PRINTABLE_PX = (210 - 2 * 12) / 25.4 * 96

# Headless flags for a closed network (no background fetches), as root (no sandbox), and
# WebGL on the CPU (SwiftShader) where no GPU is.
_FLAGS = ["--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
          "--enable-unsafe-swiftshader", "--disable-background-networking",
          "--disable-component-update", "--disable-sync", "--no-first-run",
          "--disable-default-apps"]


def _chromium() -> str:
    exe = os.environ.get("POECAL_CHROMIUM") or shutil.which("chromium") \
        or shutil.which("chromium-browser")
    if not exe:
        pytest.skip("no Chromium on this machine: `make browser` installs Debian's chromium "
                    "(apt-get, as root or with sudo); POECAL_CHROMIUM names another")
    return exe


@pytest.fixture(scope="module")
def browser():
    sync_api = pytest.importorskip(
        "playwright.sync_api", reason="Playwright is not installed (pip install '.[test]')")
    exe = _chromium()
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=exe, args=_FLAGS)
        yield b
        b.close()


def _demo(tmp: Path, *extra: str) -> Path:
    from poecal.cli.main import main

    out = tmp / "out"
    assert main(["demo", "-q", "-o", str(out), *extra]) == 0
    return out / "report.html"


@pytest.fixture(scope="module", params=["tracker", "camera"])
def report(request, tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp(request.param)
    return _demo(tmp, "--camera") if request.param == "camera" else _demo(tmp)


class _Visit:
    """A page opened on one report, with what it logged and asked for."""

    def __init__(self, browser, path: Path, **context):
        self.context = browser.new_context(**context)
        self.errors: list[str] = []
        self.requests: list[str] = []
        self.context.route("**/*", self._route)
        self.page = self.context.new_page()
        self.page.on("console",
                     lambda m: self.errors.append(m.text) if m.type == "error" else None)
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.url = path.as_uri()
        self.page.goto(self.url, wait_until="load")

    def _route(self, route):
        url = route.request.url
        if url == self.url or url.startswith(("data:", "blob:")):
            route.continue_()
        else:
            self.requests.append(url)
            route.abort()

    def close(self) -> None:
        self.context.close()


@pytest.fixture
def visit(browser, report):
    v = _Visit(browser, report, viewport={"width": 1200, "height": 900})
    yield v
    v.close()


def _not_flat(png: bytes) -> float:
    """The share of pixels that differ from the most common colour of a screenshot."""
    from matplotlib import image

    rgb = image.imread(io.BytesIO(png), format="png")[..., :3].reshape(-1, 3)
    q = np.round(rgb * 255).astype(np.int64) @ np.array([1 << 16, 1 << 8, 1])
    _, counts = np.unique(q, return_counts=True)
    return 1.0 - counts.max() / q.size


def test_the_report_loads_with_no_console_error_and_nothing_from_the_network(visit):
    visit.page.wait_for_timeout(300)  # scripts after load (the 3D view's first frame)
    assert visit.errors == []
    assert visit.requests == []


def test_every_figure_is_a_loaded_image_with_content(visit):
    images = visit.page.locator("img")
    n = images.count()
    assert n >= 4
    for i in range(n):
        img = images.nth(i)
        width = img.evaluate("e => e.complete ? e.naturalWidth : 0")
        assert width > 100, f"image {i} did not load"
        img.scroll_into_view_if_needed()
        assert _not_flat(img.screenshot()) > 0.01, f"image {i} is blank"


def test_the_3d_view_draws_into_a_webgl_canvas(visit):
    page = visit.page
    view = page.locator(".js-plotly-plot")
    assert view.count() == 1, "no 3D view (a plotly graph) in the report"
    page.wait_for_function("() => document.querySelector('.js-plotly-plot canvas') !== null",
                           timeout=20000)
    assert page.evaluate(
        "() => [...document.querySelectorAll('.js-plotly-plot canvas')].some("
        "c => !!(c.getContext('webgl') || c.getContext('webgl2')))")
    view.scroll_into_view_if_needed()
    page.wait_for_timeout(500)
    shot = view.screenshot()
    # Points, arrows and axes drawn: far more than a blank scene's grid lines alone.
    assert _not_flat(shot) > 0.02
    # Its traces carry the data: points for every reading and both models' joint axes.
    names = page.evaluate("() => document.querySelector('.js-plotly-plot').data.map("
                          "t => t.name || '')")
    text = " ".join(names).lower()
    assert "nominal" in text and "calibrated" in text


def test_the_report_prints_to_pdf_with_every_table_and_figure_within_the_page(browser, report):
    v = _Visit(browser, report, viewport={"width": round(A4_PRINTABLE_PX), "height": 1000})
    try:
        page = v.page
        page.emulate_media(media="print")
        over = page.evaluate(
            """w => [...document.querySelectorAll('table, img, .js-plotly-plot')]
                 .map((e, i) => [e.tagName + '#' + i, e.getBoundingClientRect().right])
                 .filter(x => x[1] > w + 0.5)""", A4_PRINTABLE_PX)
        assert over == [], f"wider than the printed page ({A4_PRINTABLE_PX:.0f} px): {over}"
        assert page.evaluate("() => document.documentElement.scrollWidth") \
            <= A4_PRINTABLE_PX + 0.5
        # A table row is never split between two pages.
        rows = page.evaluate("() => [...document.querySelectorAll('tr')].map("
                             "r => getComputedStyle(r).breakInside)")
        assert rows and set(rows) == {"avoid"}
        pdf = page.pdf(prefer_css_page_size=True, print_background=True)
    finally:
        v.close()
    assert pdf.startswith(b"%PDF-")
    pages = len(re.findall(rb"/Type\s*/Page(?!s)", pdf))
    assert pages >= 2
    boxes = {tuple(float(x) for x in m.split()) for m in
             re.findall(rb"/MediaBox\s*\[\s*0\s+0\s+([\d.]+\s+[\d.]+)\s*\]", pdf)}
    assert len(boxes) == 1
    # A4 in points (210 x 297 mm at 72 pt per inch), as Chromium rounds it to whole pixels.
    np.testing.assert_allclose(boxes.pop(), (210 / 25.4 * 72, 297 / 25.4 * 72), atol=1.0)
    assert v.errors == [] and v.requests == []
