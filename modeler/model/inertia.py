"""Inertia tensors of simple solids about their CoG, in body axes [kg m^2].

Each refuses a mass that is not finite and > 0 or a dimension that is not finite and >= 0
(ValueError naming the argument), so a typo cannot turn into a tensor no body has.
"""
from __future__ import annotations

import math

import numpy as np


def _check(function: str, mass, **sizes) -> None:
    """A finite mass > 0 [kg] and finite sizes >= 0 [m] (a plate has a zero thickness)."""
    for name, value, least in [("mass", mass, "> 0")] + [(k, v, ">= 0") for k, v in sizes.items()]:
        ok = isinstance(value, (int, float, np.floating, np.integer)) and math.isfinite(value)
        if not (ok and (value > 0 if least == "> 0" else value >= 0)):
            raise ValueError(f"{function}: expected a finite {name} {least}, got {value!r}")


def box_inertia(mass: float, size) -> np.ndarray:
    """Solid box of edge lengths ``size = (a, b, c)`` [m] along x, y, z."""
    a, b, c = size
    _check("box_inertia", mass, a=a, b=b, c=c)
    return mass / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])


def cylinder_inertia(mass: float, radius: float, length: float, axis: int = 2) -> np.ndarray:
    """Solid cylinder of ``radius`` and ``length`` [m] with its axis along body axis ``axis``."""
    _check("cylinder_inertia", mass, radius=radius, length=length)
    if axis not in (0, 1, 2):
        raise ValueError(f"cylinder_inertia: expected axis 0, 1 or 2, got {axis!r}")
    axial = 0.5 * mass * radius ** 2
    transverse = mass * (3 * radius ** 2 + length ** 2) / 12.0
    diag = [transverse] * 3
    diag[axis] = axial
    return np.diag(diag)


def sphere_inertia(mass: float, radius: float) -> np.ndarray:
    """Solid sphere of ``radius`` [m]."""
    _check("sphere_inertia", mass, radius=radius)
    return 0.4 * mass * radius ** 2 * np.eye(3)
