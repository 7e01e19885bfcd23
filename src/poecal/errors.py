"""poecal's own exceptions, all in one place.

Every error that bad input can cause is a :class:`PoecalError`; its message is
one line naming the file, the row or field, and the problem, so the CLI can print
it as is and exit with status 2.
"""

from __future__ import annotations

__all__ = [
    "PoecalError",
    "ModelError",
    "DataError",
    "IdentifiabilityError",
    "OutputError",
]


class PoecalError(ValueError):
    """Base class: invalid input or a request that cannot be carried out.

    Parameters
    ----------
    message : str
        What is wrong and, where it helps, how to fix it.
    source : str, optional
        The file (or other source) the problem is in.
    where : str, optional
        The row, field or joint, e.g. ``"row 12"`` or ``"joints[2].axis"``.
    """

    def __init__(self, message: str, *, source: str | None = None, where: str | None = None):
        self.message = message
        self.source = source
        self.where = where
        super().__init__(self._format())

    def _format(self) -> str:
        parts = [p for p in (self.source, self.where) if p]
        prefix = ": ".join(parts)
        return f"{prefix}: {self.message}" if prefix else self.message


class ModelError(PoecalError):
    """A robot model (file or constructor arguments) is malformed."""


class DataError(PoecalError):
    """A measurement or joint file is malformed, or inconsistent with the model."""


class IdentifiabilityError(PoecalError):
    """The data cannot determine what was asked (too few measurements, rank 0, ...)."""


class OutputError(PoecalError):
    """An output cannot be written safely (same path as an input, read-only folder, ...)."""
