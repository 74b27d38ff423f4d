"""Euler parameters p = (e0, e1, e2, e3) as CasADi expressions.

A(p): rotation from body to world; L(p): omega_B = 2 L(p) p' (body angular velocity);
p' = 1/2 L(p)^T omega_B for a unit quaternion.
"""
from __future__ import annotations

import casadi as ca


def skew(a) -> ca.SX:
    """Cross-product matrix: skew(a) @ b = a x b."""
    return ca.vertcat(ca.horzcat(0, -a[2], a[1]),
                      ca.horzcat(a[2], 0, -a[0]),
                      ca.horzcat(-a[1], a[0], 0))


def rotation(p) -> ca.SX:
    """A_WB of the quaternion p (exact rotation for |p| = 1)."""
    e0, e = p[0], p[1:4]
    return (2 * e0 * e0 - 1) * ca.SX.eye(3) + 2 * (e @ e.T + e0 * skew(e))


def body_rate_matrix(p) -> ca.SX:
    """L(p) (3 x 4): omega_B = 2 L(p) p'."""
    e0, e1, e2, e3 = p[0], p[1], p[2], p[3]
    return ca.vertcat(ca.horzcat(-e1, e0, e3, -e2),
                      ca.horzcat(-e2, -e3, e0, e1),
                      ca.horzcat(-e3, e2, -e1, e0))


def as_sx_vector(value, what: str, n: int = 3) -> ca.SX:
    """A user-given vector (list of numbers and expressions, or an SX) as an n x 1 SX."""
    if isinstance(value, (list, tuple)):
        value = ca.vertcat(*[ca.SX(v) for v in value])
    vec = ca.vec(ca.SX(value))
    if vec.numel() != n:
        raise ValueError(f"{what}: expected a {n}-vector, got {vec.numel()} values")
    return vec
