"""Inertia tensors of simple solids about their CoG, in body axes [kg m^2]."""
from __future__ import annotations

import numpy as np


def box_inertia(mass: float, size) -> np.ndarray:
    """Solid box of edge lengths ``size = (a, b, c)`` [m] along x, y, z."""
    a, b, c = size
    return mass / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])


def cylinder_inertia(mass: float, radius: float, length: float, axis: int = 2) -> np.ndarray:
    """Solid cylinder of ``radius`` and ``length`` [m] with its axis along body axis ``axis``."""
    axial = 0.5 * mass * radius ** 2
    transverse = mass * (3 * radius ** 2 + length ** 2) / 12.0
    diag = [transverse] * 3
    diag[axis] = axial
    return np.diag(diag)


def sphere_inertia(mass: float, radius: float) -> np.ndarray:
    """Solid sphere of ``radius`` [m]."""
    return 0.4 * mass * radius ** 2 * np.eye(3)
