"""An independent reference for the 3-D chain of ``models/chain.py`` (issue 21).

The same physical chain in minimal coordinates, written here without modeler's code:
q_i [rad] is the angle of hinge i (link i relative to link i-1, ground for i = 0), q = 0
the release pose, every link along +x at rest. Hinge i's axis is fixed in both links; in
the release pose (all link frames aligned with the world) it is a_i = R_x(+-tilt) e_y,
+tilt for even i, -tilt for odd i. Frames and units: world axes, z up, gravity -9.81 z
m/s^2; links are boxes of 0.1 x 0.01 x 0.01 m, 0.1 kg, with the solid-box inertia about
their centre; hinge i is at the joint between link i-1 and link i, the tip is the free end
of the last link.

Equations (Kane's / projected Newton-Euler form, exact, no differences):
  sum_i J_v,i^T m (a_i - g) + J_w,i^T (I_W,i alpha_i + w_i x I_W,i w_i) = 0,
with the world axes u_k = R_{k-1} a_k, J_w,i[:, k] = u_k and J_v,i[:, k] = u_k x (c_i - p_k)
for k <= i (c_i the centre of link i, p_k the position of hinge k), a_i = J_v,i qdd + the
velocity terms of the recursion w_i = w_{i-1} + u_i qd_i, alpha_i = alpha_{i-1} +
w_{i-1} x u_i qd_i (qdd = 0). Integrated by SciPy's DOP853 at rtol = atol = 1e-12.

Also here: the tip of modeler's chain from a run (:func:`modeler_tip`), its error against
the reference (:func:`tip_error`) and :func:`observed_order`, for the tests of either
runtime order and for ``benchmarks/run.py`` section (c).
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from functools import cached_property, lru_cache

import numpy as np
from scipy.integrate import solve_ivp

LINK_LENGTH = 0.1     # m
LINK_MASS = 0.1       # kg
SECTION = 0.01        # m, edge of the square cross-section
GRAVITY = 9.81        # m/s^2, along -z
RTOL = ATOL = 1e-12


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a x b of (..., 3) arrays (np.cross is slow on small ones)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def axis_rotations(axes: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations by angles (n,) [rad] about the unit vectors axes (n, 3)
    (Rodrigues: I + sin K + (1 - cos) K^2, K = [axis]x)."""
    n = len(angles)
    K = np.zeros((n, 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -axes[:, 2], axes[:, 1], -axes[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = axes[:, 2], -axes[:, 1], axes[:, 0]
    return (np.eye(3) + np.sin(angles)[:, None, None] * K
            + (1.0 - np.cos(angles))[:, None, None] * (K @ K))


@dataclass(frozen=True)
class Chain:
    """The chain's data: n links, tilt [deg] of the hinge axes (alternating sign)."""

    n: int
    tilt: float = 0.0
    length: float = LINK_LENGTH
    mass: float = LINK_MASS
    section: float = SECTION
    gravity: float = GRAVITY

    @cached_property
    def axes(self) -> np.ndarray:
        """(n, 3) hinge axes in the frame of the link before (= world in the release pose)."""
        angles = np.radians([self.tilt if i % 2 == 0 else -self.tilt for i in range(self.n)])
        return np.column_stack([np.zeros(self.n), np.cos(angles), np.sin(angles)])

    @cached_property
    def inertia(self) -> np.ndarray:
        """(3, 3) inertia of a link about its centre in link axes [kg m^2] (solid box)."""
        a, b = self.length, self.section
        return self.mass / 12.0 * np.diag([2 * b * b, a * a + b * b, a * a + b * b])

    @cached_property
    def lower(self) -> np.ndarray:
        """(n, n, 1) mask [i, k] of k <= i: hinge k moves link i."""
        return np.tril(np.ones((self.n, self.n)))[:, :, None]


def kinematics(chain: Chain, q: np.ndarray):
    """Link rotations R (n, 3, 3) link -> world, hinge positions p (n + 1, 3) [m] (p[n] the
    tip), link centres c (n, 3) [m] and world hinge axes u (n, 3)."""
    axes = chain.axes
    R = axis_rotations(axes, q)
    for i in range(1, chain.n):               # R_i = R_{i-1} Rot(a_i, q_i)
        R[i] = R[i - 1] @ R[i]
    ex = R[:, :, 0]                           # link axes along the chain
    p = np.vstack([np.zeros(3), np.cumsum(chain.length * ex, axis=0)])
    c = p[:-1] + 0.5 * chain.length * ex
    u = axes.copy()                           # u_i = R_{i-1} a_i
    u[1:] = np.einsum("ixy,iy->ix", R[:-1], axes[1:])
    return R, p, c, u


def _terms(chain: Chain, q: np.ndarray):
    """Kinematics, the Jacobians J_v, J_w (n, n, 3) [i, k]: d c_i / d q_k = u_k x (c_i - p_k)
    and d w_i / d qd_k = u_k for k <= i (0 for k > i), the world inertias I_W (n, 3, 3) and
    M (n, n)."""
    n = chain.n
    R, p, c, u = kinematics(chain, q)
    Jv = cross(np.broadcast_to(u[None], (n, n, 3)), c[:, None, :] - p[None, :n, :]) * chain.lower
    Jw = u[None, :, :] * chain.lower
    IW = R @ chain.inertia @ R.transpose(0, 2, 1)
    IJw = np.einsum("ixy,iky->ikx", IW, Jw)
    M = chain.mass * np.tensordot(Jv, Jv, axes=([0, 2], [0, 2])) \
        + np.tensordot(Jw, IJw, axes=([0, 2], [0, 2]))
    return R, p, c, u, Jv, Jw, IW, M


def mass_matrix(chain: Chain, q: np.ndarray) -> np.ndarray:
    """M(q) (n, n) [kg m^2] of the minimal coordinates."""
    return _terms(chain, q)[-1]


def accelerations(chain: Chain, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """qdd (n,) [rad/s^2] of the chain at (q, qd)."""
    R, p, c, u, Jv, Jw, IW, M = _terms(chain, q)
    # velocity terms (qdd = 0) from hinge to hinge: w_i = w_{i-1} + u_i qd_i,
    # alpha_i = alpha_{i-1} + w_{i-1} x u_i qd_i (u_i is fixed in link i-1)
    uq = u * qd[:, None]
    w = np.cumsum(uq, axis=0)
    w_before = np.vstack([np.zeros(3), w[:-1]])
    alpha = np.cumsum(cross(w_before, uq), axis=0)
    r = p[1:] - p[:-1]                                   # hinge i to hinge i + 1
    # a point at s r_i on link i: a_hinge_i + alpha_i x s r_i + w_i x (w_i x s r_i)
    link = cross(alpha, r) + cross(w, cross(w, r))
    a_hinge = np.vstack([np.zeros(3), np.cumsum(link, axis=0)[:-1]])
    a_c = a_hinge + 0.5 * link
    g = np.array([0.0, 0.0, -chain.gravity])
    Iw = np.einsum("ixy,iy->ix", IW, w)
    torque = np.einsum("ixy,iy->ix", IW, alpha) + cross(w, Iw)
    rhs = -(np.einsum("ikx,ix->k", Jv, chain.mass * (a_c - g))
            + np.einsum("ikx,ix->k", Jw, torque))
    return np.linalg.solve(M, rhs)


def energy(chain: Chain, q: np.ndarray, qd: np.ndarray) -> float:
    """Kinetic plus potential energy [J], potential zero at z = 0."""
    _, _, c, _ = kinematics(chain, q)
    return float(0.5 * qd @ mass_matrix(chain, q) @ qd
                 + chain.mass * chain.gravity * np.sum(c[:, 2]))


def tip_position(chain: Chain, q: np.ndarray) -> np.ndarray:
    """World position [m] of the free end of the last link."""
    return kinematics(chain, q)[1][-1]


@dataclass(frozen=True)
class Solution:
    """The reference at the requested times t (m,) [s]: q, qd (m, n), tip (m, 3) [m],
    energy (m,) [J]; nfev the right-hand side evaluations it took."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tip: np.ndarray
    energy: np.ndarray
    nfev: int


def solve(chain: Chain, times, q0=None, qd0=None, events=None, rtol: float = RTOL,
          atol: float = ATOL):
    """Integrate from rest at the release pose (or from q0, qd0) to max(times) with DOP853;
    returns the :class:`Solution` at ``times`` and SciPy's result (its t_events)."""
    n = chain.n
    times = np.atleast_1d(np.asarray(times, dtype=float))
    y0 = np.concatenate([np.zeros(n) if q0 is None else q0, np.zeros(n) if qd0 is None else qd0])

    def f(_t, y):
        return np.concatenate([y[n:], accelerations(chain, y[:n], y[n:])])
    sol = solve_ivp(f, (0.0, float(times.max())), y0, method="DOP853", t_eval=times,
                    rtol=rtol, atol=atol, events=events)
    if sol.status != 0:
        raise RuntimeError(f"chain reference n={n} tilt={chain.tilt}: {sol.message}")
    q, qd = sol.y[:n].T, sol.y[n:].T
    tips = np.array([tip_position(chain, qk) for qk in q])
    energies = np.array([energy(chain, qk, vk) for qk, vk in zip(q, qd)])
    return Solution(sol.t, q, qd, tips, energies, sol.nfev), sol


@lru_cache(maxsize=32)
def _reference(n: int, tilt: float, times: tuple) -> Solution:
    return solve(Chain(n, tilt), times)[0]


def reference(n: int, tilt: float, times) -> Solution:
    """The reference of the n-link chain at ``times`` [s], cached per arguments."""
    return _reference(int(n), float(tilt), tuple(float(t) for t in np.atleast_1d(times)))


# ------------------------------------------------------------ modeler's chain against it
def runtime_options(h: float, t_end: float, order: int = 1, **extra):
    """RuntimeOptions of a run of the given integrator ``order``; ``order`` is passed only
    where RuntimeOptions has the field (order 1 is the linearly implicit Euler either way)."""
    from modeler.runtime import RuntimeOptions

    if "order" in {f.name for f in fields(RuntimeOptions)}:
        extra["order"] = order
    elif order != 1:
        raise ValueError(f"order: this modeler has only the order-1 integrator "
                         f"(RuntimeOptions has no field 'order'), got order={order!r}")
    return RuntimeOptions(h=h, t_end=t_end, **extra)


@lru_cache(maxsize=16)
def built_chain(n: int, tilt: float, backend: str = "c"):
    """modeler's undamped chain of n links and tilt [deg], built for ``backend``."""
    from modeler.loader import load_model
    from modeler.pipeline import build

    return build(load_model("chain", {"n": str(n), "tilt": repr(float(tilt)),
                                      "damping": "0"}), backend)


def modeler_tip(built, h: float, t_end: float, order: int = 1, **runtime):
    """(t_final [s], tip position (3,) [m]) of a run of modeler's chain ``built``: the last
    body's reference point plus its rotation applied to (L/2, 0, 0)."""
    from modeler.pipeline import simulate
    from modeler.symbolic import parameter_vector

    meta = built.meta
    res = simulate(built, parameter_vector(meta), runtime_options(h, t_end, order, **runtime))
    if not res.ok:
        raise RuntimeError(f"chain run h={h} order={order}: {res.error}")
    last = len(meta.bodies) - 1
    r0 = meta.x_names.index(f"link{last}.rx")
    e0, e1, e2, e3 = res.x[-1, meta.quaternions[last]:meta.quaternions[last] + 4]
    # first column of the rotation matrix of Euler parameters (e0 the scalar part)
    ex = np.array([e0 * e0 + e1 * e1 - e2 * e2 - e3 * e3, 2 * (e1 * e2 + e0 * e3),
                   2 * (e1 * e3 - e0 * e2)])
    return float(res.t[-1]), res.x[-1, r0:r0 + 3] + 0.5 * LINK_LENGTH * ex


def tip_error(n: int, tilt: float, h: float, order: int = 1, t_end: float = 0.5,
              backend: str = "c", **runtime) -> float:
    """|tip - reference tip| [m] at t_end of modeler's undamped chain run at step h [s]."""
    t_final, tip = modeler_tip(built_chain(n, tilt, backend), h, t_end, order, **runtime)
    if abs(t_final - t_end) > 1e-9 * max(1.0, t_end):
        raise ValueError(f"tip_error: t_end = {t_end} is not a whole number of steps "
                         f"h = {h} (the run ended at {t_final})")
    return float(np.linalg.norm(tip - reference(n, tilt, [t_end]).tip[0]))


def observed_order(errors) -> np.ndarray:
    """log2 of the ratios of successive errors of step sizes halved each time."""
    e = np.asarray(errors, dtype=float)
    return np.log2(e[:-1] / e[1:])
