"""Lie group math: SO(3) and SE(3), batched (``so3``, ``se3`` modules); 3-vector helpers
(``vectors``); the closed-form coefficients with their small-angle series (``numerics``)."""

from poecal.lie import numerics, se3, so3, vectors

__all__ = ["se3", "so3", "vectors", "numerics"]
