"""What a package index shows: the README's links work there, the licence ships."""

from __future__ import annotations

import re
import tomllib

#: Markdown inline links/images ``[text](target)`` and reference definitions ``[x]: target``.
_INLINE = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)")
_REFERENCE = re.compile(r"^\s{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s|$)", re.M)
_HTML = re.compile(r"<(?:a|img)\b[^>]*\b(?:href|src)\s*=\s*[\"']([^\"']+)", re.I)
_ABSOLUTE = re.compile(r"^(?:https?://|mailto:|#)")


def relative_links(markdown: str) -> list[str]:
    """Link targets a package index page would break (relative to the repository)."""
    text = re.sub(r"```.*?```", "", markdown, flags=re.S)  # code blocks are not links
    text = re.sub(r"`[^`\n]*`", "", text)
    targets = _INLINE.findall(text) + _REFERENCE.findall(text) + _HTML.findall(text)
    return [t for t in targets if not _ABSOLUTE.match(t)]


def test_the_link_finder_finds_relative_links():
    assert relative_links("see [the method](docs/method.md) and ![fig](a.png)") == [
        "docs/method.md", "a.png"]
    assert relative_links("[ref]: ../x.md\n<a href='LICENSE'>l</a>") == ["../x.md", "LICENSE"]
    assert relative_links("[doi](https://doi.org/1) [top](#quick-start) `[a](b)`") == []


def test_readme_has_no_relative_links(root):
    assert relative_links((root / "README.md").read_text(encoding="utf-8")) == []


def test_the_licence_is_declared_and_shipped(root):
    meta = tomllib.loads((root / "pyproject.toml").read_text())["project"]
    assert meta["license"] == "MIT"
    assert meta["license-files"] == ["LICENSE"]
    text = (root / "LICENSE").read_text()
    assert text.startswith("MIT License") and "WITHOUT WARRANTY OF ANY KIND" in text
    build = tomllib.loads((root / "pyproject.toml").read_text())["build-system"]
    assert "setuptools>=77" in build["requires"]  # license-files needs PEP 639 support


def test_classifiers_match_requires_python(root):
    meta = tomllib.loads((root / "pyproject.toml").read_text())["project"]
    lowest = meta["requires-python"].removeprefix(">=")
    versions = [c.rsplit(" ", 1)[-1] for c in meta["classifiers"]
                if re.fullmatch(r"Programming Language :: Python :: 3\.\d+", c)]
    assert versions and min(versions, key=lambda v: tuple(map(int, v.split(".")))) == lowest
    assert not any(c.startswith("License ::") for c in meta["classifiers"])  # PEP 639
    assert meta["keywords"]


def test_the_readme_names_every_optional_extra_with_what_it_installs(root):
    extras = tomllib.loads((root / "pyproject.toml").read_text())["project"][
        "optional-dependencies"]
    readme = (root / "README.md").read_text(encoding="utf-8")
    section = readme.split("## Installing poecal as a tool", 1)[1].split("\n## ", 1)[0]
    rows = dict(re.findall(r"^\| `([a-z]+)` \| ([^|]+) \|", section, re.M))
    assert set(rows) == set(extras) - {"test"}
    for name, packages in rows.items():
        wanted = {re.split(r"[<>=\[ ]", r, maxsplit=1)[0].lower() for r in extras[name]}
        assert {p.strip().lower() for p in packages.split(",")} == wanted, name


def test_poecal_version_is_the_projects(root, cli):
    want = tomllib.loads((root / "pyproject.toml").read_text())["project"]["version"]
    r = cli("--version")
    assert (r.code, r.out.strip()) == (0, f"poecal {want}")
