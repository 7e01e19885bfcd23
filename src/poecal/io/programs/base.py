"""What every robot-program reader shares: the targets it finds, and the text edits that
write them back without touching another byte.

A program is read as bytes and decoded as Latin-1, one character per byte, so that the
text written back (encoded as Latin-1 again) is the original byte for byte outside the
numbers that changed -- whatever the file's real encoding (UTF-8, Windows-1252) and line
endings (LF, CRLF, CR).  A reader (:mod:`~poecal.io.programs.urscript`,
:mod:`~poecal.io.programs.rapid`, :mod:`~poecal.io.programs.krl`) finds each target's
numbers as :class:`Field` spans of that text; :func:`edited` replaces spans, and
:func:`with_header` adds the header comment.

Numbers are written back by :func:`number_text`: fixed notation, with as many decimals as
the original literal had, and at least the quantity's resolution (the reader says which:
``MIN_DECIMALS``), so a corrected target is never rounded back onto the uncorrected one.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from poecal.errors import DataError
from poecal.lie import so3

__all__ = ["Field", "ProgramTarget", "Program", "decode", "encode", "line_of", "masked",
           "number_text", "edited", "with_header", "line_ending", "NUMBER", "MIN_DECIMALS",
           "nearest_rotvec", "nearest_quaternion", "nearest_zyx_deg", "zyx_deg_matrix",
           "quaternion_wxyz_matrix", "rotvec_matrix"]

#: A numeric literal of the languages read here (``-12``, ``.5``, ``1.5E+02``, ``9E9``).
NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"

#: The fewest decimals written for a quantity, whatever the original literal had:
#: 0.1 µm in mm and in m, 0.02 µrad in degrees, 0.1 µrad in rad, 0.02 µrad in a quaternion.
MIN_DECIMALS = {"mm": 4, "m": 7, "deg": 6, "rad": 7, "quaternion": 8}


@dataclass(frozen=True)
class Field:
    """One number of a program file, as written.

    Attributes
    ----------
    file : str
        The key of the file in :attr:`Program.texts`.
    start, end : int
        Character (= byte) offsets of the literal in that text.
    text : str
        The literal as written (``"500"``, ``"-0.7071068"``, ``"1.5E+02"``).
    """

    file: str
    start: int
    end: int
    text: str


Branch = Literal["continuity", "configuration"]


@dataclass(frozen=True, eq=False)
class ProgramTarget:
    """One target of a robot program: a Cartesian pose or a joint target.

    Attributes
    ----------
    kind : {"pose", "joints"}
    file : str
        The key in :attr:`Program.texts` of the file holding its numbers.
    line : int
        1-based line of its numbers (of the declaration, or of the motion for an inline
        target).
    name : str
        The variable's name, ``""`` for an inline target.
    value : ndarray
        ``"pose"``: the (4, 4) pose of the TCP in the work object (``frame``), metres;
        ``"joints"``: the (n,) joint values, radians (metres for a prismatic joint), in
        the model's joint order and sign (the controller's axis values).
    fields : tuple of Field
        The numbers to rewrite: a pose's position then rotation literals, in the order
        the language writes them; a joint target's n values.
    tool : ndarray, shape (4, 4)
        The TCP in the flange frame (m), identity without one.
    frame : ndarray, shape (4, 4)
        The work object (user frame, base) in the robot base frame (m), identity without
        one.
    configuration : tuple of int, or None
        The branch numbers as declared (RAPID ``(cf1, cf4, cf6, cfx)``, KRL ``(S, T)``),
        None when absent.
    configuration_fields : tuple of Field
        The literals of ``configuration`` (rewritten when the compensated joints cross into
        another quadrant or status).
    motion : str
        The first instruction that moves to it (``"movel"``, ``"MoveJ"``, ``"PTP"``).
    branch : {"continuity", "configuration"}
        How the controller chooses the joint solution: from ``configuration``, or the one
        nearest the previous target's joints.
    seed : ndarray, shape (n,), or None
        Joints the program itself names for the solution (URScript ``qnear``), SI.
    order : int
        Position in the program's order of motions (first use), 0-based.
    rotation : str
        A pose's rotation literal convention (``"rotvec"``, ``"quaternion-wxyz"``,
        ``"zyx-deg"``), used to write the closest equivalent of the original numbers; a
        joint target's joint units in its reader's own notation (``"deg deg mm"``), for
        ``written()`` of that reader.
    """

    kind: Literal["pose", "joints"]
    file: str
    line: int
    name: str
    value: np.ndarray
    fields: tuple[Field, ...]
    tool: np.ndarray = field(default_factory=lambda: np.eye(4))
    frame: np.ndarray = field(default_factory=lambda: np.eye(4))
    configuration: tuple[int, ...] | None = None
    configuration_fields: tuple[Field, ...] = ()
    motion: str = ""
    branch: Branch = "continuity"
    seed: np.ndarray | None = None
    order: int = 0
    rotation: str = ""

    @property
    def where(self) -> str:
        """``"line 12 (p10)"`` or ``"line 12"``, for messages."""
        return f"line {self.line}" + (f" ({self.name})" if self.name else "")


@dataclass(frozen=True, eq=False)
class Program:
    """A robot program read: its files' text and its targets.

    Attributes
    ----------
    language : str
        ``"urscript"``, ``"rapid"`` or ``"krl"``.
    main : str
        The key of the program file itself in ``texts``.
    texts : dict of str to str
        Every file the targets' numbers are in (KRL: the ``.src`` and its ``.dat``), as
        Latin-1 text.
    targets : tuple of ProgramTarget
        In the program's order of motions (``order``).
    warnings : tuple of str
        What looks like a target but is not compensated, naming the file and line.
    """

    language: str
    main: str
    texts: dict[str, str]
    targets: tuple[ProgramTarget, ...]
    warnings: tuple[str, ...] = ()


def decode(data: bytes) -> str:
    """Bytes as text, one character per byte (Latin-1): :func:`encode` gives them back."""
    return data.decode("latin-1")


def encode(text: str) -> bytes:
    return text.encode("latin-1")


def line_of(text: str, offset: int) -> int:
    """1-based line of the character at ``offset`` (a CR alone also ends a line)."""
    head = text[:offset]
    return head.count("\n") + head.count("\r") - head.count("\r\n") + 1


def line_ending(text: str) -> str:
    """The file's own line ending: the most common of CRLF, LF and CR (LF if none)."""
    crlf = text.count("\r\n")
    lf, cr = text.count("\n") - crlf, text.count("\r") - crlf
    return max((crlf, "\r\n"), (lf, "\n"), (cr, "\r"))[1] if crlf or lf or cr else "\n"


def masked(text: str, comment: str, *, strings: str = '"', block: tuple[str, str] | None = None
           ) -> str:
    """``text`` with every comment (from ``comment`` to the end of the line, and ``block``
    delimiters when given) and every string literal (between two ``strings`` quotes on one
    line; an unclosed one to the end of the line) replaced by spaces, line breaks kept:
    offsets and line numbers are those of ``text``, and a pattern searched in it cannot
    match inside a comment or a string.  At each position a block comment is tried first,
    then a line comment, then a string (so a quote inside a comment opens nothing)."""
    alts = []
    if block is not None:
        alts.append(re.escape(block[0]) + r"(?s:.*?)(?:" + re.escape(block[1]) + r"|\Z)")
    alts.append(re.escape(comment) + r"[^\r\n]*")
    alts += [re.escape(q) + f"[^{re.escape(q)}\\r\\n]*(?:{re.escape(q)})?" for q in strings]
    pattern = re.compile("|".join(alts))
    return pattern.sub(lambda m: _BLANK.sub(" ", m.group()), text)


_BLANK = re.compile(r"[^\r\n]")


_TOKEN = re.compile(r"\[|\]|,|[^\[\],]+")


def bracket_tree(text: str, a: int, b: int) -> list:
    """The bracketed aggregate ``text[a:b]`` (``[[1, 2], [3]]``) as nested lists whose
    leaves are the ``(start, end)`` spans of the items, whitespace stripped (an empty item's
    span is empty); ValueError when it is not one well-formed bracketed list."""
    stack: list[list] = []
    root: list | None = None
    after = ""  # the last delimiter
    for m in _TOKEN.finditer(text, a, b):
        t = m.group()
        if t == "[":
            if root is not None and not stack or after not in ("", "[", ","):
                raise ValueError("unexpected [")
            new: list = []
            (stack[-1] if stack else []).append(new)
            root = new if root is None else root
            stack.append(new)
        elif t in "],":
            if not stack:
                raise ValueError(f"unexpected {t}")
            if after in ("[", ",") and not (t == "]" and after == "[" and not stack[-1]):
                stack[-1].append((m.start(), m.start()))  # an empty item
            if t == "]":
                stack.pop()
        else:
            lead = len(t) - len(t.lstrip())
            if not t.strip():
                after = after if after in ("]", "") else after
                continue
            if after not in ("[", ","):
                raise ValueError("an item outside a list")
            start = m.start() + lead
            stack[-1].append((start, start + len(t.strip())))
            after = "item"
            continue
        after = t
    if root is None or stack:
        raise ValueError("not one closed list")
    return root


def _decimals(literal: str) -> int:
    mantissa = re.split("[eE]", literal)[0]
    return len(mantissa.split(".")[1]) if "." in mantissa else 0


def number_text(value: float, original: str, quantity: str) -> str:
    """``value`` written as ``original`` was: fixed notation with ``original``'s decimals,
    at least :data:`MIN_DECIMALS` of ``quantity``; ``-0`` written as ``0``."""
    d = max(_decimals(original), MIN_DECIMALS[quantity])
    text = f"{value:.{d}f}"
    if float(text) == 0.0:
        text = f"{0.0:.{d}f}"
    if original.startswith("+") and not text.startswith("-"):
        text = "+" + text
    return text


def edited(texts: dict[str, str], replacements: Iterable[tuple[Field, str]]
           ) -> dict[str, str]:
    """``texts`` with each field's literal replaced by its new text (fields must not
    overlap; a field whose text is unchanged is left as is)."""
    by_file: dict[str, list[tuple[Field, str]]] = {}
    for f, new in replacements:
        if texts[f.file][f.start:f.end] != f.text:
            raise ValueError(f"{f.file}: the field at {f.start} is not {f.text!r}")
        by_file.setdefault(f.file, []).append((f, new))
    out = dict(texts)
    for name, edits in by_file.items():
        text, pieces, at = texts[name], [], 0
        for f, new in sorted(edits, key=lambda e: e[0].start):
            if f.start < at:
                raise ValueError(f"{name}: fields overlap at {f.start}")
            pieces += [text[at:f.start], new]
            at = f.end
        out[name] = "".join(pieces) + text[at:]
    return out


def with_header(text: str, offset: int, lines: Sequence[str], comment: str) -> str:
    """``text`` with ``lines`` inserted at ``offset`` (the start of a line) as comments in
    the language's syntax, in the file's own line ending."""
    eol = line_ending(text)
    block = "".join(f"{comment} {line}".rstrip() + eol for line in lines)
    if offset > 0 and text[offset - 1] not in "\r\n":
        block = eol + block
    return text[:offset] + block + text[offset:]


def require_numbers(literals: Sequence[str], count: int, what: str, source: str,
                    line: int) -> np.ndarray:
    """The ``count`` literals as floats, or a DataError naming the file and line."""
    if len(literals) != count:
        raise DataError(f"{what}: expected {count} numbers, got {len(literals)}",
                        source=source, where=f"line {line}")
    try:
        values = np.array([float(s) for s in literals])
    except ValueError:
        raise DataError(f"{what}: {', '.join(literals)} are not all numbers",
                        source=source, where=f"line {line}") from None
    if not np.all(np.isfinite(values)) or np.any(np.abs(values) > 1e9):
        raise DataError(f"{what}: {', '.join(literals)}: a value is not a finite number "
                        "within ±1e9", source=source, where=f"line {line}")
    return values


# --- rotations, each written back as the representation closest to the original numbers ---
# (closed forms on one 3x3 matrix: a program has a rotation per target, and scipy's
# per-call overhead would be most of the time of reading one)

def rotvec_matrix(v: Sequence[float]) -> np.ndarray:
    """Rotation of a rotation vector (rad), as URScript's ``p[..., rx, ry, rz]``."""
    return so3.exp(np.asarray(v, dtype=float))


def nearest_rotvec(R: np.ndarray, original: Sequence[float]) -> np.ndarray:
    """The rotation vector of ``R`` nearest ``original`` (near pi the axis may flip)."""
    v = so3.log(np.asarray(R, dtype=float))
    t = np.linalg.norm(v)
    if t < 1e-12:
        return v
    candidates = [v * (t + 2 * np.pi * k) / t for k in (-1, 0, 1)]
    return min(candidates, key=lambda c: float(np.linalg.norm(c - np.asarray(original))))


def quaternion_wxyz_matrix(q: Sequence[float]) -> np.ndarray:
    """Rotation of a quaternion ``(w, x, y, z)`` (normalized), as RAPID's ``[q1..q4]``."""
    w, x, y, z = q
    return so3.from_quaternion_xyzw(np.array([x, y, z, w], dtype=float))


def _quaternion_wxyz(R: np.ndarray) -> np.ndarray:
    """Unit quaternion ``(w, x, y, z)`` of the rotation ``R`` (Shepperd's method: from the
    largest of the four squared components, so never from a small difference)."""
    R = np.asarray(R, dtype=float)
    t = np.trace(R)
    d = np.array([t, R[0, 0], R[1, 1], R[2, 2]])
    k = int(np.argmax(d))
    if k == 0:
        w = np.sqrt(1.0 + t) / 2
        q = [w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w),
             (R[1, 0] - R[0, 1]) / (4 * w)]
    else:
        i, j, m = k - 1, k % 3, (k + 1) % 3
        r = np.sqrt(max(1.0 + 2 * R[i, i] - t, 0.0)) / 2
        v = np.empty(3)
        v[i], v[j], v[m] = r, (R[j, i] + R[i, j]) / (4 * r), (R[m, i] + R[i, m]) / (4 * r)
        q = [(R[m, j] - R[j, m]) / (4 * r), *v]
    q = np.array(q)
    return q / np.linalg.norm(q)


def nearest_quaternion(R: np.ndarray, original: Sequence[float]) -> np.ndarray:
    """Unit quaternion ``(w, x, y, z)`` of ``R``, of the sign of ``original``."""
    q = _quaternion_wxyz(R)
    return -q if float(q @ np.asarray(original, dtype=float)) < 0 else q


def zyx_deg_matrix(abc: Sequence[float]) -> np.ndarray:
    """``Rz(A) Ry(B) Rx(C)`` of KUKA's ``A, B, C`` (degrees; Z-Y'-X'')."""
    a, b, c = np.deg2rad(np.asarray(abc, dtype=float))
    ca, sa, cb, sb, cc, sc = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(c), np.sin(c)
    return np.array([[ca * cb, ca * sb * sc - sa * cc, ca * sb * cc + sa * sc],
                     [sa * cb, sa * sb * sc + ca * cc, sa * sb * cc - ca * sc],
                     [-sb, cb * sc, cb * cc]])


def _euler_zyx_deg(R: np.ndarray) -> np.ndarray:
    """``(A, B, C)`` degrees of ``R = Rz(A) Ry(B) Rx(C)``, B in [-90, 90]; at ``B = ±90``
    (gimbal lock) ``C = 0``.  B from atan2 (exact near ±90, where arcsin is not), C from
    the last row, then A from what remains of ``R`` -- so that near the lock, where A and
    C are each ill-conditioned, the three still rebuild ``R`` to round-off."""
    R = np.asarray(R, dtype=float)
    cb = np.hypot(R[0, 0], R[1, 0])
    b = np.arctan2(-R[2, 0], cb)
    c = np.arctan2(R[2, 1], R[2, 2]) if cb >= 1e-12 else 0.0
    rest = R @ zyx_deg_matrix([0.0, np.rad2deg(b), np.rad2deg(c)]).T  # = Rz(A)
    return np.array([np.rad2deg(np.arctan2(rest[1, 0], rest[0, 0])), np.rad2deg(b),
                     np.rad2deg(c)])


def nearest_zyx_deg(R: np.ndarray, original: Sequence[float]) -> np.ndarray:
    """``(A, B, C)`` degrees of ``R`` (Z-Y'-X'') nearest ``original``: of the two Euler
    solutions, each angle shifted by whole turns toward the original's."""
    a, b, c = _euler_zyx_deg(R)
    o = np.asarray(original, dtype=float)
    if abs(abs(b) - 90.0) < 1e-6:
        # gimbal lock: R fixes only A - C (B = 90) or A + C (B = -90); keep the original C
        a, c = ((a - c) + o[2] if b > 0 else (a + c) - o[2]), o[2]
    out = []
    for cand in (np.array([a, b, c]), np.array([a + 180.0, 180.0 - b, c + 180.0])):
        cand = cand + 360.0 * np.round((o - cand) / 360.0)
        out.append(cand)
    return min(out, key=lambda v: float(np.abs(v - o).max()))
