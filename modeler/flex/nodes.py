"""FE node tables, assembled FE models, DOF numbering and rigid-body fields on nodal DOFs.

DOF numbering (used by every module of :mod:`modeler.flex`): nodes are numbered by their row
in the node table (not by their id); node row ``r`` owns the global DOFs
``r * dofs_per_node + (0, 1, 2[, 3, 4, 5])`` in the order ``ux, uy, uz[, rx, ry, rz]``.
Translations are in metres, rotations are small rotation angles in radians about the FE axes.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import numpy as np
from scipy import sparse

DOFS_PER_NODE_CHOICES = (3, 6)


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrix: ``skew(a) @ b == np.cross(a, b)``."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


@dataclass(frozen=True, eq=False)
class NodeTable:
    """FE nodes: integer ids and coordinates [m] in the FE model frame.

    ids:            (n,) unique integer node ids (as in ``nodes.csv``).
    xyz:            (n, 3) node coordinates [m].
    dofs_per_node:  3 (translations) or 6 (translations and rotations).
    """

    ids: np.ndarray
    xyz: np.ndarray
    dofs_per_node: int = 6

    def __post_init__(self) -> None:
        ids = np.asarray(self.ids)
        xyz = np.asarray(self.xyz, dtype=float)
        if ids.ndim != 1 or not np.issubdtype(ids.dtype, np.integer):
            raise ValueError(f"node ids: expected a 1-D integer array, got {ids.dtype} {ids.shape}")
        if xyz.shape != (ids.size, 3):
            raise ValueError(f"node coordinates: expected shape ({ids.size}, 3), got {xyz.shape}")
        if not np.all(np.isfinite(xyz)):
            raise ValueError("node coordinates: expected finite values, got NaN/inf")
        if np.unique(ids).size != ids.size:
            raise ValueError("node ids: expected unique ids, got duplicates")
        if self.dofs_per_node not in DOFS_PER_NODE_CHOICES:
            raise ValueError(f"dofs_per_node: expected 3 or 6, got {self.dofs_per_node}")
        object.__setattr__(self, "ids", ids.astype(np.int64))
        object.__setattr__(self, "xyz", xyz)

    @property
    def n_nodes(self) -> int:
        return int(self.ids.size)

    @property
    def n_dofs(self) -> int:
        return self.n_nodes * self.dofs_per_node

    def rows(self, node_ids: Iterable[int]) -> np.ndarray:
        """Row indices of the given node ids; ``KeyError`` naming the unknown ids."""
        lookup = {int(i): r for r, i in enumerate(self.ids)}
        wanted = [int(i) for i in node_ids]
        missing = [i for i in wanted if i not in lookup]
        if missing:
            raise KeyError(f"unknown node ids: {missing}")
        return np.array([lookup[i] for i in wanted], dtype=np.int64)

    def dofs(self, node_ids: Iterable[int], translations_only: bool = False) -> np.ndarray:
        """Global DOF indices of the given nodes (node order, then local DOF order)."""
        local = np.arange(3 if translations_only else self.dofs_per_node)
        return (self.rows(node_ids)[:, None] * self.dofs_per_node + local[None, :]).ravel()

    def translation_dofs(self) -> np.ndarray:
        """(n, 3) global indices of ux, uy, uz of every node."""
        return np.arange(self.n_nodes)[:, None] * self.dofs_per_node + np.arange(3)[None, :]

    def rotation_dofs(self) -> np.ndarray:
        """(n, 3) global indices of rx, ry, rz of every node (6-DOF nodes only)."""
        if self.dofs_per_node != 6:
            raise ValueError("rotation DOFs exist only with 6 DOFs per node")
        return self.translation_dofs() + 3


def rigid_body_modes(nodes: NodeTable, origin: np.ndarray) -> np.ndarray:
    """(n_dofs, 6) nodal DOF fields of the rigid-body motions of the FE frame.

    Columns 0-2: unit translations along x, y, z.  Columns 3-5: unit small rotations about
    x, y, z through ``origin`` [m]: translation ``e_i x (X - origin)``, rotation ``e_i``.
    """
    n = nodes.n_dofs
    modes = np.zeros((n, 6))
    t = nodes.translation_dofs()
    rel = nodes.xyz - np.asarray(origin, dtype=float)
    for i in range(3):
        e = np.eye(3)[i]
        modes[t[:, i], i] = 1.0
        modes[t, 3 + i] = np.cross(e, rel)
        if nodes.dofs_per_node == 6:
            modes[nodes.rotation_dofs()[:, i], 3 + i] = 1.0
    return modes


def translation_field(nodes: NodeTable, values: np.ndarray) -> np.ndarray:
    """(n_dofs,) nodal vector with translations ``values`` (n, 3) and zero rotations."""
    out = np.zeros(nodes.n_dofs)
    out[nodes.translation_dofs()] = values
    return out


@dataclass(frozen=True, eq=False)
class FEModel:
    """Assembled FE matrices of one body in the FE frame.

    M, K:   (n_dofs, n_dofs) sparse symmetric mass [kg, kg m, kg m²] and stiffness [N/m,
            N, N m] matrices in the DOF numbering of ``nodes`` (see module docstring).
    nodes:  the node table.
    """

    M: sparse.csr_matrix
    K: sparse.csr_matrix
    nodes: NodeTable

    def __post_init__(self) -> None:
        n = self.nodes.n_dofs
        for name in ("M", "K"):
            mat = sparse.csr_matrix(getattr(self, name), dtype=float)
            if mat.shape != (n, n):
                raise ValueError(f"{name}: expected shape ({n}, {n}) for {self.nodes.n_nodes} nodes "
                                 f"x {self.nodes.dofs_per_node} DOFs, got {mat.shape}")
            if not np.all(np.isfinite(mat.data)):
                raise ValueError(f"{name}: expected finite values, got NaN/inf")
            scale = abs(mat).max()
            if scale > 0 and abs(mat - mat.T).max() > 1e-9 * scale:
                raise ValueError(f"{name}: expected a symmetric matrix")
            object.__setattr__(self, name, mat)
