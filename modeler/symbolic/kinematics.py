"""Body and marker kinematics with their sensitivities, shared by constraints and forces.

Per body b: position coordinates x_b = (r_W_B, p_WB) and velocity coordinates
z_b = (v_W_B, omega_B). Per marker P the **marker quantities** are

    Q_P = (r_W_P, vec(A_WP))   12 position-level values (vec is column-major: the three axes)
    V_P = (v_W_P, omega_W)      6 velocity-level values, world components

with V_P = W_P z_b + (a driven displacement's rate). The sensitivities dQ_P/dx_b,
W_P = dV_P/dz_b and dV_P/dx_b (for forces) and T_P = dQ_P/dx_b Z_b with the rate
Q_P' = T_P z_b + dQ_P/du du (for constraints) are computed once per marker and shared by
every element that uses the marker: they are the ∂d/∂x factors of the chain rule.
"""
from __future__ import annotations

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

    def marker_state(self, marker: Marker, delta: ca.SX, ddelta: ca.SX):
        """World position, velocity, frame and angular velocity of a marker whose body
        position is shifted by the driven offset ``delta`` (rate ``ddelta``)."""
        s = _dm(marker.position) + delta
        r = self.r + self.A @ s
        v = self.v + self.A @ (ca.cross(self.omega_B, s) + ddelta)
        return r, v, self.A @ _dm(marker.rotation), self.omega_W

    @property
    def omega_W(self) -> ca.SX:
        return self.A @ self.omega_B


class FlexibleBodyKinematics(BodyKinematics):
    """A flexible body: x_b = (r, p, q), z_b = (v, omega_K, q'); markers on interface nodes
    move with the node's translational (phi) and rotational (psi) mode shapes."""

    def __init__(self, body, x_b, z_b, x_slice, z_slice):
        super().__init__(body, x_b, z_b, x_slice, z_slice)
        self.sid = body.sid
        self.q, self.qd = x_b[7:], z_b[6:]

    def Z(self) -> ca.SX:
        nq = self.sid.nq
        Z = ca.SX.zeros(7 + nq, 6 + nq)
        Z[0:3, 0:3] = ca.SX.eye(3)
        Z[3:7, 3:6] = 0.5 * body_rate_matrix(self.p).T
        Z[7:, 6:] = ca.SX.eye(nq)
        return Z

    def marker_state(self, marker: Marker, delta: ca.SX, ddelta: ca.SX):
        node = marker.node
        if node is None:  # a point of the reference frame K itself
            return super().marker_state(marker, delta, ddelta)
        offset = _dm(marker.node_offset) + delta
        u_el = _dm(node.phi) @ self.q
        theta = _dm(node.psi) @ self.q if node.psi is not None else ca.SX.zeros(3, 1)
        theta_d = _dm(node.psi) @ self.qd if node.psi is not None else ca.SX.zeros(3, 1)
        turn = ca.SX.eye(3) + skew(theta)  # first-order node rotation (SID convention)
        s = _dm(node.origin0) + u_el + turn @ offset
        s_rate = _dm(node.phi) @ self.qd + ca.cross(theta_d, offset) + turn @ ddelta
        r = self.r + self.A @ s
        v = self.v + self.A @ (ca.cross(self.omega_B, s) + s_rate)
        R = self.A @ turn @ _dm(marker.rotation)
        w = self.A @ (self.omega_B + theta_d)
        return r, v, R, w

    def elastic_factors(self, marker: Marker, delta: ca.SX, ddelta: ca.SX):
        """The elastic columns of a node marker's T and W as products with the body
        rotation A pulled out: T_e = blockdiag(A, A, A, A) N_Q (12 x nq) and
        W_e = blockdiag(A, A) N_V (6 x nq), N_Q = d(s, vec(turn R_m))/dq and
        N_V = d(omega x s + s', omega + theta')/dq' in K components (constant unless a
        driven offset enters). An element then contracts its 1 x 12 (or 6) row with A
        first and with the nq columns of N second: nq multiply-adds per nonzero of N
        instead of forming A N."""
        offset = _dm(marker.node_offset) + delta
        node = marker.node
        theta = _dm(node.psi) @ self.q if node.psi is not None else ca.SX.zeros(3, 1)
        theta_d = _dm(node.psi) @ self.qd if node.psi is not None else ca.SX.zeros(3, 1)
        turn = ca.SX.eye(3) + skew(theta)
        s = _dm(node.origin0) + _dm(node.phi) @ self.q + turn @ offset
        s_rate = _dm(node.phi) @ self.qd + ca.cross(theta_d, offset) + turn @ ddelta
        N_Q = ca.jacobian(ca.vertcat(s, ca.vec(turn @ _dm(marker.rotation))), self.q)
        N_V = ca.jacobian(ca.vertcat(ca.cross(self.omega_B, s) + s_rate,
                                     self.omega_B + theta_d), self.qd)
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
        r, v, R, w = body.marker_state(marker, delta, ddelta)
        self.Q = ca.vertcat(r, ca.vec(R))
        self.V = ca.vertcat(v, w)
        self._delta, self._ddelta = delta, ddelta

    @cached_property
    def elastic_factors(self):
        """(P_Q, N_Q, P_V, N_V) of a flexible-body node marker
        (:meth:`FlexibleBodyKinematics.elastic_factors`), None for any other marker."""
        if getattr(self.marker, "node", None) is None or not hasattr(self.body, "q"):
            return None
        return self.body.elastic_factors(self.marker, self._delta, self._ddelta)

    def contract_T(self, row: ca.SX) -> ca.SX:
        """row @ T (rows x n_z_b), the elastic columns associated as (row @ P_Q) @ N_Q."""
        ef = self.elastic_factors
        if ef is None:
            return row @ self.T
        return ca.horzcat(row @ self.T[:, :6], (row @ ef[0]) @ ef[1])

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
        return ca.jacobian(self.Q, self.body.x)

    @cached_property
    def W(self) -> ca.SX:
        """dV/dz_b (6 x n_z_b): maps body velocities to marker (v, omega) in world axes."""
        return ca.jacobian(self.V, self.body.z)

    @cached_property
    def dV_dx(self) -> ca.SX:
        return ca.jacobian(self.V, self.body.x)

    @cached_property
    def T(self) -> ca.SX:
        """dQ/dx_b Z_b (12 x n_z_b): Q' = T z_b + Qt_dot, the exact rate of Q."""
        return self.dQ_dx @ self.body.Zb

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
