"""3-D beam FE assembly and FE file I/O against Euler-Bernoulli theory."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
from scipy import sparse

from modeler.flex.fe_beam import (BeamElement, assemble, element_matrices, rectangular_section,
                                  straight_beam)
from modeler.flex.fe_io import (FEFileError, read_fe_model, read_matrix, read_nodes,
                                write_fe_model)
from modeler.flex.nodes import FEModel, NodeTable, rigid_body_modes
from modeler.flex.sid_build import rigid_mass_properties

STEEL = dict(E=210e9, nu=0.3, rho=7850.0)
L = 1.0
N_EL = 40
BETA_CANTILEVER = np.array([1.87510, 4.69409, 7.85476, 10.99554])


def bending_frequencies(beta_l: np.ndarray, EI: float, rho_a: float) -> np.ndarray:
    return beta_l**2 * np.sqrt(EI / (rho_a * L**4)) / (2 * np.pi)


def cantilever_eigen(lumped: bool, section):
    nodes, elements = straight_beam(L, N_EL, section)
    fe = assemble(nodes, elements, lumped=lumped)
    free = np.arange(6, nodes.n_dofs)
    K = fe.K[free][:, free].toarray()
    M = fe.M[free][:, free].toarray()
    return sla.eigh(K, M, eigvals_only=True), K, free


@pytest.mark.parametrize("lumped", [False, True])
def test_cantilever_frequencies_match_euler_bernoulli(lumped: bool) -> None:
    # weak axis bends in global z (b along y = 0.04 > h = 0.02); the strong-plane modes interleave
    sec = rectangular_section(0.04, 0.02, **STEEL)
    lam, _, _ = cantilever_eigen(lumped, sec)
    f = np.sqrt(lam) / (2 * np.pi)
    for EI in (sec.E * sec.Iy, sec.E * sec.Iz):
        expected = bending_frequencies(BETA_CANTILEVER, EI, sec.rho * sec.A)
        nearest = np.array([f[np.argmin(abs(f - fe_))] for fe_ in expected])
        assert np.all(abs(nearest / expected - 1) < 0.005), nearest / expected - 1
    first = bending_frequencies(BETA_CANTILEVER[:1], sec.E * sec.Iy, sec.rho * sec.A)[0]
    assert f[0] == pytest.approx(first, rel=5e-3)


def test_cantilever_static_tip_deflection() -> None:
    sec = rectangular_section(0.04, 0.02, **STEEL)
    _, K, free = cantilever_eigen(False, sec)
    P = 100.0
    f = np.zeros(K.shape[0])
    tip_uz = 6 * N_EL + 2 - 6
    f[tip_uz] = P
    u = np.linalg.solve(K, f)
    assert u[tip_uz] == pytest.approx(P * L**3 / (3 * sec.E * sec.Iy), rel=1e-9)


def test_element_is_symmetric_and_rigid_body_free() -> None:
    sec = rectangular_section(0.05, 0.03, **STEEL)
    x1, x2 = np.array([0.1, -0.3, 0.2]), np.array([0.7, 0.4, -0.1])
    k, m = element_matrices(x1, x2, sec, orientation=(0.2, 0.1, 1.0))
    nodes = NodeTable(np.array([1, 2]), np.vstack([x1, x2]))
    R = rigid_body_modes(nodes, np.array([0.3, 0.2, 0.1]))
    assert np.allclose(k, k.T, rtol=0, atol=1e-12 * abs(k).max())
    assert abs(k @ R).max() < 1e-9 * abs(k).max()
    assert np.all(np.linalg.eigvalsh(m) > 0)
    fe = FEModel(M=sparse.csr_matrix(m), K=sparse.csr_matrix(k), nodes=nodes)
    mass, mc0, _ = rigid_mass_properties(fe, np.zeros(3))
    assert mass == pytest.approx(sec.rho * sec.A * np.linalg.norm(x2 - x1), rel=1e-12)
    assert mc0 / mass == pytest.approx((x1 + x2) / 2, rel=1e-12)


def test_orientation_vector_selects_bending_plane() -> None:
    sec = rectangular_section(0.04, 0.02, **STEEL)       # Iz (local y bending) is the stiff one
    for orientation, stiff_axis in (((0, 1, 0), 1), ((0, 0, 1), 2)):
        nodes, elements = straight_beam(L, 4, sec, orientation=orientation)
        fe = assemble(nodes, elements)
        free = np.arange(6, nodes.n_dofs)
        K = fe.K[free][:, free].toarray()
        flex = np.linalg.inv(K)
        tip = 6 * 4 - 6
        defl = [flex[tip + 1, tip + 1], flex[tip + 2, tip + 2]]
        assert defl[stiff_axis - 1] == pytest.approx(L**3 / (3 * sec.E * sec.Iz), rel=1e-9)


def test_fe_files_round_trip(tmp_path) -> None:
    sec = rectangular_section(0.04, 0.02, **STEEL)
    nodes, elements = straight_beam(L, 5, sec, start=(0.1, 0.2, 0.3), first_id=100)
    fe = assemble(nodes, elements)
    paths = [tmp_path / n for n in ("M.mtx", "K.mtx", "nodes.csv")]
    write_fe_model(fe, *paths)
    back = read_fe_model(*paths, dofs_per_node=6)
    assert np.array_equal(back.nodes.ids, nodes.ids)
    assert np.array_equal(back.nodes.xyz, nodes.xyz)
    assert abs(back.M - fe.M).max() == 0 and abs(back.K - fe.K).max() == 0


def test_three_dof_nodes_and_mismatch(tmp_path) -> None:
    (tmp_path / "nodes.csv").write_text("node,x,y,z\n1,0,0,0\n2,1,0,0\n")
    assert read_nodes(tmp_path / "nodes.csv", dofs_per_node=3).n_dofs == 6
    sec = rectangular_section(0.04, 0.02, **STEEL)
    nodes, elements = straight_beam(L, 3, sec)
    fe = assemble(nodes, elements)
    write_fe_model(fe, tmp_path / "M.mtx", tmp_path / "K.mtx", tmp_path / "n4.csv")
    with pytest.raises(FEFileError, match="expected shape"):
        read_fe_model(tmp_path / "M.mtx", tmp_path / "K.mtx", tmp_path / "nodes.csv")


@pytest.mark.parametrize("text, message", [
    ("id,x,y,z\n1,0,0,0\n", "expected header"),
    ("node,x,y,z\n1,0,0\n", "nodes.csv:2"),
    ("node,x,y,z\n1,0,0,a\n", "nodes.csv:2"),
    ("node,x,y,z\n1,0,0,0\n1,1,0,0\n", "unique"),
    ("node,x,y,z\n", "no nodes"),
])
def test_bad_node_files(tmp_path, text: str, message: str) -> None:
    (tmp_path / "nodes.csv").write_text(text)
    with pytest.raises(FEFileError, match=message):
        read_nodes(tmp_path / "nodes.csv")


def test_bad_matrix_file(tmp_path) -> None:
    (tmp_path / "M.mtx").write_text("this is not matrix market\n")
    with pytest.raises(FEFileError, match="M.mtx"):
        read_matrix(tmp_path / "M.mtx")
    with pytest.raises(FEFileError, match="cannot read"):
        read_matrix(tmp_path / "missing.mtx")


def test_beam_element_rejects_parallel_orientation() -> None:
    sec = rectangular_section(0.04, 0.02, **STEEL)
    nodes = NodeTable(np.array([1, 2]), np.array([[0.0, 0, 0], [1.0, 0, 0]]))
    with pytest.raises(ValueError, match="parallel"):
        assemble(nodes, [BeamElement(1, 2, sec, (2.0, 0.0, 0.0))])
