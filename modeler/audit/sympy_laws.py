"""Independent SymPy derivations of the elementary element laws.

Each law is written here again from its documented definition (docs/user-guide.md §3, the element
docstrings in :mod:`modeler.model.elements`), in SymPy, and differentiated symbolically. The
checker compares these derivatives with the CasADi ones (∂L/∂d̂, ∂L/∂Q̂ of force elements,
∂g/∂Q̂ of constraints) at the same numbers.

Placeholders as in :mod:`modeler.symbolic.element_laws`: per marker Q̂ = (r_W_P, vec(A_WP))
(12 values, column-major axes) and V̂ = (v_W_P, omega_W) (6 values); d̂ the element's
intermediate variables.

Register a reference for a new element type with :func:`register`; elements without one are
reported as "no SymPy reference".
"""
from __future__ import annotations

from typing import Callable

import numpy as np
import sympy as sp

from ..model import elements as el
from ..model.geometry import frame_with_z

#: element class -> builder(elem) -> (symbols, {block name: (value expr, wrt symbols)}, params)
_BUILDERS: dict[type, Callable] = {}


def register(cls: type):
    """Decorator: register a SymPy reference builder for element class ``cls``."""
    def wrap(fn):
        _BUILDERS[cls] = fn
        return fn
    return wrap


def _vec(name: str, n: int) -> sp.Matrix:
    return sp.Matrix(sp.symbols(f"{name}0:{n}", real=True))


def _r(Q: sp.Matrix) -> sp.Matrix:
    return Q[0:3, 0]


def _R(Q: sp.Matrix) -> sp.Matrix:
    """vec(A_WP) is column-major: axis k is Q[3 + 3k : 6 + 3k]."""
    return sp.Matrix.hstack(*[Q[3 + 3 * k:6 + 3 * k, 0] for k in range(3)])


def _const(a) -> sp.Matrix:
    return sp.Matrix(np.asarray(a, dtype=float))


def _frame(Q: sp.Matrix, marker, frame_B) -> sp.Matrix:
    """World axes of a frame A_BF of the marker's body: A_WP · A_BP^T · A_BF."""
    return _R(Q) * _const(marker.rotation.T @ np.asarray(frame_B, dtype=float))


class SympyReference:
    """Lambdified SymPy Jacobians of one element law.

    ``evaluate(values, params)`` with the placeholder values (d̂, Q̂, V̂ as NumPy arrays, in
    the order of the law blocks' placeholders) and parameter values by name returns
    {block name: matrix}.
    """

    def __init__(self, placeholders: list[sp.Matrix], blocks: dict, params: dict[str, sp.Symbol]):
        self.param_names = list(params)
        flat = [s for m in placeholders for s in m] + [params[n] for n in self.param_names]
        self.sizes = [len(m) for m in placeholders]
        self.blocks = {}
        for name, (value, wrt) in blocks.items():
            jac = sp.Matrix(value).jacobian(wrt)
            self.blocks[name] = sp.lambdify(flat, jac, modules="numpy")

    def evaluate(self, values: list[np.ndarray], params: dict[str, float]) -> dict[str, np.ndarray]:
        args = []
        for v, n in zip(values, self.sizes):
            v = np.asarray(v, dtype=float).reshape(-1)
            if v.size != n:
                raise ValueError(f"placeholder size {v.size}, expected {n}")
            args += list(v)
        args += [params[n] for n in self.param_names]
        return {k: np.array(fn(*args), dtype=float) for k, fn in self.blocks.items()}


def reference_for(elem) -> SympyReference | None:
    """The SymPy reference of ``elem``, or None if its type has none."""
    for cls in type(elem).__mro__:
        if cls in _BUILDERS:
            return _BUILDERS[cls](elem)
    return None


def _params(elem, keys) -> dict[str, sp.Symbol]:
    return {elem.params[k].name: sp.Symbol(f"p_{i}", real=True) for i, k in enumerate(keys)}


def _p(elem, key, table):
    return table[elem.params[key].name]


# ---------------------------------------------------------------------- force elements
def _point_to_point(prm, tension_of):
    """The loads of a point-to-point element, pulling P towards Q with ``tension_of(L, L')``
    (a SymPy expression): on P -tension e, on Q +tension e, e = (r_P - r_Q) / L, with
    d = (r_P - r_Q, v_P - v_Q); None when ``tension_of`` gives no expression in d and the
    parameters ``prm``."""
    d = _vec("d", 6)
    Q = [_vec("Q0_", 12), _vec("Q1_", 12)]
    V = [_vec("V0_", 6), _vec("V1_", 6)]
    pos, vel = d[0:3, 0], d[3:6, 0]
    L = sp.sqrt(pos.dot(pos))
    e = pos / L
    tension = tension_of(L, e.dot(vel))
    if tension is None or not isinstance(tension, sp.Expr) \
            or not tension.free_symbols <= set(d) | set(prm.values()):
        return None
    zero = sp.zeros(3, 1)
    loads = sp.Matrix.vstack(-tension * e, zero, tension * e, zero)
    return SympyReference([d, Q[0].col_join(Q[1]), V[0].col_join(V[1])],
                          {"dL/dd": (loads, d)}, prm)


@register(el.SpringDamper)
def _spring_damper(elem):
    """tension = k (L - l0) + c L' + F0 (docs/user-guide.md §3)."""
    prm = _params(elem, ("stiffness", "damping", "free_length", "preload"))
    k, c, l0, F0 = (_p(elem, key, prm) for key in ("stiffness", "damping", "free_length",
                                                    "preload"))
    return _point_to_point(prm, lambda L, Ld: k * (L - l0) + c * Ld + F0)


@register(el.ForceLaw)
def _force_law(elem):
    """tension = law(L, L', p) of the user, evaluated on SymPy symbols (the element's own
    parameters; p.k as in the model). None when the law cannot be evaluated on SymPy
    symbols (it uses CasADi functions, or model parameters outside the element): "no SymPy
    reference"."""
    from ..symbolic.namespaces import Namespace

    prm = _params(elem, tuple(elem.params))

    def tension(L, Ld):
        try:
            return sp.sympify(elem.law(L, Ld, Namespace(prm, "parameter", elem.name)))
        except Exception:  # noqa: BLE001 - any failure: no reference, reported as such
            return None

    return _point_to_point(prm, tension)


@register(el.Bushing)
def _bushing(elem):
    """F_K = -(k d_K + c d_K'), F = A_WK F_K on P; on Q: -F and the moment of F about Q
    (-(r_P - r_Q) x F); with ``rotational`` also T = A_WK (-(kr theta + cr omega_rel))."""
    d = _vec("d", 12)
    Q0, Q1 = _vec("Q0_", 12), _vec("Q1_", 12)
    V = _vec("V", 12)
    keys = ["kx", "ky", "kz", "cx", "cy", "cz"]
    if elem.rotational:
        keys += ["krx", "kry", "krz", "crx", "cry", "crz"]
    prm = _params(elem, keys)
    k = sp.Matrix([_p(elem, "k" + a, prm) for a in "xyz"])
    c = sp.Matrix([_p(elem, "c" + a, prm) for a in "xyz"])
    P, Qm = elem.markers
    A_WK = _frame(Q1, Qm, elem.frame_Q)
    F_K = -(k.multiply_elementwise(d[0:3, 0]) + c.multiply_elementwise(d[3:6, 0]))
    T_K = sp.zeros(3, 1)
    if elem.rotational:
        kr = sp.Matrix([_p(elem, "kr" + a, prm) for a in "xyz"])
        cr = sp.Matrix([_p(elem, "cr" + a, prm) for a in "xyz"])
        T_K = -(kr.multiply_elementwise(d[6:9, 0]) + cr.multiply_elementwise(d[9:12, 0]))
    F, T = A_WK * F_K, A_WK * T_K
    arm = _r(Q0) - _r(Q1)
    loads = sp.Matrix.vstack(F, T, -F, -T - arm.cross(F))
    Qall = Q0.col_join(Q1)
    return SympyReference([d, Qall, V], {"dL/dd": (loads, d), "dL/dQ": (loads, Qall)}, prm)


@register(el.AntiRollBar)
def _anti_roll_bar(elem):
    """delta = s_L - s_R - (s_L0 - s_R0), s = n . (r_P - r_Q), n = A_WQ A_BQ^T n_B; force
    k delta on P_L along -n_L and on P_R along +n_R; on each Q the opposite force and its
    moment -(r_P - r_Q) x F (the reaction at the point of P)."""
    d = _vec("d", 2)
    Qs = [_vec(f"Q{j}_", 12) for j in range(4)]
    V = _vec("V", 24)
    prm = _params(elem, ("stiffness",))
    k = _p(elem, "stiffness", prm)
    force = k * (d[0] - d[1] - elem.offset0)
    zero = sp.zeros(3, 1)
    loads = []
    for side, sign in ((0, -1), (1, 1)):
        P, Q = Qs[2 * side], Qs[2 * side + 1]
        n = _R(Q) * _const(elem.markers[2 * side + 1].rotation.T @ elem.axis_B[side])
        F = sign * force * n
        loads += [F, zero, -F, -(_r(P) - _r(Q)).cross(F)]
    loads = sp.Matrix.vstack(*loads)
    Qall = sp.Matrix.vstack(*Qs)
    return SympyReference([d, Qall, V], {"dL/dd": (loads, d), "dL/dQ": (loads, Qall)}, prm)


# ---------------------------------------------------------------------- constraints
def _locks(RP, RQ):
    return sp.Matrix([RP[:, 0].dot(RQ[:, 1]), RP[:, 1].dot(RQ[:, 2]), RP[:, 2].dot(RQ[:, 0])])


def _constraint(elem, residual, prm=None):
    Q0, Q1 = _vec("Q0_", 12), _vec("Q1_", 12)
    Qall = Q0.col_join(Q1)
    g = residual(Q0, Q1)
    return SympyReference([Qall], {"dg/dQ": (g, Qall)}, prm or {})


@register(el.ConnectionRod)
def _connection_rod(elem):
    """g = (|r_P - r_Q|^2 - l^2) / (2 l) [m]; a driven length has no reference here."""
    if elem.driven_length is not None:
        return None
    prm = _params(elem, ("length",))
    length = _p(elem, "length", prm)

    def g(Q0, Q1):
        d = _r(Q0) - _r(Q1)
        return sp.Matrix([(d.dot(d) - length ** 2) / (2 * length)])
    return _constraint(elem, g, prm)


@register(el.Spherical)
def _spherical(elem):
    """r_P - r_Q = 0 [m]."""
    return _constraint(elem, lambda Q0, Q1: _r(Q0) - _r(Q1))


@register(el.Revolute)
def _revolute(elem):
    """r_P = r_Q, z_P · x_Q = 0, z_P · y_Q = 0 (joint frames on both bodies)."""
    P, Qm = elem.markers

    def g(Q0, Q1):
        RP, RQ = _frame(Q0, P, elem.frame_P), _frame(Q1, Qm, elem.frame_Q)
        return (_r(Q0) - _r(Q1)).col_join(sp.Matrix([RP[:, 2].dot(RQ[:, 0]),
                                                      RP[:, 2].dot(RQ[:, 1])]))
    return _constraint(elem, g)


@register(el.PointOnAxis)
def _point_on_axis(elem):
    """n_k^T (r_P - r_Q) = 0, k = 1, 2, with n_k ⟂ the axis, fixed in Q's body."""
    _, Qm = elem.markers

    def g(Q0, Q1):
        N = _frame(Q1, Qm, frame_with_z(elem.axis_B))
        d = _r(Q0) - _r(Q1)
        return sp.Matrix([N[:, 0].dot(d), N[:, 1].dot(d)])
    return _constraint(elem, g)


@register(el.Prismatic)
def _prismatic(elem):
    """x_Q · d = y_Q · d = 0 and three rotation locks."""
    P, Qm = elem.markers

    def g(Q0, Q1):
        RP, RQ = _frame(Q0, P, elem.frame_P), _frame(Q1, Qm, elem.frame_Q)
        d = _r(Q0) - _r(Q1)
        return sp.Matrix([RQ[:, 0].dot(d), RQ[:, 1].dot(d)]).col_join(_locks(RP, RQ))
    return _constraint(elem, g)


@register(el.Fixed)
def _fixed(elem):
    """r_P = r_Q and three rotation locks."""
    P, Qm = elem.markers

    def g(Q0, Q1):
        RP, RQ = _frame(Q0, P, elem.frame_P), _frame(Q1, Qm, elem.frame_Q)
        return (_r(Q0) - _r(Q1)).col_join(_locks(RP, RQ))
    return _constraint(elem, g)
