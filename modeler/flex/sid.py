"""Standard Input Data (SID, Wallrapp) of one flexible body, validated on construction.

Frames, coordinates, units
--------------------------
K is the body reference frame (floating frame of reference).  Every vector and tensor below
is in K components, SI units (kg, m, s, N, rad).  A material point with undeformed position
R (in K, relative to the origin of K) moves to ``r = R + u`` with ``u = Φ(R) q`` and its
material small rotation is ``θ = Ψ(R) q``; q (nq,) are the elastic coordinates.  Their unit is
whatever makes ``Φ q`` metres (mass-normalised modes: q in kg^½·m, Φ in kg^-½).
ω (3,) is the angular velocity of K in K components, a (3,) the absolute acceleration of the
origin of K in K components, and ``Ω = (ω1², ω2², ω3², ω1ω2, ω2ω3, ω1ω3)``.
``x̃`` is the cross-product matrix (``x̃ y = x × y``).

Index convention for first-order (Taylor order 1) terms: the **last** index is the elastic
coordinate, ``X(q) = X0 + Σ_l X1[..., l] q_l``; velocity-linear terms likewise,
``G(q̇) = Σ_k G[..., k] q̇_k``.

Equations (docs/method.md §8, docs/sid-format.md), in K::

    [ m I₃    m c̃ᵀ   Ctᵀ ] [ a  ]   [ ω̃ω̃ mc + 2 ω̃ Ctᵀ q̇     ]   [ 0          ]   [ h_t ]
    [ m c̃     J(q)   Crᵀ ] [ ω' ] + [ ω̃ J ω + Gr(q̇) ω        ] + [ 0          ] = [ h_r ]
    [ Ct      Cr(q)  Me  ] [ q̈  ]   [ Ge(q̇) ω + Oe(q) Ω      ]   [ Ke q + De q̇ ]   [ h_e ]

with ``m c = mc(q) = mc0 + mc1 q``, ``J(q) = J0 + Σ J1[:,:,l] q_l``, ``Ct = Ct0``,
``Cr(q) = Cr0 + Σ Cr1[:,:,l] q_l``, ``Oe(q) = Oe0 + Σ Oe1[:,:,l] q_l`` and nodal loads entering
``h_e = Σ_nodes (Φᵀ F + Ψᵀ T)`` (F, T in K).  The integrals behind each field (``∫ dm`` over the
body) are given in the field docs of :class:`SID`.  Second-order inertia terms (J2, ``∫ -ũũ dm``)
and geometric (prestress) stiffening are not part of this SID.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

Problem = tuple[str, str, str]
_SYM_TOL = 1e-9     # relative asymmetry allowed in symmetric matrices
_PSD_TOL = 1e-8     # relative negative eigenvalue allowed in semi-definite matrices


class SIDError(ValueError):
    """Invalid SID data; ``problems`` lists every ``(field, expected, got)`` found."""

    def __init__(self, problems: list[Problem], context: str = "invalid SID") -> None:
        self.problems = list(problems)
        lines = [f"  - {f}: expected {e}, got {g}" for f, e, g in self.problems]
        super().__init__(f"{context} ({len(self.problems)} problem(s)):\n" + "\n".join(lines))


@dataclass(frozen=True, eq=False)
class InterfaceNode:
    """One interface node (marker attachment point) of the flexible body.

    id:       FE node id.
    origin0:  (3,) undeformed node position in K [m].
    phi:      (3, nq) translational mode shapes ("origin1"): node position
              ``origin(q) = origin0 + phi q`` [m]; nodal forces F enter ``h_e += phiᵀ F``.
    psi:      (3, nq) rotational mode shapes: small node rotation ``θ = psi q`` [rad] about K
              axes; nodal torques T enter ``h_e += psiᵀ T``.  ``None`` for 3-DOF (solid) nodes.
    AP0:      (3, 3) undeformed node frame orientation in K (columns: node axes in K).  To first
              order ``AP(q) = (I + (psi q)~) AP0``, i.e. ``AP1[:, :, l] = psĩ_l AP0``.
    """

    id: int
    origin0: np.ndarray
    phi: np.ndarray
    psi: np.ndarray | None
    AP0: np.ndarray

    @property
    def origin1(self) -> np.ndarray:
        """Alias of ``phi`` (SID name): d origin / d q."""
        return self.phi


@dataclass(frozen=True, eq=False)
class SID:
    """SID of one flexible body in its body frame K (see module docstring for notation).

    name:        body name (free text).
    m:           mass [kg], ``∫ dm``.                                       (block (1,1))
    mc0:         (3,) first moment [kg m], ``∫ R dm`` (= m × CoG in K).      (m c̃ blocks, ω̃ω̃ mc)
    mc1:         (3, nq) ``∫ Φ dm``; ``mc(q) = mc0 + mc1 q``.
    J0:          (3, 3) inertia about the origin of K [kg m²], ``∫ -R̃R̃ dm``.  (block (2,2), ω̃Jω)
    J1:          (3, 3, nq) ``J1[:,:,l] = ∫ -(R̃Φ̃_l + Φ̃_l R̃) dm``.
    Ct0:         (nq, 3) translational coupling ``∫ Φᵀ dm`` (= mc1ᵀ).      (blocks (3,1), (1,3))
    Cr0:         (nq, 3) rotational coupling ``∫ Φᵀ R̃ᵀ dm`` (+ ``Ψᵀ I_node`` of nodal rotary
                 inertia).                                                  (blocks (3,2), (2,3))
    Cr1:         (nq, 3, nq) ``Cr1[k,:,l] = ∫ Φ_l × Φ_k dm``.
    Me:          (nq, nq) modal mass ``∫ ΦᵀΦ dm`` (+ rotary part), SPD.     (block (3,3))
    Ke:          (nq, nq) modal stiffness, symmetric PSD (``Ke q`` has the unit of ``Φᵀ F``).
    De:          (nq, nq) modal damping, symmetric PSD (``De q̇``).
    Gr:          (3, 3, nq) ``Gr[:,:,k] = -2 ∫ R̃ Φ̃_k dm``; ``Gr(q̇) ω`` in row 2.
    Ge:          (nq, 3, nq) ``Ge[j,:,k] = -2 ∫ Φ_j × Φ_k dm`` (antisymmetric in j, k);
                 ``Ge(q̇) ω`` in row 3.
    Oe0:         (nq, 6) centrifugal term ``Oe0[k,c] = ∫ Φ_kᵀ S_c R dm`` with ``ω̃ω̃ = Σ_c Ω_c S_c``,
                 ``S_1..3 = diag(0,-1,-1), diag(-1,0,-1), diag(-1,-1,0)``,
                 ``S_4 = e1e2ᵀ+e2e1ᵀ, S_5 = e2e3ᵀ+e3e2ᵀ, S_6 = e1e3ᵀ+e3e1ᵀ``; ``Oe(q) Ω`` in row 3.
    Oe1:         (nq, 6, nq) ``Oe1[k,c,l] = ∫ Φ_kᵀ S_c Φ_l dm`` (inertial part only).
    nodes:       interface nodes (:class:`InterfaceNode`), unique ids.
    frame_origin:(3,) origin of K in the FE model frame [m]; K's axes are parallel to the FE axes.
    metadata:    JSON-serialisable provenance (reduction mode, boundary nodes, ...).
    """

    name: str
    m: float
    mc0: np.ndarray
    mc1: np.ndarray
    J0: np.ndarray
    J1: np.ndarray
    Ct0: np.ndarray
    Cr0: np.ndarray
    Cr1: np.ndarray
    Me: np.ndarray
    Ke: np.ndarray
    De: np.ndarray
    Gr: np.ndarray
    Ge: np.ndarray
    Oe0: np.ndarray
    Oe1: np.ndarray
    nodes: tuple[InterfaceNode, ...]
    frame_origin: np.ndarray = field(default_factory=lambda: np.zeros(3))
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        problems: list[Problem] = []
        for name in ARRAY_FIELDS:
            try:
                object.__setattr__(self, name, _frozen_array(getattr(self, name)))
            except (TypeError, ValueError) as exc:
                problems.append((name, "a numeric array", f"{type(getattr(self, name)).__name__}: {exc}"))
        try:
            object.__setattr__(self, "m", float(self.m))
            object.__setattr__(self, "nodes", tuple(_freeze_node(n) for n in self.nodes))
        except (TypeError, ValueError) as exc:
            problems.append(("m/nodes", "a float mass and numeric node arrays", str(exc)))
        if problems:
            raise SIDError(problems)
        problems = validate(self)
        if problems:
            raise SIDError(problems)

    @property
    def nq(self) -> int:
        """Number of elastic coordinates."""
        return int(self.Me.shape[0])

    @property
    def cog(self) -> np.ndarray:
        """Undeformed centre of gravity in K [m]."""
        return self.mc0 / self.m

    def node(self, node_id: int) -> InterfaceNode:
        """The interface node with FE id ``node_id``."""
        for n in self.nodes:
            if n.id == node_id:
                return n
        raise KeyError(f"SID {self.name!r} has no interface node {node_id}")


ARRAY_FIELDS = ("mc0", "mc1", "J0", "J1", "Ct0", "Cr0", "Cr1", "Me", "Ke", "De", "Gr", "Ge",
                "Oe0", "Oe1", "frame_origin")


def expected_shapes(nq: int) -> dict[str, tuple[int, ...]]:
    """Shape of every array field of an SID with ``nq`` elastic coordinates."""
    return {"mc0": (3,), "mc1": (3, nq), "J0": (3, 3), "J1": (3, 3, nq), "Ct0": (nq, 3),
            "Cr0": (nq, 3), "Cr1": (nq, 3, nq), "Me": (nq, nq), "Ke": (nq, nq), "De": (nq, nq),
            "Gr": (3, 3, nq), "Ge": (nq, 3, nq), "Oe0": (nq, 6), "Oe1": (nq, 6, nq),
            "frame_origin": (3,)}


def validate(sid: SID) -> list[Problem]:
    """Every problem of ``sid`` as ``(field, expected, got)``; empty if valid."""
    problems: list[Problem] = []
    if not isinstance(sid.name, str):
        problems.append(("name", "a string", type(sid.name).__name__))
    if not (np.isfinite(sid.m) and sid.m > 0):
        problems.append(("m", "a finite mass > 0", repr(sid.m)))
    me = sid.Me
    if me.ndim != 2 or me.shape[0] != me.shape[1] or me.shape[0] == 0:
        problems.append(("Me", "a square (nq, nq) matrix with nq >= 1", str(me.shape)))
        return problems
    bad: set[str] = set()
    for name, shape in expected_shapes(me.shape[0]).items():
        arr = getattr(sid, name)
        if arr.shape != shape:
            problems.append((name, f"shape {shape}", f"shape {arr.shape}"))
            bad.add(name)
        elif not np.all(np.isfinite(arr)):
            problems.append((name, "finite values", f"{int(np.sum(~np.isfinite(arr)))} NaN/inf"))
            bad.add(name)
    problems += _matrix_problems(sid, bad)
    problems += _node_problems(sid.nodes, me.shape[0])
    try:
        json.dumps(sid.metadata)
    except (TypeError, ValueError) as exc:
        problems.append(("metadata", "a JSON-serialisable dict", str(exc)))
    return problems


def _matrix_problems(sid: SID, bad: set[str]) -> list[Problem]:
    """Symmetry, definiteness and consistency checks of the fields not in ``bad``."""
    problems: list[Problem] = []
    for name, definite in (("Me", "positive definite"), ("Ke", "semidefinite"),
                           ("De", "semidefinite"), ("J0", "semidefinite")):
        if name in bad:
            continue
        a = getattr(sid, name)
        asym = _rel_asymmetry(a)
        if asym > _SYM_TOL:
            problems.append((name, "a symmetric matrix", f"relative asymmetry {asym:.3g}"))
            continue
        eig = np.linalg.eigvalsh(a)
        scale = max(float(np.max(np.abs(eig))), np.finfo(float).tiny)
        if definite == "positive definite" and not eig[0] > 0:
            problems.append((name, "symmetric positive definite", f"min eigenvalue {eig[0]:.6g}"))
        elif definite == "semidefinite" and eig[0] < -_PSD_TOL * scale:
            problems.append((name, "symmetric positive semidefinite",
                             f"min eigenvalue {eig[0]:.6g} (max |eig| {scale:.6g})"))
    for l in range(sid.nq if "J1" not in bad else 0):
        asym = _rel_asymmetry(sid.J1[:, :, l])
        if asym > _SYM_TOL:
            problems.append((f"J1[:, :, {l}]", "a symmetric matrix", f"relative asymmetry {asym:.3g}"))
            break
    if not {"Ct0", "mc1"} & bad:
        scale = max(float(np.max(np.abs(sid.mc1))), float(np.max(np.abs(sid.Ct0))), 1e-300)
        dev = float(np.max(np.abs(sid.Ct0 - sid.mc1.T)))
        if dev > _SYM_TOL * scale:
            problems.append(("Ct0", "Ct0 == mc1ᵀ (both are ∫Φ dm)", f"max deviation {dev:.3g}"))
    if "Ge" not in bad:
        ge_scale = max(float(np.max(np.abs(sid.Ge))), 1e-300)
        ge_dev = float(np.max(np.abs(sid.Ge + np.transpose(sid.Ge, (2, 1, 0)))))
        if ge_dev > _SYM_TOL * ge_scale:
            problems.append(("Ge", "Ge[j,:,k] == -Ge[k,:,j]", f"max deviation {ge_dev:.3g}"))
    return problems


def _node_problems(nodes: tuple[InterfaceNode, ...], nq: int) -> list[Problem]:
    problems: list[Problem] = []
    ids = [n.id for n in nodes]
    if len(set(ids)) != len(ids):
        problems.append(("nodes", "unique node ids", f"ids {ids}"))
    with_psi = {n.psi is not None for n in nodes}
    if len(with_psi) > 1:
        problems.append(("nodes.psi", "psi for all nodes or for none", "a mix"))
    for n in nodes:
        tag = f"nodes[{n.id}]"
        for name, shape in (("origin0", (3,)), ("phi", (3, nq)), ("psi", (3, nq)), ("AP0", (3, 3))):
            arr = getattr(n, name)
            if arr is None:
                continue
            if arr.shape != shape:
                problems.append((f"{tag}.{name}", f"shape {shape}", f"shape {arr.shape}"))
            elif not np.all(np.isfinite(arr)):
                problems.append((f"{tag}.{name}", "finite values", "NaN/inf"))
        ap = n.AP0
        if ap.shape == (3, 3) and np.all(np.isfinite(ap)):
            ortho = float(np.max(np.abs(ap.T @ ap - np.eye(3))))
            if ortho > 1e-9 or np.linalg.det(ap) < 0:
                problems.append((f"{tag}.AP0", "a rotation matrix (orthonormal, det +1)",
                                 f"|AᵀA - I| = {ortho:.3g}, det = {np.linalg.det(ap):.6g}"))
    return problems


def _rel_asymmetry(a: np.ndarray) -> float:
    scale = float(np.max(np.abs(a))) if a.size else 0.0
    return float(np.max(np.abs(a - a.T))) / scale if scale > 0 else 0.0


def _frozen_array(value: Any) -> np.ndarray:
    arr = np.array(value, dtype=float)
    arr.setflags(write=False)
    return arr


def _freeze_node(node: InterfaceNode) -> InterfaceNode:
    psi = None if node.psi is None else _frozen_array(node.psi)
    return InterfaceNode(int(node.id), _frozen_array(node.origin0), _frozen_array(node.phi), psi,
                         _frozen_array(node.AP0))
