"""User force laws written as CasADi or SymPy expressions."""
from __future__ import annotations

import sys

import casadi as ca

_SYMPY_TO_CASADI = {
    "sqrt": ca.sqrt, "exp": ca.exp, "log": ca.log, "sin": ca.sin, "cos": ca.cos,
    "tan": ca.tan, "tanh": ca.tanh, "sinh": ca.sinh, "cosh": ca.cosh, "atan": ca.atan,
    "asin": ca.asin, "acos": ca.acos, "atan2": ca.atan2, "Abs": ca.fabs, "sign": ca.sign,
    "Min": ca.fmin, "Max": ca.fmax, "erf": ca.erf,
}


class LawError(ValueError):
    pass


def _loaded_sympy():
    """SymPy if something (a model file's law) has imported it, else None: its import
    takes about a second, and a law can only return or raise SymPy's types after it."""
    return sys.modules.get("sympy")


def user_law(elem, L, Ld, p_ns) -> ca.SX:
    """Evaluate ``elem.law(L, Ld, p)`` as CasADi; a SymPy result is converted."""
    sp = _loaded_sympy()
    retry = (TypeError, AttributeError) + ((sp.SympifyError,) if sp is not None else ())
    try:
        out = elem.law(L, Ld, p_ns)
    except retry as casadi_exc:
        out = _via_sympy(elem, L, Ld, p_ns, casadi_exc)
    sp = _loaded_sympy()
    if sp is not None and isinstance(out, sp.Basic):
        out = _via_sympy(elem, L, Ld, p_ns, None)
    try:
        out = ca.SX(out)
    except Exception as exc:  # noqa: BLE001 - report any conversion failure the same way
        raise LawError(f"{elem.name}.law: expected a scalar expression, got {out!r}") from exc
    if out.numel() != 1:
        raise LawError(f"{elem.name}.law: expected a scalar, got shape {out.shape}")
    return out


def _via_sympy(elem, L, Ld, p_ns, first_error):
    """Call the law with SymPy symbols and translate the result to CasADi."""
    import sympy as sp

    sL, sLd = sp.symbols("L Ld", real=True)
    names = sorted(p_ns._values)
    psyms = {n: sp.Symbol(n.replace(".", "__")) for n in names}
    sympy_ns = type(p_ns)(psyms, "parameter", p_ns._prefix)
    try:
        expr = sp.sympify(elem.law(sL, sLd, sympy_ns))
    except Exception as exc:  # noqa: BLE001
        cause = first_error or exc
        raise LawError(f"{elem.name}.law: could not evaluate the law with CasADi or SymPy "
                       f"symbols: {cause}") from exc
    used = [n for n in names if psyms[n] in expr.free_symbols]
    fn = sp.lambdify([sL, sLd] + [psyms[n] for n in used], expr,
                     modules=[_SYMPY_TO_CASADI, "math"])
    return fn(L, Ld, *[p_ns._values[n] for n in used])
