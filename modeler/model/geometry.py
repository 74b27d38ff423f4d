"""Small numeric helpers for poses at model-definition time (NumPy, no CasADi).

Everything here that can reach a constant of the generated code is machine-independent:
products, norms and frames are plain Python float arithmetic in a fixed order (each
operation one correctly rounded IEEE double operation: no BLAS, whose kernels sum in a
CPU-dependent order, with or without FMA), and sines and cosines are correctly rounded
(:func:`sin_cos`, not the platform's libm), so the same model gives the same bits on any
machine, and an entry that the geometry makes exactly 0 stays exactly 0.
"""
from __future__ import annotations

import decimal
import math

import numpy as np


def _floats(a) -> list:
    return [float(v) for v in np.asarray(a, dtype=float).reshape(-1)]


def dot(a, b) -> float:
    """a . b of two vectors, summed left to right (machine-independent)."""
    total = 0.0
    for x, y in zip(_floats(a), _floats(b), strict=True):
        total = total + x * y
    return total


def norm(a) -> float:
    """Euclidean norm of a vector (machine-independent)."""
    return math.sqrt(dot(a, a))


def cross(a, b) -> np.ndarray:
    """a x b of two 3-vectors."""
    a0, a1, a2 = _floats(a)
    b0, b1, b2 = _floats(b)
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def matmul(A, B) -> np.ndarray:
    """A @ B for a small matrix A and a matrix or vector B, every entry summed left to right
    in plain float arithmetic (machine-independent, unlike BLAS). Entries that are not
    numbers (symbolic marker positions) are combined in the same order as objects."""
    try:
        A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
        kind = float
    except (TypeError, ValueError):
        A, B = np.asarray(A, dtype=object), np.asarray(B, dtype=object)
        kind = None
    if A.ndim != 2 or B.ndim not in (1, 2) or A.shape[1] != B.shape[0]:
        raise ValueError(f"matmul: shapes {A.shape} and {B.shape} do not match")
    Bm = B.reshape(B.shape[0], -1)
    out = np.empty((A.shape[0], Bm.shape[1]), dtype=float if kind else object)
    for i in range(A.shape[0]):
        for j in range(Bm.shape[1]):
            total = 0.0
            for k in range(A.shape[1]):
                a, b = A[i, k], Bm[k, j]
                total = total + (float(a) * float(b) if kind else a * b)
            out[i, j] = total
    return out.reshape(-1) if B.ndim == 1 else out


def sin_cos(angle: float) -> tuple[float, float]:
    """(sin, cos) of ``angle`` [rad], correctly rounded (Taylor series in 40-digit decimal
    arithmetic (cancellation costs at most 3 digits for |angle| <= 8), so independent of the platform's libm and its CPU-specific variants)."""
    with decimal.localcontext(decimal.Context(prec=40)):
        x = decimal.Decimal(float(angle))            # exact
        if abs(x) > 8:
            raise ValueError(f"sin_cos: expected |angle| <= 8 rad, got {angle}")
        s, c = decimal.Decimal(0), decimal.Decimal(0)
        term = decimal.Decimal(1)                   # x^k / k!; 8^k / k! < 1e-45 for k >= 90
        for k in range(90):
            if k % 4 == 0:
                c += term
            elif k % 4 == 1:
                s += term
            elif k % 4 == 2:
                c -= term
            else:
                s -= term
            term = term * x / (k + 1)
    return float(s), float(c)


def as_vector(value, n: int = 3) -> np.ndarray | None:
    """``value`` as a float vector of length ``n``, or None if it is not one."""
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        return None
    return arr if arr.shape == (n,) and np.all(np.isfinite(arr)) else None


def rotation_from_quaternion(p) -> np.ndarray:
    """Rotation matrix A (body -> world) of the unit quaternion p = (e0, e1, e2, e3)."""
    n = norm(p)
    e0, e1, e2, e3 = (v / n for v in _floats(p))
    e = np.array([e1, e2, e3])
    skew = np.array([[0, -e3, e2], [e3, 0, -e1], [-e2, e1, 0]])
    return (2 * e0 * e0 - 1) * np.eye(3) + 2 * (np.outer(e, e) + e0 * skew)


def quaternion_from_rotation(A) -> np.ndarray:
    """Unit quaternion (e0 >= 0) of a proper rotation matrix A (Shepperd's method)."""
    A = np.asarray(A, dtype=float)
    tr = float(A[0, 0]) + float(A[1, 1]) + float(A[2, 2])
    candidates = np.array([tr, A[0, 0], A[1, 1], A[2, 2]])
    k = int(np.argmax(candidates))
    if k == 0:
        e0 = 0.5 * np.sqrt(1 + tr)
        q = [e0, (A[2, 1] - A[1, 2]) / (4 * e0), (A[0, 2] - A[2, 0]) / (4 * e0),
             (A[1, 0] - A[0, 1]) / (4 * e0)]
    else:
        i, j, m = [(1, 2, 3), (2, 3, 1), (3, 1, 2)][k - 1]
        ii, jj, mm = i - 1, j - 1, m - 1
        ei = 0.5 * np.sqrt(1 + 2 * A[ii, ii] - tr)
        q = [0.0] * 4
        q[i] = ei
        q[0] = (A[mm, jj] - A[jj, mm]) / (4 * ei)
        q[j] = (A[jj, ii] + A[ii, jj]) / (4 * ei)
        q[m] = (A[mm, ii] + A[ii, mm]) / (4 * ei)
    q = np.array(q, dtype=float)
    q /= norm(q)
    return -q if q[0] < 0 else q


def rotation_about(axis, angle: float) -> np.ndarray:
    """Rotation matrix of ``angle`` [rad] about ``axis`` (Rodrigues)."""
    a = np.asarray(axis, dtype=float)
    a = a / norm(a)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    s, c = sin_cos(angle)
    return np.eye(3) + s * K + (1 - c) * matmul(K, K)


def frame_with_z(axis) -> np.ndarray:
    """A right-handed rotation matrix whose third column is the unit vector of ``axis``."""
    a = np.asarray(axis, dtype=float)
    a = a / norm(a)
    helper = np.array([1.0, 0, 0]) if abs(a[0]) < 0.9 else np.array([0, 1.0, 0])
    x = cross(helper, a)
    x /= norm(x)
    y = cross(a, x)
    return np.column_stack([x, y, a])


def is_rotation(R, tol: float = 1e-9) -> bool:
    R = np.asarray(R, dtype=float)
    return R.shape == (3, 3) and np.allclose(R.T @ R, np.eye(3), atol=tol) and np.linalg.det(R) > 0
