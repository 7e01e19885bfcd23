"""Parsing YAML and JSON model documents strictly: every failure a one-line ModelError.

Used by :func:`poecal.io._schema.read_document`.  Stricter than ``json.loads`` and
``yaml.safe_load``: a key given twice in one mapping is an error naming the key (and,
for YAML, both lines; for JSON the second line), an integer too long for Python
to convert and nesting too deep to parse are errors, not tracebacks.  YAML
additionally reads exponents without a decimal point or a sign (``89e-3``, ``1E5``,
``1.0e3``, YAML 1.2's floats) as numbers; YAML 1.1 (PyYAML) reads them as text.

``parse_yaml(..., opencv=True)`` also reads OpenCV's FileStorage YAML (for
:mod:`poecal.io.camera_file`): a mapping tagged ``!!opencv-matrix`` (or another
``!!opencv-...`` tag) is an :class:`OpencvMatrix`, and OpenCV's own header line
``%YAML:1.0`` (which YAML parsers refuse) is read as ``%YAML 1.0``.  Without it nothing
changes: those tags are errors, as every unknown tag is.
"""

from __future__ import annotations

import functools
import json
import re
import sys
from typing import Any

from poecal.errors import ModelError

__all__ = ["parse_json", "parse_yaml", "yaml_dumper", "OpencvMatrix"]


class _DuplicateKey(Exception):
    def __init__(self, key: str):
        self.key = key


def _json_pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:
            raise _DuplicateKey(k)
        out[k] = v
    return out


def parse_json(text: str, source: str) -> Any:
    """The JSON document ``text`` (read from ``source``); every failure a one-line ModelError."""
    try:
        return json.loads(text, object_pairs_hook=_json_pairs)
    except json.JSONDecodeError as e:
        raise ModelError(f"invalid JSON: {e.msg}", source=source,
                         where=f"line {e.lineno}") from None
    except _DuplicateKey as e:
        lines = _duplicate_lines(text, e.key)
        also = f"also line {lines[0]}; " if lines else ""
        raise ModelError(f"duplicate key {e.key!r} ({also}a key may appear once in a mapping)",
                         source=source, where=f"line {lines[1]}" if lines else None) from None
    except RecursionError:
        raise ModelError("invalid JSON: lists or mappings nested too deeply", source=source
                         ) from None
    except ValueError:  # Python's limit on the digits of an int
        raise ModelError("invalid JSON: an integer is too long to read (over "
                         f"{sys.get_int_max_str_digits()} digits)", source=source) from None


def _duplicate_lines(text: str, key: str) -> tuple[int, int] | None:
    """The lines of the first two places ``key`` is written as a key of one JSON object
    (the hook knows no positions): each ``"key":`` with the object it is in, found by
    a scan of the braces outside strings."""
    at = [m.start() for m in re.finditer(re.escape(json.dumps(key)) + r"\s*:", text)]
    owner: dict[int, int] = {}  # offset of a "key": -> offset of its object's brace
    stack: list[int] = []
    wanted, k, i, n = set(at), 0, 0, len(text)
    while i < n and k < len(at):
        c = text[i]
        if i in wanted:
            owner[i] = stack[-1] if stack else -1
            k += 1
        if c == '"':  # skip the string
            i += 1
            while i < n and text[i] != '"':
                i += 2 if text[i] == "\\" else 1
        elif c == "{":
            stack.append(i)
        elif c == "}" and stack:
            stack.pop()
        i += 1
    first: dict[int, int] = {}
    for off in at:
        if off in owner and owner[off] in first:
            line = text.count("\n", 0, first[owner[off]]) + 1
            return line, text.count("\n", 0, off) + 1
        first.setdefault(owner.get(off, -2), off)
    return None


def _yaml_loader():
    """A SafeLoader that refuses duplicate keys and too-long integers, and reads floats
    without a decimal point (``89e-3``) the way YAML 1.2 does."""
    import yaml
    from yaml.constructor import ConstructorError

    class Loader(yaml.SafeLoader):
        def construct_mapping(self, node, deep=False):
            if isinstance(node, yaml.MappingNode):
                seen: dict[Any, Any] = {}
                for key_node, _ in node.value:
                    if key_node.tag == "tag:yaml.org,2002:merge":
                        continue
                    key = self.construct_object(key_node, deep=True)
                    try:
                        first = seen.setdefault(key, key_node)
                    except TypeError:  # unhashable: the base class says so
                        continue
                    if first is not key_node:
                        raise ConstructorError(
                            None, None, f"duplicate key {key!r} (also line "
                            f"{first.start_mark.line + 1}; a key may appear once in a mapping)",
                            key_node.start_mark)
            return super().construct_mapping(node, deep=deep)

        def construct_yaml_int(self, node):
            try:
                return super().construct_yaml_int(node)
            except ValueError:  # Python's limit on the digits of an int
                raise ConstructorError(None, None, f"an integer of {len(node.value)} digits "
                                       "is too long to read", node.start_mark) from None

    Loader.add_constructor("tag:yaml.org,2002:int", Loader.construct_yaml_int)
    Loader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT, list("-+0123456789."))
    return Loader


_FLOAT = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$")


@functools.cache
def yaml_dumper():
    """A SafeDumper that quotes text the loader of :func:`parse_yaml` would read as a float
    (a name ``"89e3"``), so that what it writes reads back the same."""
    import yaml

    class Dumper(yaml.SafeDumper):
        pass

    Dumper.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT, list("-+0123456789."))
    return Dumper


class OpencvMatrix(dict):
    """A mapping OpenCV's FileStorage YAML tags ``!!opencv-matrix`` (``rows``, ``cols``,
    ``dt``, ``data``); ``kind`` is what follows ``opencv-`` in the tag (``matrix``,
    ``nd-matrix``, ...)."""

    kind = "matrix"


def parse_yaml(text: str, source: str, *, opencv: bool = False) -> Any:
    """The YAML document ``text`` (read from ``source``); every failure a one-line ModelError.

    ``opencv``: read OpenCV's FileStorage YAML too (the module docstring)."""
    import yaml

    if opencv and text.startswith("%YAML:"):
        text = "%YAML " + text[len("%YAML:"):]  # same length: the lines stay where they were
    try:
        return yaml.load(text, Loader=_opencv_loader() if opencv else _loader())  # noqa: S506
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else None
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise ModelError(f"invalid YAML: {problem}", source=source, where=where) from None
    except RecursionError:
        raise ModelError("invalid YAML: lists or mappings nested too deeply", source=source
                         ) from None


@functools.cache
def _loader():
    return _yaml_loader()


@functools.cache
def _opencv_loader():
    """:func:`_loader` reading every ``!!opencv-...`` tag as an :class:`OpencvMatrix`."""
    import yaml
    from yaml.constructor import ConstructorError

    class Loader(_loader()):
        pass

    def construct(loader, suffix: str, node) -> OpencvMatrix:
        if not isinstance(node, yaml.MappingNode):
            raise ConstructorError(None, None, f"!!opencv-{suffix} must tag a mapping (rows, "
                                   "cols, dt, data)", node.start_mark)
        m = OpencvMatrix(loader.construct_mapping(node, deep=True))
        m.kind = suffix
        return m

    Loader.add_multi_constructor("tag:yaml.org,2002:opencv-", construct)
    return Loader
