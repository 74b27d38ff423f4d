"""Small numeric helpers for poses at model-definition time (NumPy, no CasADi)."""
from __future__ import annotations

import numpy as np


def as_vector(value, n: int = 3) -> np.ndarray | None:
    """``value`` as a float vector of length ``n``, or None if it is not one."""
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        return None
    return arr if arr.shape == (n,) and np.all(np.isfinite(arr)) else None


def rotation_from_quaternion(p) -> np.ndarray:
    """Rotation matrix A (body -> world) of the unit quaternion p = (e0, e1, e2, e3)."""
    e0, e1, e2, e3 = np.asarray(p, dtype=float) / np.linalg.norm(p)
    e = np.array([e1, e2, e3])
    skew = np.array([[0, -e3, e2], [e3, 0, -e1], [-e2, e1, 0]])
    return (2 * e0 * e0 - 1) * np.eye(3) + 2 * (np.outer(e, e) + e0 * skew)


def quaternion_from_rotation(A) -> np.ndarray:
    """Unit quaternion (e0 >= 0) of a proper rotation matrix A (Shepperd's method)."""
    A = np.asarray(A, dtype=float)
    tr = np.trace(A)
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
    q = np.array(q)
    q /= np.linalg.norm(q)
    return -q if q[0] < 0 else q


def rotation_about(axis, angle: float) -> np.ndarray:
    """Rotation matrix of ``angle`` [rad] about ``axis`` (Rodrigues)."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def frame_with_z(axis) -> np.ndarray:
    """A right-handed rotation matrix whose third column is the unit vector of ``axis``."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    helper = np.array([1.0, 0, 0]) if abs(a[0]) < 0.9 else np.array([0, 1.0, 0])
    x = np.cross(helper, a)
    x /= np.linalg.norm(x)
    y = np.cross(a, x)
    return np.column_stack([x, y, a])


def is_rotation(R, tol: float = 1e-9) -> bool:
    R = np.asarray(R, dtype=float)
    return R.shape == (3, 3) and np.allclose(R.T @ R, np.eye(3), atol=tol) and np.linalg.det(R) > 0
