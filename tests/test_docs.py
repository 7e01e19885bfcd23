"""The documentation site (mkdocs.yml, docs/): every public name documented and on an API
page, every format page in the nav, no stale cross-reference in a docstring, and the
strict build itself with its inventory of every public name.

The docstrings are read as the site reads them: griffe with the extensions of
docs/_griffe/sphinx_roles.py (``#:`` comments as attribute docstrings, TypedDict keys,
Sphinx roles as cross-references), without building the site; one test builds it.
"""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
import time
import types
import zlib
from pathlib import Path

import pytest
import yaml

import poecal
import poecal.io

griffe = pytest.importorskip("griffe")

#: The format pages (docs/formats/), one per file format.
FORMAT_PAGES = ("measurements-csv", "model-yaml", "cell", "camera", "target", "summary-json",
                "targets-csv", "cartesian-csv", "tracker-join", "rosbag", "dh-table", "urdf",
                "exports")

#: A ``::: identifier`` directive and the options block under it.
DIRECTIVE = re.compile(r"^::: ([\w.]+)\n((?:    .*\n)*)", re.M)


def _extensions(root: Path):
    spec = importlib.util.spec_from_file_location(
        "poecal_docs_sphinx_roles", root / "docs" / "_griffe" / "sphinx_roles.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def roles(root):
    return _extensions(root)


@pytest.fixture(scope="module")
def documented(root, roles):
    """(package, the build's warnings): poecal as the site loads it."""
    return roles.load_documented([str(root / "src")])


def _final(obj):
    return obj.final_target if obj.is_alias else obj


def _public_names() -> list[tuple[str, str]]:
    """(module path, name) of every name of poecal.__all__ and poecal.io.__all__."""
    return [("poecal", n) for n in poecal.__all__] + [("poecal.io", n) for n in poecal.io.__all__]


def _directives(root: Path) -> dict[str, list[str]]:
    """Identifier -> the options text of each ``:::`` of docs/api/*.md."""
    found: dict[str, list[str]] = {}
    for page in sorted((root / "docs" / "api").glob("*.md")):
        for m in DIRECTIVE.finditer(page.read_text(encoding="utf-8")):
            found.setdefault(m.group(1), []).append(m.group(2))
    return found


def _nav_files(nav) -> list[str]:
    if isinstance(nav, str):
        return [nav]
    if isinstance(nav, list):
        return [f for item in nav for f in _nav_files(item)]
    if isinstance(nav, dict):
        return [f for value in nav.values() for f in _nav_files(value)]
    return []


def _mkdocs_config(root: Path) -> dict:
    return yaml.safe_load((root / "mkdocs.yml").read_text(encoding="utf-8"))


def test_every_public_name_has_a_docstring(roles, documented):
    """Of poecal.__all__, poecal.io.__all__ and the other modules the API pages render
    (roles.PUBLIC: poecal.models, poecal.robots, ...)."""
    pkg, _ = documented
    collection = pkg.modules_collection
    missing = []
    for rendered in roles.PUBLIC:
        module = _final(collection.get_member(rendered))
        for name in module.exports:
            obj = _final(module.members[name])
            doc = obj.docstring.value.strip() if obj.docstring else ""
            if not doc:
                missing.append(f"{rendered}.{name} ({obj.kind.value}, {obj.relative_filepath})")
    assert not missing, "public names without a docstring (or #: comment): " + ", ".join(missing)


def _shadowed(pkg, module_path: str, name: str) -> str | None:
    """Where a public name that griffe takes for the submodule of the same name (the
    function ``poecal.io.cartesian_csv``) is documented: its defining path; else None."""
    value = getattr(importlib.import_module(module_path), name)
    obj = _final(pkg.modules_collection.get_member(f"{module_path}.{name}"))
    if obj.is_module and not isinstance(value, types.ModuleType):
        return f"{value.__module__}.{value.__qualname__}"
    return None


def test_every_public_name_is_on_an_api_page(root, documented):
    pkg, _ = documented
    directives = _directives(root)
    missing = []
    for module_path, name in _public_names():
        obj = _final(pkg.modules_collection.get_member(f"{module_path}.{name}"))
        if shadowed := _shadowed(pkg, module_path, name):
            if shadowed not in directives:
                missing.append(f"{module_path}.{name} (as {shadowed})")
            continue
        direct = f"{module_path}.{name}" in directives
        # ``::: module`` renders its __all__ unless ``members: false``; not its submodules
        whole = any("members: false" not in options
                    for options in directives.get(module_path, []))
        if not (direct or (whole and not obj.is_module)):
            missing.append(f"{module_path}.{name}")
    assert not missing, "public names no docs/api/*.md page renders: " + ", ".join(missing)


def test_every_api_directive_names_an_existing_object(root, documented):
    pkg, _ = documented
    for identifier in _directives(root):
        assert pkg.modules_collection.get_member(identifier) is not None, identifier


def test_the_docstrings_give_no_warning(documented):
    """No stale cross-reference, no undocumented public name: what --strict refuses."""
    _, warnings = documented
    assert warnings == [], "\n".join(warnings)


def test_every_format_page_exists_and_is_in_the_nav(root):
    nav = set(_nav_files(_mkdocs_config(root)["nav"]))
    for page in FORMAT_PAGES:
        path = f"formats/{page}.md"
        assert (root / "docs" / path).is_file(), path
        assert path in nav, f"{path} is not in mkdocs.yml's nav"
    assert "formats.md" in nav  # the formats' overview, which links each page
    overview = (root / "docs" / "formats.md").read_text(encoding="utf-8")
    for page in FORMAT_PAGES:
        assert f"(formats/{page}.md)" in overview, page


def test_every_page_is_in_the_nav_and_every_nav_entry_exists(root):
    nav = _nav_files(_mkdocs_config(root)["nav"])
    docs = root / "docs"
    pages = {p.relative_to(docs).as_posix() for p in docs.rglob("*.md")
             if "_griffe" not in p.parts}
    assert sorted(set(nav)) == sorted(pages)
    assert len(nav) == len(set(nav))


def test_a_format_page_renders_its_modules_docstring(root):
    text = (root / "docs" / "formats" / "measurements-csv.md").read_text(encoding="utf-8")
    assert "::: poecal.io.measurements_csv\n    options:\n      members: false" in text


# -- the extensions on their own -------------------------------------------------------------

def test_comment_docstrings_above_trailing_and_continued(roles):
    lines = [
        "#: Above, first line",
        "#: and second.",
        "A = 1",
        "B = 2  #: trailing",
        "#: continued",
        "",
        "class K:",
        "    x: int  #: its own",
        "    #: a heading of the names below:",
        "    y: int  #: y's",
        "    z: int",
    ]
    assert roles.comment_docstring(lines, 3, 3) == "Above, first line\nand second."
    assert roles.comment_docstring(lines, 4, 4) == "trailing\ncontinued"
    assert roles.comment_docstring(lines, 8, 8) == "its own"
    assert roles.comment_docstring(lines, 10, 10) == "a heading of the names below:\ny's"
    assert roles.comment_docstring(lines, 11, 11) == ""


def test_rst_literal_block_markers(roles):
    assert roles.rst_literals("Schema::\n\n    a: 1\n") == "Schema:\n\n    a: 1\n"
    assert roles.rst_literals("Schema ::\n\n    a: 1\n") == "Schema\n\n    a: 1\n"
    assert roles.rst_literals("Text.\n\n::\n\n    a: 1\n") == "Text.\n\n\n    a: 1\n"
    assert roles.rst_literals("a C++ name std::\nvector") == "a C++ name std::\nvector"


def _rewritten(roles, pkg, where: str, text: str) -> tuple[str, list[str]]:
    collection = pkg.modules_collection
    public = roles.public_paths(collection, roles.PUBLIC)
    report: list[str] = []
    obj = _final(collection.get_member(where))
    return roles.rewrite(obj, text, collection, public, report), report


def test_roles_become_links_to_the_public_path(roles, documented):
    pkg, _ = documented
    text, report = _rewritten(roles, pkg, "poecal.io.measurements_csv.load_joints",
                              ":func:`load_measurements` and :class:`~poecal.RobotModel`, "
                              ":class:`poecal.errors.DataError`")
    assert report == []
    assert text == ("[`load_measurements()`][poecal.io.load_measurements] and "
                    "[`RobotModel`][poecal.RobotModel], [`poecal.errors.DataError`]"
                    "[poecal.errors.DataError]")


def test_a_member_or_a_private_object_is_an_optional_link(roles, documented):
    pkg, _ = documented
    text, report = _rewritten(roles, pkg, "poecal.io.measurements_csv",
                              ":meth:`RobotModel.with_offsets_folded` "
                              ":mod:`poecal.io.csv_table`")
    assert report == []
    assert text == (
        '<autoref identifier="poecal.RobotModel.with_offsets_folded" optional>'
        "`RobotModel.with_offsets_folded()`</autoref> "
        '<autoref identifier="poecal.io.csv_table" optional>`poecal.io.csv_table`</autoref>')


def test_another_librarys_name_is_plain_code(roles, documented):
    pkg, _ = documented
    text, report = _rewritten(roles, pkg, "poecal.io.measurements_csv",
                              ":func:`numpy.loadtxt`, :class:`datetime.datetime`, "
                              ":exc:`ValueError`, :func:`np.linalg.solve`")
    assert report == []
    assert text == "`numpy.loadtxt()`, `datetime.datetime`, `ValueError`, `np.linalg.solve()`"


def test_a_stale_reference_is_reported_with_its_docstring(roles, documented):
    pkg, _ = documented
    text, report = _rewritten(roles, pkg, "poecal.io.measurements_csv.load_joints",
                              "see :func:`load_measurementz` and :class:`poecal.NoSuch`")
    assert text == "see `load_measurementz()` and `poecal.NoSuch`"
    assert len(report) == 2
    assert "in the docstring of poecal.io.measurements_csv.load_joints" in report[0]
    assert "src/poecal/io/measurements_csv.py" in report[0]
    assert ":func:`load_measurementz`" in report[0]
    assert "poecal has no member 'NoSuch'" in report[1]


def test_a_typeddict_lists_its_keys_with_its_bases(documented):
    pkg, _ = documented
    doc = pkg["calibration.schema.ErrorsDict"].docstring.value
    section = doc.split("Attributes\n----------\n", 1)[1]
    names = re.findall(r"^(\w+) : ", section, re.M)
    assert names[0] == "position"  # from the private base: required
    assert "rotation" in names
    assert "Optional (only when it applies)" in section.split("rotation : ", 1)[1]


# -- the site itself ---------------------------------------------------------------------------

def _inventory(path: Path) -> dict[str, str]:
    """Name -> line of a Sphinx objects.inv (4 header lines, then zlib)."""
    data = path.read_bytes()
    header = data.split(b"\n", 4)
    assert header[0] == b"# Sphinx inventory version 2"
    assert b"zlib" in header[3]
    body = zlib.decompress(header[4]).decode("utf-8")
    return {line.split(" ", 1)[0]: line for line in body.splitlines() if line.strip()}


def test_the_strict_build_succeeds_and_lists_every_public_name(root, tmp_path, documented):
    pytest.importorskip("mkdocs")
    pytest.importorskip("mkdocstrings_handlers.python")
    site = tmp_path / "site"
    start = time.perf_counter()
    # Not --quiet: it drops warnings before --strict counts them (mkdocs 1.6), so a strict
    # quiet build passes whatever is broken.
    r = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict",
                        "--config-file", str(root / "mkdocs.yml"), "--site-dir", str(site)],
                       cwd=root, capture_output=True, text=True, timeout=300)
    seconds = time.perf_counter() - start
    assert r.returncode == 0 and "WARNING" not in r.stderr, r.stdout + r.stderr
    assert seconds < 120, f"the docs build took {seconds:.0f} s"
    inventory = _inventory(site / "objects.inv")
    pkg, _ = documented
    missing = [f"{m}.{n}" for m, n in _public_names()
               if (_shadowed(pkg, m, n) or f"{m}.{n}") not in inventory]
    assert not missing, "not in objects.inv: " + ", ".join(missing)
    assert inventory["poecal.calibrate"].split(" ")[1] == "py:function"
    assert inventory["poecal.io.measurements_csv"].split(" ")[3].startswith(
        "formats/measurements-csv/")
    for page in FORMAT_PAGES:
        assert (site / "formats" / page / "index.html").is_file(), page
