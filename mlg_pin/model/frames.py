"""Rotations and cross products of 3-vectors, shared by the description, the geometric
parameters and both models.

At the bottom of ``mlg_pin.model``: it imports nothing of the package, so every module that turns
a frame or crosses two vectors takes the one definition from here.
"""
from __future__ import annotations

import math

import numpy as np


def rpy_matrix(rpy) -> np.ndarray:
    """The rotation matrix of a URDF ``rpy`` (roll, pitch, yaw in rad: R = Rz(yaw) Ry(pitch)
    Rx(roll), fixed axes), as urdfdom and Pinocchio read it."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors, for the columns of a 3 x n matrix b, or for arrays whose first axis
    is the vector's (a trailing batch axis, complex entries): np.cross is slow on tiny arrays."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])
