"""FE model files: Matrix Market ``M.mtx``/``K.mtx`` and ``nodes.csv`` (header ``node,x,y,z``).

Row ``r`` of ``nodes.csv`` owns matrix DOFs ``r * dofs_per_node + (0..dofs_per_node-1)``
(``ux, uy, uz[, rx, ry, rz]``); coordinates in metres, matrices in SI units.
"""
from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np
import scipy.io
from scipy import sparse

from .nodes import FEModel, NodeTable


class FEFileError(ValueError):
    """An FE input file is missing, unreadable or inconsistent (message names the file)."""


def read_nodes(path: str | Path, dofs_per_node: int = 6) -> NodeTable:
    """Read ``nodes.csv``: header ``node,x,y,z`` then one row per node."""
    try:
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise FEFileError(f"{path}: cannot read node file ({exc.strerror})") from None
    if not rows or [c.strip().lower() for c in rows[0]] != ["node", "x", "y", "z"]:
        raise FEFileError(f"{path}: expected header 'node,x,y,z', got {','.join(rows[0]) if rows else 'an empty file'}")
    ids, xyz = [], []
    for line_no, row in enumerate(rows[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue
        try:
            if len(row) != 4:
                raise ValueError(f"{len(row)} columns")
            ids.append(int(row[0]))
            xyz.append([float(c) for c in row[1:]])
        except ValueError as exc:
            raise FEFileError(f"{path}:{line_no}: expected 'id,x,y,z' (integer id, 3 numbers), "
                              f"got {','.join(row)!r} ({exc})") from None
    if not ids:
        raise FEFileError(f"{path}: no nodes")
    try:
        return NodeTable(np.array(ids, dtype=np.int64), np.array(xyz), dofs_per_node)
    except ValueError as exc:
        raise FEFileError(f"{path}: {exc}") from None


def write_nodes(nodes: NodeTable, path: str | Path) -> None:
    """Write ``nodes.csv`` (coordinates with full double precision)."""
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["node", "x", "y", "z"])
        for i, (x, y, z) in zip(nodes.ids, nodes.xyz):
            writer.writerow([int(i), repr(float(x)), repr(float(y)), repr(float(z))])


def _check_header(path: str | Path, shape: tuple[int, int] | None) -> None:
    """Refuse a Matrix Market header that does not fit the file or ``shape``, before the
    matrix is read (a header claiming a huge size would otherwise be allocated)."""
    try:
        rows, cols, entries, layout, kind, _ = scipy.io.mminfo(str(path))
        size = os.path.getsize(path)
    except OSError as exc:
        raise FEFileError(f"{path}: cannot read matrix file ({exc.strerror or exc})") from None
    except (ValueError, IndexError, TypeError) as exc:
        raise FEFileError(f"{path}: not a valid Matrix Market file ({exc})") from None
    if kind not in ("real", "integer"):
        raise FEFileError(f"{path}: expected a real matrix, the header says {kind!r}")
    stored = rows * cols if layout == "array" else entries
    least = 2 if layout == "array" else 6           # bytes of "0\n" and "1 1 0\n"
    if stored * least > size:
        raise FEFileError(f"{path}: the header claims {rows} x {cols} with {stored} values, "
                          f"more than the file's {size} bytes can hold; the file is truncated "
                          "or its size line is wrong")
    if shape is not None and (rows, cols) != tuple(shape):
        raise FEFileError(f"{path}: expected shape {tuple(shape)} (the node file's nodes "
                          f"times DOFs per node), the header says ({rows}, {cols}); check "
                          "that the matrix and the node file belong together")


def read_matrix(path: str | Path, shape: tuple[int, int] | None = None) -> sparse.csr_matrix:
    """Read a real Matrix Market matrix as CSR (``shape``: the one it must have)."""
    _check_header(path, shape)
    try:
        mat = scipy.io.mmread(str(path))
    except OSError as exc:
        raise FEFileError(f"{path}: cannot read matrix file ({exc})") from None
    except (ValueError, IndexError, TypeError) as exc:
        raise FEFileError(f"{path}: not a valid Matrix Market file ({exc})") from None
    mat = sparse.csr_matrix(mat)
    if not np.issubdtype(mat.dtype, np.number) or np.iscomplexobj(mat.data):
        raise FEFileError(f"{path}: expected a real matrix, got dtype {mat.dtype}")
    return mat.astype(float)


def write_matrix(mat: sparse.spmatrix, path: str | Path) -> None:
    """Write a symmetric sparse matrix in Matrix Market coordinate format (full precision)."""
    scipy.io.mmwrite(str(path), sparse.coo_matrix(mat), symmetry="symmetric", precision=17)


def read_fe_model(mass: str | Path, stiffness: str | Path, nodes: str | Path,
                  dofs_per_node: int = 6) -> FEModel:
    """Read M, K and the node table and check that they fit together."""
    table = read_nodes(nodes, dofs_per_node)
    n = table.n_dofs
    M, K = read_matrix(mass, (n, n)), read_matrix(stiffness, (n, n))
    try:
        return FEModel(M=M, K=K, nodes=table)
    except ValueError as exc:
        raise FEFileError(f"{mass} / {stiffness} / {nodes}: {exc}") from None


def write_fe_model(model: FEModel, mass: str | Path, stiffness: str | Path, nodes: str | Path) -> None:
    """Write M, K and ``nodes.csv``."""
    write_matrix(model.M, mass)
    write_matrix(model.K, stiffness)
    write_nodes(model.nodes, nodes)
