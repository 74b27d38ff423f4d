"""The Camry's tire data (docs/tire.md) as the tests' independent truth (not the tire
module's code)."""
from __future__ import annotations


def cornering_stiffness(fz):
    """C_alpha(F_z) [N/rad] of the 215/55 R17 tire: TMeasy's quadratic load law
    C = a F_z + b F_z^2 through the data's 50.8 / 81.8 kN/rad at 3181 / 6362 N."""
    x1, x2, f1, f2 = 50.8e3, 81.8e3, 3181.0, 6362.0
    a = (x1 * f2 * f2 - x2 * f1 * f1) / (f1 * f2 * (f2 - f1))
    b = (x2 * f1 - x1 * f2) / (f1 * f2 * (f2 - f1))
    return a * fz + b * fz * fz
