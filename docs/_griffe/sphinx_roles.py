"""Griffe extensions that make poecal's docstrings render in the MkDocs site.

poecal's docstrings are numpydoc with Sphinx roles (:func:`name`, :class:`~poecal.X`,
:mod:`poecal.io.measurements_csv`, :meth:, :attr:, :data:, :exc:) and ``#:`` comments
for constants and keys.  mkdocstrings reads neither, so three extensions (mkdocs.yml, the
python handler's ``extensions``) translate them once the package is loaded:

* :class:`CommentDocstrings`: a module or class attribute without a docstring of its own
  takes its ``#:`` comments as its docstring, as Sphinx's autodoc does: the ``#:`` lines
  right above the assignment, then a ``#:`` comment on its line (with the ``#:`` lines
  that continue it, those not above the next assignment).
* :class:`TypedDictKeys`: a ``TypedDict``'s keys (its bases' too) become an ``Attributes``
  section of its docstring, the summary JSON page's table of them.
* :class:`SphinxRoles`: RST's ``text::`` before a literal block becomes ``text:``, and
  each role becomes an autorefs cross-reference (``:func:`~a.b.f``` with the text
  ``f()``, ``:func:`a.b.f``` with ``a.b.f()``; ``:func:`!f``` plain code, as in
  Sphinx).  A name is resolved as Python
  would: absolute (``poecal.io.load_model``), else in the scope of the documented object
  (its own members, its class, its module with the module's imports, then the packages
  above: ``Measurements`` in ``poecal.data.kinds.base`` is ``poecal.data``'s), ``.name``
  relative to the module's package as in an import.

  The link goes to the path the API pages render the object under: a name of a public
  module's ``__all__`` (the ``public`` option: ``poecal``, ``poecal.io``, ...; of two,
  the one nearer the defining module: ``poecal.io.load_model`` before
  ``poecal.load_model``) is a required reference, so a page that fails to render it fails
  the strict build; a member of one (a method, a field) is optional, a link where it is
  rendered and plain code where not; anything else in poecal (a private module, a
  helper) is an optional reference to its canonical path (a format page renders some
  modules' docstrings).  A name outside poecal (``numpy.loadtxt``, ``datetime.datetime``,
  ``ValueError``) is plain code.  A name that resolves to nothing is a stale reference:
  a warning naming the file, the line, the documented object and the reference, which
  ``mkdocs build --strict`` turns into a failed build.  So is a name of a public
  module's ``__all__`` without a docstring (the pages would leave it out).

:func:`load_documented` loads the package as the site does (tests/test_docs.py checks its
stale references and docstrings without building the site).
"""

from __future__ import annotations

import builtins
import importlib.util
import re
import sys
from collections.abc import Iterator, Sequence

import griffe

logger = griffe.get_logger("poecal_docs")

#: A Sphinx cross-reference role; the target may wrap onto the next line.
ROLE = re.compile(
    r":(?:py:)?(?P<role>func|class|mod|meth|attr|data|exc|obj|const|type):"
    r"`(?P<tilde>[~!]?)(?P<target>[^`<]+?)(?:\s*<(?P<explicit>[^`>]+)>)?`")

#: The package whose names must resolve; anything else is another library's.
PACKAGE = "poecal"

#: The modules whose ``__all__`` the API pages render, by the path they render them under.
PUBLIC = ("poecal", "poecal.io", "poecal.models", "poecal.robots", "poecal.report",
          "poecal.errors", "poecal.numbers", "poecal.se3", "poecal.so3")


# -- the ``#:`` comments -----------------------------------------------------------------

def _comment(line: str) -> str | None:
    """The text of a line that is only a ``#:`` comment, else None."""
    s = line.strip()
    return s[2:].strip() if s.startswith("#:") else None


def comment_docstring(lines: Sequence[str], lineno: int, endlineno: int | None) -> str:
    """The ``#:`` comments of the assignment on lines ``lineno..endlineno`` (1-based)."""
    above: list[str] = []
    k = lineno - 2
    while k >= 0 and (text := _comment(lines[k])) is not None:
        above.insert(0, text)
        k -= 1
    if above and k >= 0 and re.search(r"\S.*\s#:", lines[k]):  # continues the name above
        above = above[-1:] if above[-1].endswith(":") else []
    trailing: list[str] = []
    last = (endlineno or lineno) - 1
    for line in {lineno - 1: None, last: None}:
        if m := re.search(r"\s#:\s?(.*)$", lines[line]):
            trailing.append(m.group(1).strip())
    if trailing:  # ``#:`` lines below continue it, but for what stands above the next name
        k, more = last + 1, []
        while k < len(lines) and (text := _comment(lines[k])) is not None:
            more.append(text)
            k += 1
        indent = len(lines[last]) - len(lines[last].lstrip())
        nxt = lines[k] if k < len(lines) else ""
        if not nxt.strip() or len(nxt) - len(nxt.lstrip()) < indent \
                or re.match(r"\s*(class|def|async|@)\b", nxt):
            trailing += more
        elif more and more[-1].endswith(":"):  # a heading of the names below: not ours
            trailing += more[:-1]
    return "\n".join(above + trailing).strip()


def _objects(obj: griffe.Object) -> Iterator[griffe.Object]:
    """``obj`` and everything defined in it (not what it imports)."""
    yield obj
    for member in obj.members.values():
        if not member.is_alias:
            yield from _objects(member)


class CommentDocstrings(griffe.Extension):
    """An attribute's ``#:`` comments as its docstring (module docstring)."""

    def on_package(self, *, pkg: griffe.Module, **kwargs: object) -> None:
        for obj in _objects(pkg):
            if not (obj.is_attribute and obj.docstring is None and obj.lineno):
                continue
            if obj.filepath not in obj.lines_collection:
                continue
            text = comment_docstring(obj.lines_collection[obj.filepath], obj.lineno,
                                     obj.endlineno)
            if text:
                obj.docstring = griffe.Docstring(text, lineno=obj.lineno, parent=obj)


def _is_typeddict(cls: griffe.Object) -> bool:
    if not cls.is_class:
        return False
    try:
        bases = [cls, *cls.mro()]
    except (ValueError, griffe.AliasResolutionError):
        bases = [cls]
    return any(str(b).split(".")[-1] == "TypedDict" for c in bases for b in c.bases)


def typeddict_keys(cls: griffe.Object) -> str:
    """A numpydoc ``Attributes`` section of a TypedDict's keys, its bases' first (as Python
    orders them), each with its annotation and ``#:`` comment; ``total=False`` keys say
    they are optional."""
    lines: list[str] = []
    for owner in [*reversed(cls.mro()), cls]:
        if not _is_typeddict(owner):
            continue
        optional = owner.keywords.get("total") == "False"
        for name, key in owner.members.items():
            if key.is_alias or not key.is_attribute or key.annotation is None:
                continue
            doc = key.docstring.value if key.docstring else ""
            if optional:
                doc = f"Optional (only when it applies). {doc}".strip()
            lines.append(f"{name} : {key.annotation}")
            lines += [f"    {line}" for line in (doc or "-").split("\n")]
    return "Attributes\n----------\n" + "\n".join(lines) if lines else ""


class TypedDictKeys(griffe.Extension):
    """A TypedDict's keys as an ``Attributes`` section of its docstring (the summary JSON
    page shows each dictionary as one table of its keys, inherited ones included)."""

    def on_package(self, *, pkg: griffe.Module, **kwargs: object) -> None:
        for obj in _objects(pkg):
            if _is_typeddict(obj) and not obj.name.startswith("_"):
                section = typeddict_keys(obj)
                if obj.docstring is None:
                    obj.docstring = griffe.Docstring("", lineno=obj.lineno, parent=obj)
                if section and "\nAttributes\n---" not in obj.docstring.value:
                    obj.docstring.value = f"{obj.docstring.value}\n\n{section}".strip()


# -- resolving a name ----------------------------------------------------------------------

def _members(obj: griffe.Object | griffe.Alias) -> dict:
    try:
        return obj.members
    except (griffe.AliasResolutionError, griffe.CyclicAliasError):
        return {}


def _final(obj: griffe.Object | griffe.Alias) -> griffe.Object | None:
    """The object an alias points to, None when that is outside the loaded packages."""
    try:
        return obj.final_target if obj.is_alias else obj
    except (griffe.AliasResolutionError, griffe.CyclicAliasError):
        return None


def _scopes(obj: griffe.Object | None) -> Iterator[griffe.Object]:
    """The documented object, then its parents up to the top-level package."""
    while obj is not None:
        yield obj
        obj = obj.parent


def _module(obj: griffe.Object) -> griffe.Object:
    return next(s for s in _scopes(obj) if s.is_module)


def _package(obj: griffe.Object) -> griffe.Object:
    """The package a relative name starts from: the module's own if it is one."""
    module = _module(obj)
    return module if module.is_init_module or module.parent is None else module.parent


def _listed_attribute(cls: griffe.Object, name: str) -> bool:
    """A name a class's numpydoc ``Attributes`` section lists but the class does not assign."""
    if not cls.is_class or cls.docstring is None:
        return False
    section = re.search(r"^Attributes\n-+\n(.*?)(?:^\S.*\n-+\n|\Z)", cls.docstring.value,
                        re.M | re.S)
    return bool(section and re.search(rf"^(?:\w+, )*{re.escape(name)}\b", section.group(1),
                                      re.M))


def _walk(start: griffe.Object | griffe.Alias, parts: list[str]) -> tuple[object, str]:
    """Follow ``parts`` down from ``start``: (object, "") or (None, why)."""
    current = start
    for part in parts:
        target = _final(current)
        if target is None:  # an import of another library (``np.linalg``)
            return None, "external"
        members = _members(target)
        if part in members:
            current = members[part]
        elif _listed_attribute(target, part):
            return target, ""  # documented in the class's docstring: the class it is
        else:
            return None, f"{target.path} has no member {part!r}"
    return current, ""


def _external(head: str) -> bool:
    """A builtin name or a top-level module other than poecal (``np``: numpy's usual name)."""
    if hasattr(builtins, head) or head in sys.stdlib_module_names or head in ("np", "cv2"):
        return True
    try:
        return importlib.util.find_spec(head) is not None
    except (ImportError, ValueError):
        return False


def resolve(obj: griffe.Object, name: str, collection: griffe.ModulesCollection
            ) -> tuple[object, str]:
    """The object ``name`` refers to in ``obj``'s docstring: (object, ""), (None, "external")
    for another library's name, or (None, why) for a stale one."""
    name = re.sub(r"\s+", "", name).removesuffix("()")
    if name.startswith("."):  # relative as in an import: ``.x`` is a sibling of the module
        base = _package(obj)
        for _ in range(len(name) - len(name.lstrip(".")) - 1):
            base = base.parent or base
        return _walk(base, name.lstrip(".").split("."))
    head, *rest = name.split(".")
    if head in collection.members:
        return _walk(collection.members[head], rest)
    for scope in _scopes(obj):
        if head in (members := _members(scope)):
            return _walk(members[head], rest)
    if _external(head):
        return None, "external"
    return None, f"{head!r} is not defined in {_module(obj).path} or the packages above it"


# -- where the site renders an object --------------------------------------------------------

def _shared(a: str, b: str) -> int:
    n = 0
    for x, y in zip(a.split("."), b.split("."), strict=False):
        if x != y:
            break
        n += 1
    return n


def public_paths(collection: griffe.ModulesCollection, public: Sequence[str]) -> dict[str, str]:
    """Canonical path -> the path the API pages render it under, for each public module and
    each name of its ``__all__``."""
    paths: dict[str, str] = {}

    def offer(canonical: str, path: str) -> None:
        old = paths.get(canonical)
        if old is None or _shared(path, canonical) > _shared(old, canonical):
            paths[canonical] = path

    for rendered in public:
        try:
            module = _final(collection.get_member(rendered))
        except KeyError:
            logger.warning(f"poecal_docs: public module {rendered!r} not found")
            continue
        if module is None:
            continue
        offer(module.canonical_path, rendered)
        for name in module.exports or ():
            member = _members(module).get(str(name))
            target = None if member is None else _final(member)
            if target is not None:
                offer(target.canonical_path, f"{rendered}.{name}")
    return paths


def undocumented(collection: griffe.ModulesCollection, public: Sequence[str]) -> list[str]:
    """The names of the public modules' ``__all__`` without a docstring (the API pages would
    leave them out: ``show_if_no_docstring`` is off)."""
    found = []
    for rendered in public:
        module = _final(collection.get_member(rendered))
        for name in module.exports or ():
            member = _members(module).get(str(name))
            target = None if member is None else _final(member)
            if target is not None and not (target.docstring and target.docstring.value.strip()):
                found.append(f"{target.relative_filepath}:{target.lineno}: public name "
                             f"{rendered}.{name} has no docstring (nor a #: comment)")
    return found


def reference(target: object, public: dict[str, str], title: str) -> str:
    """Markdown for a link to ``target`` (resolved) with ``title`` as its text."""
    final = _final(target)
    if final is None or final.canonical_path.split(".")[0] != PACKAGE:
        return f"`{title}`"
    canonical = final.canonical_path
    if canonical in public:
        return f"[`{title}`][{public[canonical]}]"
    for owner in _scopes(final.parent):  # a member of a public object: optional
        if owner.canonical_path in public:
            rest = canonical[len(owner.canonical_path):]
            private = any(p.startswith("_") and not p.startswith("__")
                          for p in rest.split(".") if p)
            if not private:
                canonical = public[owner.canonical_path] + rest
            break
    return f'<autoref identifier="{canonical}" optional>`{title}`</autoref>'


def rewrite(obj: griffe.Object, text: str, collection: griffe.ModulesCollection,
            public: dict[str, str], report: list[str]) -> str:
    """``text`` (a docstring of ``obj``) with its roles as autorefs; stale ones to ``report``."""

    def replace(m: re.Match) -> str:
        name = re.sub(r"\s+", "", m["explicit"] or m["target"])
        if m["explicit"]:
            title = re.sub(r"\s+", " ", m["target"]).strip()
        elif m["tilde"] == "~":
            title = name.removesuffix("()").split(".")[-1]
        else:
            title = name.removesuffix("()").lstrip(".")
        if m["role"] in ("func", "meth") and not title.endswith("()") and not m["explicit"]:
            title += "()"
        target, why = resolve(obj, name, collection)
        if m["tilde"] == "!":  # Sphinx's "do not link"
            return f"`{title}`"
        if target is not None:
            return reference(target, public, title)
        if why != "external":
            line = (obj.docstring.lineno or 0) + text.count("\n", 0, m.start())
            report.append(f"{obj.relative_filepath}:{line}: in the docstring of {obj.path}: "
                          f"stale reference {m[0]!r}: {why}")
        return f"`{title}`"

    return ROLE.sub(replace, text)


def rst_literals(text: str) -> str:
    """RST's literal-block marker as Markdown reads it: ``Schema::`` before an indented block
    is ``Schema:`` (the block is code in both), ``text ::`` is ``text``, a lone ``::`` goes."""
    text = re.sub(r"(?m)^[ \t]*::[ \t]*\n(?=\n)", "", text)
    text = re.sub(r"(?m)(\S) ::$(?=\n\n[ \t]+\S)", r"\1", text)
    return re.sub(r"(?m)(\S)::$(?=\n\n[ \t]+\S)", r"\1:", text)


class SphinxRoles(griffe.Extension):
    """Sphinx roles in every docstring of the package as autorefs (module docstring)."""

    def __init__(self, public: Sequence[str] = PUBLIC) -> None:
        super().__init__()
        self.public = tuple(public)
        self.warnings: list[str] = []

    def on_package(self, *, pkg: griffe.Module, loader: griffe.GriffeLoader,
                   **kwargs: object) -> None:
        if pkg.name != PACKAGE:
            return
        public = public_paths(loader.modules_collection, self.public)
        for message in undocumented(loader.modules_collection, self.public):
            logger.warning(message)
            self.warnings.append(message)
        for obj in _objects(pkg):
            if obj.docstring is not None and "::" in obj.docstring.value:
                obj.docstring.value = rst_literals(obj.docstring.value)
            if obj.docstring is not None and "`" in obj.docstring.value:
                found: list[str] = []
                obj.docstring.value = rewrite(obj, obj.docstring.value,
                                              loader.modules_collection, public, found)
                for message in found:
                    logger.warning(message)
                self.warnings.extend(found)


def load_documented(search_paths: Sequence[str]) -> tuple[griffe.Module, list[str]]:
    """poecal loaded with the three extensions, as the site loads it, and the warnings the
    build would give (stale references, undocumented public names)."""
    roles = SphinxRoles()
    extensions = griffe.load_extensions(CommentDocstrings(), TypedDictKeys(), roles)
    pkg = griffe.load(PACKAGE, search_paths=list(search_paths), extensions=extensions,
                      docstring_parser="numpy")
    return pkg, roles.warnings
