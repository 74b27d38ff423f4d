"""Body and marker kinematics with their sensitivities, shared by constraints and forces.

Per body b: position coordinates x_b = (r_W_B, p_WB) and velocity coordinates
z_b = (v_W_B, omega_B). Per marker P the **marker quantities** are

    Q_P = (r_W_P, vec(A_WP))   12 position-level values (vec is column-major: the three axes)
    V_P = (v_W_P, omega_W)      6 velocity-level values, world components

with V_P = W_P z_b + (a driven displacement's rate). The sensitivities dQ_P/dx_b,
W_P = dV_P/dz_b and dV_P/dx_b (for forces) and T_P = dQ_P/dx_b Z_b with the rate
Q_P' = T_P z_b + dQ_P/du du (for constraints) are computed once per marker and shared by
every element that uses the marker: they are the ∂d/∂x factors of the chain rule. They are
written out from the marker's position and frame in body axes (:class:`MarkerLocal`)
rather than differentiated, which takes a fraction of the operations.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from ..model import Marker
from .quaternion import as_sx_vector, body_rate_matrix, rotation, skew


def _dm(a) -> ca.DM:
    return ca.DM(np.asarray(a, dtype=float))


class BodyKinematics:
    """A rigid body's kinematic expressions from its coordinate slices."""

    def __init__(self, body, x_b: ca.SX, z_b: ca.SX, x_slice: slice, z_slice: slice):
        self.body = body
        self.x, self.z = x_b, z_b
        self.x_slice, self.z_slice = x_slice, z_slice
        if body.is_ground:
            self.r, self.A = ca.SX.zeros(3, 1), ca.SX.eye(3)
            self.v, self.omega_B = ca.SX.zeros(3, 1), ca.SX.zeros(3, 1)
        else:
            self.r, self.p = x_b[0:3], x_b[3:7]
            self.A = rotation(self.p)
            self.v, self.omega_B = z_b[0:3], z_b[3:6]

    @cached_property
    def Zb(self) -> ca.SX:
        """Z_b, built once."""
        return self.Z()

    @property
    def has_coordinates(self) -> bool:
        return not self.body.is_ground

    def Z(self) -> ca.SX:
        """x_b' = Z_b z_b (7 x 6; 0 x 0 for ground)."""
        if not self.has_coordinates:
            return ca.SX(0, 0)
        Z = ca.SX.zeros(7, 6)
        Z[0:3, 0:3] = ca.SX.eye(3)
        Z[3:7, 3:6] = 0.5 * body_rate_matrix(self.p).T
        return Z

    def marker_local(self, marker: Marker, delta: ca.SX, ddelta: ca.SX) -> MarkerLocal:
        """A marker in body axes: position shifted by the driven offset ``delta`` (rate
        ``ddelta``), its frame relative to the body."""
        return MarkerLocal(_dm(marker.position) + delta, ca.SX(_dm(marker.rotation)), ddelta,
                           ca.SX(3, 1))

    def marker_state(self, loc: MarkerLocal):
        """World position, velocity, frame and angular velocity of a marker."""
        r = self.r + self.A @ loc.s
        v = self.v + self.A @ (ca.cross(self.omega_B, loc.s) + loc.s_rate)
        return r, v, self.A @ loc.X, self.A @ (self.omega_B + loc.theta_rate)

    def frame_T(self, loc: MarkerLocal) -> ca.SX:
        """The columns of T_P = dQ_P/dx Z for the body's (v, omega_B), written out:
        d r_P = dv - A s~ d omega, d vec(A X) = vec(A e_i~ X) d omega_i. They equal the
        differentiated form on unit quaternions (which the runtime keeps) at a fraction
        of its operations."""
        T = ca.SX(12, 6)
        T[0:3, 0:3] = ca.SX.eye(3)
        T[0:3, 3:6] = -self.A @ skew(loc.s)
        for i in range(3):
            T[3:12, 3 + i] = ca.vec(self.A @ (skew(_dm(np.eye(3)[i])) @ loc.X))
        return T


def rotate_dp(p: ca.SX, c: ca.SX) -> ca.SX:
    """d(A(p) c)/dp (3 x 4) for c not depending on p, A(p) = (2 e0^2 - 1) I
    + 2 (e e^T + e0 e~): [4 e0 c + 2 e x c,  2 ((e . c) I + e c^T) - 2 e0 c~]; exact for any p,
    the form the differentiated expression simplifies to."""
    e0, e = p[0], p[1:4]
    out = ca.SX(3, 4)
    out[:, 0] = 4 * e0 * c + 2 * ca.cross(e, c)
    out[:, 1:4] = 2 * (ca.dot(e, c) * ca.SX.eye(3) + e @ c.T) - 2 * e0 * skew(c)
    return out


@dataclass
class MarkerLocal:
    """A marker in its body's axes: position s [m], frame X (marker axes in body axes),
    the rate of s relative to the body and the angular rate of X relative to it."""

    s: ca.SX
    X: ca.SX
    s_rate: ca.SX
    theta_rate: ca.SX
    node: NodalCoordinates | None = None


@dataclass
class NodalCoordinates:
    """An interface node's displacement in body axes K as coordinates of its own:
    eta = E q (translation phi q [m], then rotation psi q [rad] when the node has one) and
    eta' = E q', E = (phi; psi) constant. In nodal mode eta and eta' are SX symbols: the
    kernels take them as inputs computed by dense products with E (and return the loads'
    nodal components, multiplied by E^T the same way), instead of carrying nq terms per
    node through every expression."""

    node_id: int
    E: np.ndarray
    eta: ca.SX
    eta_rate: ca.SX


class FlexibleBodyKinematics(BodyKinematics):
    """A flexible body: x_b = (r, p, q), z_b = (v, omega_K, q'); markers on interface nodes
    move with the node's translational (phi) and rotational (psi) mode shapes."""

    def __init__(self, body, x_b, z_b, x_slice, z_slice, nodal: bool = False):
        super().__init__(body, x_b, z_b, x_slice, z_slice)
        self.sid = body.sid
        self.q, self.qd = x_b[7:], z_b[6:]
        self.nodal = nodal
        #: node id -> NodalCoordinates, in the order the markers first used them
        self.nodes: dict[int, NodalCoordinates] = {}

    def node_coordinates(self, node) -> NodalCoordinates:
        """The nodal coordinates of ``node``: symbols in nodal mode (created on first use),
        else the products with the mode shapes themselves."""
        nc = self.nodes.get(node.id)
        if nc is None:
            E = node.phi if node.psi is None else np.vstack([node.phi, node.psi])
            if self.nodal:
                tag = f"{self.body.name}.node{node.id}"
                eta, eta_d = ca.SX.sym(tag, E.shape[0]), ca.SX.sym(tag + "_rate", E.shape[0])
            else:
                eta, eta_d = _dm(E) @ self.q, _dm(E) @ self.qd
            nc = NodalCoordinates(node.id, E, eta, eta_d)
            if self.nodal:
                self.nodes[node.id] = nc
        return nc

    def Z(self) -> ca.SX:
        nq = self.sid.nq
        Z = ca.SX.zeros(7 + nq, 6 + nq)
        Z[0:3, 0:3] = ca.SX.eye(3)
        Z[3:7, 3:6] = 0.5 * body_rate_matrix(self.p).T
        Z[7:, 6:] = ca.SX.eye(nq)
        return Z

    def marker_local(self, marker: Marker, delta: ca.SX, ddelta: ca.SX) -> MarkerLocal:
        node = marker.node
        if node is None:  # a point of the reference frame K itself
            return super().marker_local(marker, delta, ddelta)
        offset = _dm(marker.node_offset) + delta
        nc = self.node_coordinates(node)
        theta = nc.eta[3:6] if node.psi is not None else ca.SX.zeros(3, 1)
        theta_d = nc.eta_rate[3:6] if node.psi is not None else ca.SX(3, 1)
        turn = ca.SX.eye(3) + skew(theta)  # first-order node rotation (SID convention)
        s = _dm(node.origin0) + nc.eta[0:3] + turn @ offset
        s_rate = nc.eta_rate[0:3] + ca.cross(theta_d, offset) + turn @ ddelta
        return MarkerLocal(s, turn @ _dm(marker.rotation), s_rate, theta_d, nc)

    def elastic_factors(self, loc: MarkerLocal):
        """The elastic columns of a node marker's T and W as products with the body
        rotation A pulled out: T_e = blockdiag(A, A, A, A) N_Q (12 x nq) and
        W_e = blockdiag(A, A) N_V (6 x nq), N_Q = d(s, vec X)/dq and
        N_V = d(omega x s + s', omega + theta')/dq' in K components (constant unless a
        driven offset enters). An element then contracts its 1 x 12 (or 6) row with A
        first and with the nq columns of N second: nq multiply-adds per nonzero of N
        instead of forming A N."""
        P_Q, N_Q, P_V, N_V = self.nodal_factors(loc)
        if self.nodal:      # the nodal coordinates' mode shapes: d eta / dq = E
            N_Q, N_V = N_Q @ _dm(loc.node.E), N_V @ _dm(loc.node.E)
        return P_Q, N_Q, P_V, N_V

    def nodal_factors(self, loc: MarkerLocal):
        """As :meth:`elastic_factors`, with N_Q, N_V taken with respect to the marker's
        nodal coordinates (eta, eta') in nodal mode: the products with their mode shapes
        E are left to the kernels' nodal maps (see :class:`NodalCoordinates`)."""
        wrt_x = loc.node.eta if self.nodal else self.q
        wrt_z = loc.node.eta_rate if self.nodal else self.qd
        N_Q = ca.jacobian(ca.vertcat(loc.s, ca.vec(loc.X)), wrt_x)
        N_V = ca.jacobian(ca.vertcat(ca.cross(self.omega_B, loc.s) + loc.s_rate,
                                     self.omega_B + loc.theta_rate), wrt_z)
        P_Q = ca.diagcat(self.A, self.A, self.A, self.A)
        P_V = ca.diagcat(self.A, self.A)
        return P_Q, N_Q, P_V, N_V


class MarkerKinematics:
    """Marker quantities Q, V and their sensitivities, built lazily and cached."""

    def __init__(self, marker: Marker, body: BodyKinematics, u_ns, u: ca.SX, du: ca.SX, p_ns):
        self.marker, self.body = marker, body
        self._u, self._du = u, du
        delta = ddelta = ca.SX.zeros(3, 1)
        if marker.displacement is not None:
            delta = as_sx_vector(marker.displacement(u_ns, p_ns), f"{marker.path}.displacement")
            ddelta = ca.jacobian(delta, u) @ du
        self.local = body.marker_local(marker, delta, ddelta)
        r, v, R, w = body.marker_state(self.local)
        self.Q = ca.vertcat(r, ca.vec(R))
        self.V = ca.vertcat(v, w)

    @cached_property
    def elastic_factors(self):
        """(P_Q, N_Q, P_V, N_V) of a flexible-body node marker
        (:meth:`FlexibleBodyKinematics.elastic_factors`), None for any other marker."""
        if not isinstance(self.body, FlexibleBodyKinematics) or self.marker.node is None:
            return None
        return self.body.elastic_factors(self.local)

    def contract_T(self, row: ca.SX) -> ca.SX:
        """row @ T (rows x n_z_b), the elastic columns associated as (row @ P_Q) @ N_Q."""
        ef = self.elastic_factors
        if ef is None:
            return row @ self.T
        return ca.horzcat(row @ self.T[:, :6], (row @ ef[0]) @ ef[1])

    def contract_T_nodal(self, row: ca.SX):
        """(row @ T's frame columns, row @ P_Q @ dQ/d eta) of a node marker in nodal mode:
        the elastic columns are the second times E."""
        P_Q, N_Q, _, _ = self.body.nodal_factors(self.local)
        return row @ self.T[:, :6], (row @ P_Q) @ N_Q

    def contract_W_nodal(self, load: ca.SX):
        """(W's frame columns^T load, (P_V dV/d eta')^T load) of a node marker in nodal
        mode: the elastic rows are E^T times the second."""
        _, _, P_V, N_V = self.body.nodal_factors(self.local)
        return self.W[:, :6].T @ load, N_V.T @ (P_V.T @ load)

    @property
    def nodal(self) -> NodalCoordinates | None:
        """The nodal coordinates this marker moves with, in nodal mode (else None)."""
        return self.local.node if getattr(self.body, "nodal", False) else None

    def contract_W(self, load: ca.SX) -> ca.SX:
        """W^T @ load (n_z_b x cols), the elastic rows associated as N_V^T (P_V^T load)."""
        ef = self.elastic_factors
        if ef is None:
            return self.W.T @ load
        return ca.vertcat(self.W[:, :6].T @ load, ef[3].T @ (ef[2].T @ load))

    @property
    def r(self) -> ca.SX:
        return self.Q[0:3]

    @cached_property
    def dQ_dx(self) -> ca.SX:
        """dQ/dx_b (12 x n_x_b), the quaternion columns written out
        (:func:`rotate_dp`), a node marker's elastic columns as P_Q N_Q."""
        b, loc = self.body, self.local
        if not b.has_coordinates:
            return ca.jacobian(self.Q, b.x)
        out = ca.SX(12, b.x.numel())
        out[0:3, 0:3] = ca.SX.eye(3)
        out[0:3, 3:7] = rotate_dp(b.p, loc.s)
        for k in range(3):
            out[3 + 3 * k:6 + 3 * k, 3:7] = rotate_dp(b.p, loc.X[:, k])
        ef = self.elastic_factors
        if ef is not None:            # (a K-frame marker does not move with q)
            out[:, 7:] = ef[0] @ ef[1]
        return out

    @cached_property
    def W(self) -> ca.SX:
        """dV/dz_b (6 x n_z_b): maps body velocities to marker (v, omega) in world axes."""
        return ca.jacobian(self.V, self.body.z)

    @cached_property
    def dV_dx(self) -> ca.SX:
        """dV/dx_b (6 x n_x_b), written out like dQ_dx."""
        b, loc = self.body, self.local
        if not b.has_coordinates:
            return ca.jacobian(self.V, b.x)
        rel_v = ca.cross(b.omega_B, loc.s) + loc.s_rate     # v_P - v in body axes
        rel_w = b.omega_B + loc.theta_rate
        out = ca.SX(6, b.x.numel())
        out[0:3, 3:7] = rotate_dp(b.p, rel_v)
        out[3:6, 3:7] = rotate_dp(b.p, rel_w)
        if isinstance(b, FlexibleBodyKinematics):
            out[:, 7:] = ca.diagcat(b.A, b.A) @ ca.jacobian(ca.vertcat(rel_v, rel_w), b.q)
        return out

    @cached_property
    def T(self) -> ca.SX:
        """dQ/dx_b Z_b (12 x n_z_b): Q' = T z_b + Qt_dot, the rate of Q (frame columns
        written out, :meth:`BodyKinematics.frame_T`, equal to dQ/dx Z on unit quaternions;
        a node marker's elastic columns from its factors)."""
        if not self.body.has_coordinates:
            return self.dQ_dx @ self.body.Zb
        frame = self.body.frame_T(self.local)
        ef = self.elastic_factors
        if ef is not None:
            return ca.horzcat(frame, ef[0] @ ef[1])
        n_el = self.body.z.numel() - 6         # a K-frame marker of a flexible body
        return ca.horzcat(frame, ca.SX(12, n_el)) if n_el else frame

    @cached_property
    def Qt_dot(self) -> ca.SX:
        """The explicit (driven) part of Q', dQ/du du."""
        return ca.jacobian(self.Q, self._u) @ self._du

    @cached_property
    def Q_dot(self) -> ca.SX:
        return self.T @ self.body.z + self.Qt_dot

    @cached_property
    def dQdot_dx(self) -> ca.SX:
        return ca.jacobian(self.Q_dot, self.body.x)
