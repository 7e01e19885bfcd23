"""Lie group math: SO(3) and SE(3), batched (``so3``, ``se3`` modules)."""

from poecal.lie import se3, so3

__all__ = ["se3", "so3"]
