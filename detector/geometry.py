"""Rotation and pinhole-camera conversions shared by the detector and the simulator (which imports them from here,
since ``detector/`` may not import ``sim``).

A quaternion is (w, x, y, z), unit, Hamilton's convention (MuJoCo's); the matrix R of the same rotation maps
vectors v to R·v. Fields of view are full angles in degrees of a pinhole camera with square pixels.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def matrix_from_quat_wxyz(q: Sequence[float] | np.ndarray, *, normalise: bool = True) -> np.ndarray:
    """3×3 rotation matrix of the quaternion ``q`` (w, x, y, z), shape (3, 3) float64.

    ``normalise``: divide ``q`` by its norm first (for quaternions read from files). The simulator's closed loop
    passes False for MuJoCo's quaternions, which MuJoCo keeps at unit norm.
    """
    q = np.asarray(q, dtype=float)
    w, x, y, z = q / np.linalg.norm(q) if normalise else q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def quat_wxyz_from_matrix(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z), w >= 0, shape (4,) float64, of a 3×3 rotation matrix (Shepperd's method:
    the branch on the largest diagonal term keeps the square root away from zero)."""
    r = np.asarray(r, dtype=float)
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2.0
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2]) * 2.0
        q = [(r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s]
    elif r[1, 1] > r[2, 2]:
        s = math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2]) * 2.0
        q = [(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s]
    else:
        s = math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1]) * 2.0
        q = [(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return -q if q[0] < 0 else q


def fovy_from_hfov(width_px: int, height_px: int, hfov_deg: float) -> float:
    """Vertical field of view (degrees) of a W × H image with horizontal field of view ``hfov_deg``."""
    return math.degrees(2.0 * math.atan(math.tan(math.radians(hfov_deg) / 2.0) * height_px / width_px))


def hfov_from_fovy(width_px: int, height_px: int, fovy_deg: float) -> float:
    """Horizontal field of view (degrees) of a W × H image with vertical field of view ``fovy_deg``."""
    return math.degrees(2.0 * math.atan(math.tan(math.radians(fovy_deg) / 2.0) * width_px / height_px))
