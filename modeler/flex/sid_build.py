"""SID integrals from an FE model and a reduced basis (body frame K parallel to the FE axes).

Zeroth-order terms are evaluated with the FE mass matrix M itself (exact for the FE kinetic
energy, consistent or lumped M): with T (translations), Rr (small rotations about the origin
of K) the nodal rigid-body fields and V (n_dofs, nq) the reduced basis,

    m I = Tᵀ M T,  m c̃ = Rrᵀ M T,  J0 = Rrᵀ M Rr,  Ct0 = mc1ᵀ = Vᵀ M T,  Cr0 = Vᵀ M Rr,
    Oe0[:, c] = Vᵀ M F_c  (F_c: the linear field S_c R, whose small rotation is zero),

(and Me = Vᵀ M V, Ke = Vᵀ K V by the caller).  First-order and velocity-coupling terms
(J1, Cr1, Gr, Ge, Oe1) are integrals of products of two displacement fields; they are evaluated
with nodal point masses ``m_n`` (row-sum lumping of the translational part of M, averaged over
x, y, z) at the node positions, and nodal rotary inertia is neglected in them.  For a diagonal M
with isotropic nodal inertia this is exact; for a consistent M it is the usual lumped
approximation of the higher-order SID terms.
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from .nodes import FEModel, rigid_body_modes, translation_field
from .sid import SID, InterfaceNode

# ω̃ω̃ = Σ_c Ω_c S_c with Ω = (ω1², ω2², ω3², ω1ω2, ω2ω3, ω1ω3)
OMEGA_BASIS = np.array([
    np.diag([0.0, -1.0, -1.0]), np.diag([-1.0, 0.0, -1.0]), np.diag([-1.0, -1.0, 0.0]),
    [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]],
    [[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]],
    [[0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]],
])
LEVI_CIVITA = np.zeros((3, 3, 3))
for _i, _j, _k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    LEVI_CIVITA[_i, _j, _k], LEVI_CIVITA[_i, _k, _j] = 1.0, -1.0


def rigid_mass_properties(fe: FEModel, origin: Sequence[float]) -> tuple[float, np.ndarray, np.ndarray]:
    """(m [kg], mc0 [kg m] (3,), J0 [kg m²] (3, 3) about ``origin``) from ``Rᵀ M R``."""
    R = rigid_body_modes(fe.nodes, np.asarray(origin, float))
    mrr = R.T @ (fe.M @ R)
    mrr = (mrr + mrr.T) / 2
    mass = float(np.trace(mrr[:3, :3]) / 3)
    if mass <= 0 or np.max(np.abs(mrr[:3, :3] - mass * np.eye(3))) > 1e-8 * mass:
        raise ValueError(f"FE mass matrix: expected an isotropic rigid translational mass m I₃ "
                         f"with m > 0, got {np.diag(mrr[:3, :3])}")
    s = mrr[3:, :3]
    mc0 = np.array([s[2, 1] - s[1, 2], s[0, 2] - s[2, 0], s[1, 0] - s[0, 1]]) / 2
    return mass, mc0, mrr[3:, 3:]


def nodal_point_masses(fe: FEModel) -> np.ndarray:
    """(n_nodes,) row-sum lumped translational nodal masses [kg] (sum = m)."""
    R = rigid_body_modes(fe.nodes, np.zeros(3))
    t = fe.nodes.translation_dofs()
    mt = (fe.M @ R[:, :3])[t, np.arange(3)[None, :]]
    return mt.mean(axis=1)


def sid_from_basis(fe: FEModel, V: np.ndarray, origin: Sequence[float], Me: np.ndarray,
                   Ke: np.ndarray, De: np.ndarray, interface_nodes: Sequence[int],
                   name: str, metadata: dict[str, Any]) -> SID:
    """Assemble the :class:`SID` of basis ``V`` (n_dofs, nq) with frame origin ``origin``
    (FE coordinates [m]); Me, Ke, De are the reduced matrices of the caller."""
    o = np.asarray(origin, float)
    nodes = fe.nodes
    mass, mc0, J0 = rigid_mass_properties(fe, o)
    R = rigid_body_modes(nodes, o)
    MV = fe.M @ V
    Ct0 = MV.T @ R[:, :3]
    Cr0 = MV.T @ R[:, 3:]
    X = nodes.xyz - o
    Oe0 = np.column_stack([MV.T @ translation_field(nodes, X @ s) for s in OMEGA_BASIS])

    mn = nodal_point_masses(fe)
    t = nodes.translation_dofs()
    phi = V[t]                                                   # (n_nodes, 3, nq)
    nq = V.shape[1]
    w = phi.reshape(nodes.n_nodes, 3 * nq)
    P = w.T @ (mn[:, None] * w)
    P = ((P + P.T) / 2).reshape(3, nq, 3, nq)                    # P[a,k,b,l] = Σ m Φ_ak Φ_bl
    B = np.einsum("n,ni,njl->ijl", mn, X, phi)                   # Σ m X_i Φ_jl
    a = np.einsum("iil->l", B)                                   # Σ m X·Φ_l
    eye = np.eye(3)[:, :, None]
    J1 = 2 * a[None, None, :] * eye - B - np.transpose(B, (1, 0, 2))
    Gr = 2 * a[None, None, :] * eye - 2 * np.transpose(B, (1, 0, 2))
    Cr1 = np.einsum("iab,albk->kil", LEVI_CIVITA, P)
    Ge = -2 * np.einsum("iab,ajbk->jik", LEVI_CIVITA, P)
    Oe1 = np.einsum("cab,akbl->kcl", OMEGA_BASIS, P)

    rows = nodes.rows(interface_nodes)
    iface = []
    for node_id, r in zip(interface_nodes, rows):
        psi = V[nodes.rotation_dofs()[r]] if nodes.dofs_per_node == 6 else None
        iface.append(InterfaceNode(int(node_id), X[r], V[t[r]], psi, np.eye(3)))
    return SID(name=name, m=mass, mc0=mc0, mc1=Ct0.T.copy(), J0=J0, J1=J1, Ct0=Ct0, Cr0=Cr0,
               Cr1=Cr1, Me=Me, Ke=Ke, De=De, Gr=Gr, Ge=Ge, Oe0=Oe0, Oe1=Oe1,
               nodes=tuple(iface), frame_origin=o, metadata=metadata)
