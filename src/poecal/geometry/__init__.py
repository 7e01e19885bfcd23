"""Solids and collision queries: shapes, the robot's link geometry, the cell, coal.

:mod:`~poecal.geometry.shapes` (boxes, spheres, cylinders, capsules, meshes, half-spaces,
posed in a parent frame), :mod:`~poecal.geometry.robot` (the links' shapes and their frames
at ``q`` by the product of exponentials), :mod:`~poecal.geometry.cell` (the floor and the
obstacles), :mod:`~poecal.geometry.collision` (which pairs are closer than a clearance,
with coal).  Above :mod:`poecal.kinematics`, below :mod:`poecal.io`, which reads cells and
URDF ``<collision>`` elements into these types.  coal is imported only by the queries
(the optional ``cell`` extra).
"""

from poecal.geometry.cell import Cell
from poecal.geometry.collision import CoalShapes, CollisionCheck, CollisionScene, Hit
from poecal.geometry.robot import LinkGeometry, RobotGeometry, capsule_geometry, link_frames
from poecal.geometry.shapes import Box, Capsule, Cylinder, Halfspace, Mesh, Sphere
from poecal.geometry.target import Target

__all__ = ["Box", "Sphere", "Cylinder", "Capsule", "Mesh", "Halfspace", "Cell",
           "LinkGeometry", "RobotGeometry", "link_frames", "capsule_geometry", "CollisionScene",
           "CollisionCheck", "CoalShapes", "Hit", "Target"]
