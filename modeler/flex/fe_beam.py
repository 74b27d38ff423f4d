"""3-D Euler-Bernoulli frame elements (12 DOF) and sparse global assembly.

Element local frame: x from node 1 to node 2; local y is the orientation vector made
orthogonal to x; z = x × y.  ``Iy`` is the second moment of area for bending about local y
(deflection w along z), ``Iz`` about local z (deflection v along y).  Local DOFs per node
``u, v, w, θx, θy, θz`` with ``θz = dv/dx`` and ``θy = -dw/dx``.

Mass: consistent (cubic Hermite bending, linear axial/torsion, torsional mass moment
``ρ (Iy + Iz)``, rotary inertia of bending neglected as in Euler-Bernoulli theory) or lumped
(half the element mass at each node, HRZ bending rotary inertia ``ρ A L³ / 78``, torsional
``ρ (Iy + Iz) L / 2``).  Shear deformation is neglected.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy import sparse

from .nodes import FEModel, NodeTable


@dataclass(frozen=True)
class BeamSection:
    """Material and cross-section: E, G [Pa]; A [m²]; Iy, Iz, J (torsion constant) [m⁴];
    rho [kg/m³]."""

    E: float
    G: float
    A: float
    Iy: float
    Iz: float
    J: float
    rho: float

    def __post_init__(self) -> None:
        bad = [k for k, v in vars(self).items() if not (np.isfinite(v) and v > 0)]
        if bad:
            raise ValueError(f"BeamSection: expected finite values > 0 for {bad}")


def rectangular_section(b: float, h: float, E: float, nu: float, rho: float) -> BeamSection:
    """Solid b x h rectangle [m] (b along local y, h along local z), isotropic material with
    Young's modulus E [Pa], Poisson ratio nu, density rho [kg/m³]; torsion constant by the
    Roark approximation ``J = a c³ (1/3 - 0.21 (c/a)(1 - c⁴/(12 a⁴)))``, a = max, c = min."""
    a, c = max(b, h), min(b, h)
    J = a * c**3 * (1 / 3 - 0.21 * (c / a) * (1 - c**4 / (12 * a**4)))
    return BeamSection(E=E, G=E / (2 * (1 + nu)), A=b * h, Iy=b * h**3 / 12, Iz=h * b**3 / 12,
                       J=J, rho=rho)


@dataclass(frozen=True)
class BeamElement:
    """Beam between node ids ``n1`` and ``n2``; ``orientation`` (3,) lies in the local x-y
    plane.  ``None``: local y = global z × local x (horizontal, so local z points as close to
    global z as possible), or local y = global y for beams (nearly) parallel to global z."""

    n1: int
    n2: int
    section: BeamSection
    orientation: tuple[float, float, float] | None = None


def _bending(L: float, flip: bool) -> tuple[np.ndarray, np.ndarray]:
    """Hermite stiffness (per EI) and consistent mass (per ρA) on (v1, θ1, v2, θ2)."""
    k = np.array([[12, 6 * L, -12, 6 * L], [6 * L, 4 * L**2, -6 * L, 2 * L**2],
                  [-12, -6 * L, 12, -6 * L], [6 * L, 2 * L**2, -6 * L, 4 * L**2]]) / L**3
    m = L / 420 * np.array([[156, 22 * L, 54, -13 * L], [22 * L, 4 * L**2, 13 * L, -3 * L**2],
                            [54, 13 * L, 156, -22 * L], [-13 * L, -3 * L**2, -22 * L, 4 * L**2]])
    if flip:
        s = np.diag([1.0, -1.0, 1.0, -1.0])
        k, m = s @ k @ s, s @ m @ s
    return k, m


def local_matrices(L: float, sec: BeamSection, lumped: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(k, m): 12x12 element stiffness and mass in the element frame."""
    k = np.zeros((12, 12))
    m = np.zeros((12, 12))
    bar = np.array([[1.0, -1.0], [-1.0, 1.0]])
    bar_mass = L / 6 * np.array([[2.0, 1.0], [1.0, 2.0]])
    ip = sec.Iy + sec.Iz
    for dofs, stiff, mass in (((0, 6), sec.E * sec.A / L, sec.rho * sec.A),
                              ((3, 9), sec.G * sec.J / L, sec.rho * ip)):
        idx = np.ix_(dofs, dofs)
        k[idx] += stiff * bar
        m[idx] += mass * bar_mass
    for dofs, inertia, flip in (((1, 5, 7, 11), sec.Iz, False), ((2, 4, 8, 10), sec.Iy, True)):
        kb, mb = _bending(L, flip)
        idx = np.ix_(dofs, dofs)
        k[idx] += sec.E * inertia * kb
        m[idx] += sec.rho * sec.A * mb
    if lumped:
        half = sec.rho * sec.A * L / 2
        rot = sec.rho * sec.A * L**3 / 78
        m = np.diag([half, half, half, sec.rho * ip * L / 2, rot, rot] * 2)
    return k, m


def element_frame(x1: np.ndarray, x2: np.ndarray, orientation: Sequence[float] | None) -> np.ndarray:
    """(3, 3) rotation with rows = local x, y, z axes in FE coordinates."""
    axis = np.asarray(x2, float) - np.asarray(x1, float)
    L = float(np.linalg.norm(axis))
    if L <= 0:
        raise ValueError("beam element: the two nodes coincide")
    ex = axis / L
    if orientation is None:
        orientation = np.cross((0.0, 0.0, 1.0), ex) if abs(ex[2]) < 0.99 else (0.0, 1.0, 0.0)
    v = np.asarray(orientation, float)
    ey = v - (v @ ex) * ex
    if np.linalg.norm(ey) < 1e-9 * max(np.linalg.norm(v), 1e-300):
        raise ValueError(f"beam element: orientation {tuple(v)} is parallel to the beam axis")
    ey /= np.linalg.norm(ey)
    return np.vstack([ex, ey, np.cross(ex, ey)])


def element_matrices(x1: np.ndarray, x2: np.ndarray, sec: BeamSection,
                     orientation: Sequence[float] | None = None,
                     lumped: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(k, m): 12x12 element stiffness and mass in FE coordinates (node DOFs ux..rz)."""
    lam = element_frame(x1, x2, orientation)
    L = float(np.linalg.norm(np.asarray(x2, float) - np.asarray(x1, float)))
    k, m = local_matrices(L, sec, lumped)
    t = np.kron(np.eye(4), lam)
    return t.T @ k @ t, t.T @ m @ t


def assemble(nodes: NodeTable, elements: Sequence[BeamElement], lumped: bool = False) -> FEModel:
    """Sparse global M and K of a frame of beam elements (6 DOFs per node)."""
    if nodes.dofs_per_node != 6:
        raise ValueError("beam assembly needs 6 DOFs per node")
    rows, cols, kv, mv = [], [], [], []
    for el in elements:
        r1, r2 = nodes.rows((el.n1, el.n2))
        k, m = element_matrices(nodes.xyz[r1], nodes.xyz[r2], el.section, el.orientation, lumped)
        dofs = np.concatenate([np.arange(6) + 6 * r1, np.arange(6) + 6 * r2])
        rows.append(np.repeat(dofs, 12))
        cols.append(np.tile(dofs, 12))
        kv.append(k.ravel())
        mv.append(m.ravel())
    n = nodes.n_dofs
    shape = (n, n)
    r, c = np.concatenate(rows), np.concatenate(cols)
    K = sparse.coo_matrix((np.concatenate(kv), (r, c)), shape=shape).tocsr()
    M = sparse.coo_matrix((np.concatenate(mv), (r, c)), shape=shape).tocsr()
    return FEModel(M=(M + M.T) / 2, K=(K + K.T) / 2, nodes=nodes)


def straight_beam(length: float, n_elements: int, section: BeamSection,
                  start: Sequence[float] = (0.0, 0.0, 0.0),
                  direction: Sequence[float] = (1.0, 0.0, 0.0),
                  orientation: Sequence[float] | None = None,
                  first_id: int = 1) -> tuple[NodeTable, list[BeamElement]]:
    """Nodes ``first_id .. first_id + n_elements`` evenly spaced from ``start`` along
    ``direction`` over ``length`` [m], and the elements joining consecutive nodes."""
    if n_elements < 1 or not length > 0:
        raise ValueError("straight_beam: expected n_elements >= 1 and length > 0")
    d = np.asarray(direction, float)
    d = d / np.linalg.norm(d)
    s = np.linspace(0.0, length, n_elements + 1)
    xyz = np.asarray(start, float)[None, :] + s[:, None] * d[None, :]
    ids = np.arange(first_id, first_id + n_elements + 1)
    orient = None if orientation is None else tuple(float(v) for v in orientation)
    elements = [BeamElement(int(ids[i]), int(ids[i + 1]), section, orient) for i in range(n_elements)]
    return NodeTable(ids, xyz, 6), elements
