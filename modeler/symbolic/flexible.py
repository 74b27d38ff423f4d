"""Equations of motion of a flexible body from its SID (docs/method.md §8, floating frame).

Coordinates z_b = (v_W_K, omega_K, q'). With s(q) = R + Phi q the body-fixed position of a
material point in K, the velocity is v_P = v + A (omega x s + Phi q'), so the mass matrix is

    M_b = [ m I         A (m c~)^T   A Ct^T ]
          [ (m c~) A^T  J(q)         Cr^T   ]
          [ Ct A^T      Cr(q)        Me     ]

and the generalized forces are (SID rows, K components; the translational row rotated to W)

    f_v = A ( -(w~ w~ mc + 2 w~ Ct^T q') ) + m g
    f_w = -(w~ J w + Gr(q') w) + mc~ A^T g
    f_q = -(Ge(q') w + Oe(q) Omega) - Ke q - De q' + Ct A^T g

Taylor order 1 in q for mc, J, Cr, Oe (as the SID stores them). With the body's
``inertia_order`` 0 every inertia term is taken at q = q' = 0: M_b from mc0, J0, Ct, Cr0,
Me, and the inertial forces -A w~ w~ mc0, -w~ J0 w, -Oe0 Omega; the couplings of first
order (mc1, J1, Cr1, Oe1, Gr, Ge and 2 w~ Ct^T q') drop. In a mean-axis frame at the CoG
(mc0 = Ct0 = Cr0 = 0) M_b is then constant.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..model.geometry import norm
from .quaternion import skew


def _dm(a) -> ca.DM:
    return ca.DM(np.asarray(a, dtype=float))


class CleanSID:
    """SID arrays with round-off entries set to exact zeros, so the generated code skips
    them: the Buckens (mean-axis) conditions make mc1, Ct0 and Cr0 vanish only to round-off.
    An entry counts as round-off below 1e-12 of its field's physical scale: sqrt(m) for mc1
    and Ct0, sqrt(m) times the body size for Cr0, the field's largest entry otherwise."""

    _ABSOLUTE = {"mc1": "mass", "Ct0": "mass", "Cr0": "moment"}

    def __init__(self, sid):
        self._sid = sid
        size = max([1.0] + [norm(n.origin0) for n in sid.nodes])
        self._scales = {"mass": np.sqrt(sid.m), "moment": np.sqrt(sid.m) * size}

    def __getattr__(self, name):
        value = getattr(self._sid, name)
        if not isinstance(value, np.ndarray) or value.dtype.kind != "f" or value.ndim == 0:
            return value
        kind = self._ABSOLUTE.get(name)
        scale = self._scales[kind] if kind else float(np.max(np.abs(value), initial=0.0))
        return np.where(np.abs(value) > 1e-12 * scale, value, 0.0)


def _order1(X0, X1, q, rows: int, cols: int) -> ca.SX:
    """X0 + sum_l X1[..., l] q_l for an array X1 of shape (rows, cols, nq) (C order)."""
    nq = X1.shape[-1]
    flat = _dm(np.asarray(X1).reshape(rows * cols, nq)) @ q
    return _dm(X0) + ca.reshape(flat, cols, rows).T


def _velocity_linear(X1, qd, rows: int, cols: int) -> ca.SX:
    nq = X1.shape[-1]
    flat = _dm(np.asarray(X1).reshape(rows * cols, nq)) @ qd
    return ca.reshape(flat, cols, rows).T


@dataclass
class FlexibleTerms:
    """Mass matrix and generalized forces of one flexible body, split by origin."""

    M: ca.SX
    inertial: ca.SX      # quadratic velocity terms (Coriolis, centrifugal, gyroscopic)
    elastic: ca.SX       # -Ke q - De q'
    gravity: ca.SX
    potential: ca.SX     # gravity + strain energy [J]


def flexible_terms(bk, gvec: ca.SX) -> FlexibleTerms:
    sid = CleanSID(bk.sid)
    nq = sid.nq
    A, w, q, qd = bk.A, bk.omega_B, bk.q, bk.qd
    Ct = _dm(sid.Ct0)
    if bk.body.inertia_order == 0:
        mc, J, Cr, Oe = _dm(sid.mc0), _dm(sid.J0), _dm(sid.Cr0), _dm(sid.Oe0)
        Gr, Ge, Ct_qd = ca.SX(3, 3), ca.SX(nq, 3), ca.SX(3, 1)
    else:
        mc = _dm(sid.mc0) + _dm(sid.mc1) @ q
        J = _order1(sid.J0, sid.J1, q, 3, 3)
        Cr = _order1(sid.Cr0, sid.Cr1, q, nq, 3)
        Oe = _order1(sid.Oe0, sid.Oe1, q, nq, 6)
        Gr = _velocity_linear(sid.Gr, qd, 3, 3)
        Ge = _velocity_linear(sid.Ge, qd, nq, 3)
        Ct_qd = Ct.T @ qd
    Omega = ca.vertcat(w[0] ** 2, w[1] ** 2, w[2] ** 2, w[0] * w[1], w[1] * w[2], w[0] * w[2])

    n = 6 + nq
    M = ca.SX(n, n)
    M[0:3, 0:3] = sid.m * ca.SX.eye(3)
    M_vw = -A @ skew(mc)
    M_vq = A @ Ct.T
    M[0:3, 3:6], M[3:6, 0:3] = M_vw, M_vw.T
    M[0:3, 6:], M[6:, 0:3] = M_vq, M_vq.T
    M[3:6, 3:6] = J
    M[3:6, 6:], M[6:, 3:6] = Cr.T, Cr
    M[6:, 6:] = _dm(sid.Me)

    wt = skew(w)
    inertial = ca.vertcat(-A @ (wt @ wt @ mc + 2 * wt @ Ct_qd),
                          -(wt @ (J @ w) + Gr @ w),
                          -(Ge @ w + Oe @ Omega))
    elastic = ca.vertcat(ca.SX.zeros(6, 1), -(_dm(sid.Ke) @ q + _dm(sid.De) @ qd))
    g_K = A.T @ gvec
    gravity = ca.vertcat(sid.m * gvec, skew(mc) @ g_K, Ct @ g_K)
    potential = -ca.dot(gvec, sid.m * bk.r + A @ mc) + 0.5 * ca.dot(q, _dm(sid.Ke) @ q)
    return FlexibleTerms(M, inertial, elastic, gravity, potential)
