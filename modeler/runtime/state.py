"""State helpers shared by the runtime parts."""
from __future__ import annotations

import warnings

import numpy as np


def normalize_quaternions(x: np.ndarray, offsets) -> None:
    """Renormalise each body's quaternion in x (in place)."""
    for k in offsets:
        x[k:k + 4] /= np.linalg.norm(x[k:k + 4])


def rotations_since(p_ref: np.ndarray, x: np.ndarray, quats) -> list[np.ndarray]:
    """Each body's rotation R = A(p_ref)^T A(p) from the pose a factorisation was made at
    (``p_ref``: the quaternions then, one row per body) to the pose x."""
    from ..model.geometry import rotation_from_quaternion

    return [rotation_from_quaternion(pr).T @ rotation_from_quaternion(x[q:q + 4])
            for pr, q in zip(p_ref, quats)]


def realign(v: np.ndarray, rotations, omegas, to_ref: bool) -> np.ndarray:
    """v (n_z) with each body's angular rows (at ``omegas``) turned between the body axes
    of the current pose and those of a factorisation's pose (``rotations`` from
    :func:`rotations_since`): to_ref gives R v, else R^T v. (The C runtime's realign;
    docs/method.md §4, reused factorisations.)"""
    out = np.array(v, dtype=float)
    for R, w in zip(rotations, omegas):
        out[w:w + 3] = (R if to_ref else R.T) @ out[w:w + 3]
    return out


def _saddle_matrix(W: np.ndarray, G: np.ndarray, Gt: np.ndarray | None) -> np.ndarray:
    n, m = W.shape[0], G.shape[0]
    mat = np.zeros((n + m, n + m))
    mat[:n, :n] = W
    mat[:n, n:] = G.T
    mat[n:, :n] = G if Gt is None else Gt
    return mat


class SaddleFactor:
    """LU factors (partial pivoting) of the saddle matrix [[W, G^T], [Gt, 0]] (Gt defaults
    to G), for one or several right-hand sides.

    Raises numpy.linalg.LinAlgError("Singular matrix") on an exactly zero pivot, as
    numpy.linalg.solve does; :meth:`solve` raises it on a non-finite solution (which is how
    NaN entries show up).
    """

    def __init__(self, W: np.ndarray, G: np.ndarray, Gt: np.ndarray | None = None):
        mat, self.n = _saddle_matrix(W, G, Gt), W.shape[0]
        import scipy.linalg as sla     # here: a C run's start needs only saddle_solve
        self._lu_solve = sla.lu_solve
        with warnings.catch_warnings():  # an exact zero pivot is reported below
            warnings.simplefilter("ignore", sla.LinAlgWarning)
            self.lu, self.piv = sla.lu_factor(mat, check_finite=False)
        if np.any(np.diag(self.lu) == 0.0):
            raise np.linalg.LinAlgError("Singular matrix")

    def solve(self, rhs_top: np.ndarray, rhs_bottom: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        sol = self._lu_solve((self.lu, self.piv), np.concatenate([rhs_top, rhs_bottom]),
                             check_finite=False)
        if not np.all(np.isfinite(sol)):
            raise np.linalg.LinAlgError("non-finite solution")
        return sol[:self.n], sol[self.n:]


def saddle_solve(W: np.ndarray, G: np.ndarray, rhs_top: np.ndarray, rhs_bottom: np.ndarray,
                 Gt: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Solve [[W, G^T], [Gt, 0]] [a; b] = [rhs_top; rhs_bottom] once: the same LAPACK LU
    with partial pivoting as :class:`SaddleFactor`, and the same errors."""
    n = W.shape[0]
    sol = np.linalg.solve(_saddle_matrix(W, G, Gt), np.concatenate([rhs_top, rhs_bottom]))
    if not np.all(np.isfinite(sol)):
        raise np.linalg.LinAlgError("non-finite solution")
    return sol[:n], sol[n:]
