"""Component mode synthesis: Craig-Bampton cantilever, free-floating mean-axis body, SID terms."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from modeler.flex.cms import CMSError, boundary_dof_indices, craig_bampton, sid_from_fe
from modeler.flex.fe_beam import assemble, rectangular_section, straight_beam
from modeler.flex.nodes import skew
from modeler.flex.report import buckens_residual, elastic_frequencies_hz, sid_report
from modeler.flex.sid_build import OMEGA_BASIS, nodal_point_masses

L = 1.0
SEC = rectangular_section(0.02, 0.02, E=210e9, nu=0.3, rho=7850.0)   # square: Iy = Iz
EI, RHO_A = SEC.E * SEC.Iy, SEC.rho * SEC.A
BETA_CANTILEVER = np.array([1.87510, 4.69409, 7.85476, 10.99554])
BETA_FREE = np.array([4.73004, 7.85320, 10.99561])


def eb_hz(beta_l: np.ndarray) -> np.ndarray:
    return beta_l**2 * np.sqrt(EI / (RHO_A * L**4)) / (2 * np.pi)


def beam(n_el: int = 40, lumped: bool = False, **kw):
    nodes, elements = straight_beam(L, n_el, SEC, **kw)
    return assemble(nodes, elements, lumped=lumped)


def pairs(f: np.ndarray, n: int) -> np.ndarray:
    """Square section: bending modes come in degenerate pairs; one value per pair."""
    assert np.allclose(f[0:2 * n:2], f[1:2 * n:2], rtol=1e-6)
    return f[0:2 * n:2]


def test_craig_bampton_cantilever_frequencies_and_tip_deflection() -> None:
    fe = beam()
    sid = sid_from_fe(fe.M, fe.K, fe.nodes, mode="clamped", boundary_nodes=[1], n_inner=12,
                      interface_nodes=[41])
    f = elastic_frequencies_hz(sid)
    assert np.all(abs(pairs(f, 4) / eb_hz(BETA_CANTILEVER) - 1) < 0.005)
    assert np.array_equal(sid.Me, np.eye(12)) and np.count_nonzero(sid.Ke - np.diag(np.diag(sid.Ke))) == 0
    tip = sid.node(41)
    P = np.array([0.0, 0.0, 250.0])
    q = np.linalg.solve(sid.Ke, tip.phi.T @ P)
    assert (tip.phi @ q)[2] == pytest.approx(P[2] * L**3 / (3 * EI), rel=5e-3)
    assert np.allclose(tip.origin0, [L, 0, 0])


def test_craig_bampton_kept_boundary() -> None:
    fe = beam()
    sid = sid_from_fe(fe.M, fe.K, fe.nodes, mode="clamped", boundary_nodes=[1], n_inner=16,
                      keep_boundary=True, damping=0.03)
    assert sid.nq == 6 + 16
    lam, X = sla.eigh(sid.Ke, sid.Me)
    elastic = lam > 1e-10 * lam.max()
    c_modal = np.diag(X.T @ sid.De @ X)
    assert np.allclose(c_modal[elastic], 2 * 0.03 * np.sqrt(lam[elastic]), rtol=1e-8)
    assert np.allclose(c_modal[~elastic], 0.0, atol=1e-9 * c_modal.max())
    # the kept root coordinates carry the 6 rigid-body modes; elastic ones approximate free-free
    lam = sla.eigh(sid.Ke, sid.Me, eigvals_only=True)
    assert np.sum(lam <= 1e-10 * lam.max()) == 6
    assert np.all(abs(pairs(elastic_frequencies_hz(sid), 3) / eb_hz(BETA_FREE) - 1) < 0.005)
    # clamping the kept boundary coordinates gives back the fixed-interface (cantilever) model
    lam_fixed = sla.eigh(sid.Ke[6:, 6:], sid.Me[6:, 6:], eigvals_only=True)
    assert np.all(abs(pairs(np.sqrt(lam_fixed) / (2 * np.pi), 4) / eb_hz(BETA_CANTILEVER) - 1) < 0.005)
    assert np.allclose(sid.node(1).phi[:, :6], np.eye(6)[:3])


@pytest.mark.parametrize("n_el", [40, 110])      # 110 elements: sparse shift-invert eigensolver
def test_free_floating_beam(n_el: int) -> None:
    fe = beam(n_el)
    ends = [1, n_el + 1]
    sid = sid_from_fe(fe.M, fe.K, fe.nodes, mode="free", boundary_nodes=ends, n_inner=10,
                      damping=0.02)
    assert sid.nq == 12 + 10
    f = elastic_frequencies_hz(sid)
    assert f.size == sid.nq
    assert np.all(abs(pairs(f, 3) / eb_hz(BETA_FREE) - 1) < 0.005)
    assert np.array_equal(sid.Me, np.eye(sid.nq))
    assert np.count_nonzero(sid.Ke - np.diag(np.diag(sid.Ke))) == 0
    assert np.all(np.diff(np.diag(sid.Ke)) >= 0)
    assert buckens_residual(sid) <= 1e-10
    assert abs(sid.mc0).max() <= 1e-12 * sid.m * L
    assert np.allclose(sid.De, np.diag(2 * 0.02 * np.sqrt(np.diag(sid.Ke))), rtol=1e-14, atol=0)
    rep = sid_report(sid)
    assert rep["interface_nodes"] == ends and rep["n_modes"] == sid.nq
    again = sid_from_fe(fe.M, fe.K, fe.nodes, mode="free", boundary_nodes=ends, n_inner=10,
                        damping=0.02)
    assert np.array_equal(again.Ke, sid.Ke) and np.array_equal(again.node(1).phi, sid.node(1).phi)


def analytic_mass_properties(start, d):
    m = RHO_A * L
    cog = start + d * L / 2
    j_cog = m * L**2 / 12 * (np.eye(3) - np.outer(d, d)) + SEC.rho * (SEC.Iy + SEC.Iz) * L * np.outer(d, d)
    return m, cog, j_cog


@pytest.mark.parametrize("mode", ["free", "clamped"])
def test_sid_rigid_mass_properties(mode: str) -> None:
    start = np.array([0.3, -0.2, 0.5])
    d = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    fe = beam(20, start=start, direction=d)
    sid = sid_from_fe(fe.M, fe.K, fe.nodes, mode=mode, boundary_nodes=[1], n_inner=6)
    m, cog, j_cog = analytic_mass_properties(start, d)
    assert sid.m == pytest.approx(m, rel=1e-12)
    assert sid.cog + sid.frame_origin == pytest.approx(cog, rel=1e-12)
    c = sid.cog
    j_origin = j_cog + m * (c @ c * np.eye(3) - np.outer(c, c))
    assert np.allclose(sid.J0, j_origin, rtol=0, atol=1e-12 * np.abs(j_origin).max())
    assert np.allclose(sid.frame_origin, cog if mode == "free" else 0.0)


def test_higher_order_terms_match_point_mass_sums() -> None:
    """Index conventions of J1, Cr1, Gr, Ge, Oe0, Oe1: compare with direct sums over the
    lumped nodal masses of the docs/sid-format.md terms (lumped M: the SID is exact for it)."""
    fe = beam(8, lumped=True, start=(0.2, 0.1, -0.3), direction=(1.0, 0.3, 0.2))
    sid = sid_from_fe(fe.M, fe.K, fe.nodes, mode="clamped", boundary_nodes=[1], n_inner=5,
                      keep_boundary=True, origin="fe")
    rng = np.random.default_rng(1)
    mn = nodal_point_masses(fe)
    X = fe.nodes.xyz
    t = fe.nodes.translation_dofs()
    V = craig_bampton(fe, boundary_dof_indices(fe.nodes, [1]), 5, keep_boundary=True)
    phi = V[t]                                                    # (n, 3, nq)
    q, qd, w = rng.normal(size=sid.nq) * 1e-3, rng.normal(size=sid.nq), rng.normal(size=3)
    r = X + phi @ q
    u_dot = phi @ qd
    wt = skew(w)

    def inertia(pos: np.ndarray) -> np.ndarray:
        return sum(mi * (ri @ ri * np.eye(3) - np.outer(ri, ri)) for mi, ri in zip(mn, pos))

    j_odd = (inertia(X + phi @ q) - inertia(X - phi @ q)) / 2     # exactly the linear part
    assert np.allclose(sid.J1 @ q, j_odd, atol=1e-12 * abs(sid.J0).max())
    cr_t = sum(mi * skew(ri) @ pi for mi, ri, pi in zip(mn, r, phi))          # Crᵀ(q) (3, nq)
    cr_t0 = sum(mi * skew(xi) @ pi for mi, xi, pi in zip(mn, X, phi))
    assert np.allclose(np.einsum("kil,l->ik", sid.Cr1, q), cr_t - cr_t0, atol=1e-12)
    gr = 2 * sum(mi * skew(xi) @ wt @ ud for mi, xi, ud in zip(mn, X, u_dot))
    assert np.allclose(np.einsum("ijk,k->ij", sid.Gr, qd) @ w, gr, atol=1e-12)
    ge = 2 * sum(mi * pi.T @ wt @ ud for mi, pi, ud in zip(mn, phi, u_dot))
    assert np.allclose(np.einsum("jik,k->ji", sid.Ge, qd) @ w, ge, atol=1e-12)
    omega = np.array([w[0]**2, w[1]**2, w[2]**2, w[0] * w[1], w[1] * w[2], w[0] * w[2]])
    assert np.allclose(np.einsum("c,cab->ab", omega, OMEGA_BASIS), wt @ wt)
    oe = sum(mi * pi.T @ wt @ wt @ ri for mi, pi, ri in zip(mn, phi, r))
    oe_sid = (sid.Oe0 + np.einsum("kcl,l->kc", sid.Oe1, q)) @ omega
    assert np.allclose(oe_sid, oe, atol=1e-12 * max(abs(oe).max(), 1.0))


def test_reduction_errors() -> None:
    fe = beam(6)
    with pytest.raises(CMSError, match="unknown node ids"):
        sid_from_fe(fe.M, fe.K, fe.nodes, mode="free", boundary_nodes=[99], n_inner=4)
    with pytest.raises(CMSError, match="mode"):
        sid_from_fe(fe.M, fe.K, fe.nodes, mode="floppy", boundary_nodes=[1], n_inner=4)
    clamped_k = fe.K.tolil()
    clamped_k[0, 0] += 1e12
    with pytest.raises(CMSError, match="rigid-body motions"):
        sid_from_fe(fe.M, clamped_k.tocsr(), fe.nodes, mode="free", boundary_nodes=[1], n_inner=4)
