"""Which element made a step non-finite: every element's own contribution evaluated at a
state, the blocks that hold NaN or inf named.

A failed step only knows that its matrix or solution stopped being finite; the kernels
sum all elements. :func:`nonfinite_blocks` takes the instrumented assembly of the audit
(each body's, force element's and constraint's contribution on its own, see
:mod:`modeler.audit.instrument`) and evaluates each contribution at the state, so the
message can say "strut (spring_damper): f, K" instead of "singular matrix".
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from .instrument import instrument


def nonfinite_blocks(model, t: float, x, z, u, du, p, jacobian: str = "full"
                     ) -> list[tuple[str, list[str]]]:
    """(element label, names of its non-finite blocks) for every element whose own
    contribution (f, K, D, A, M; g, G, g_t, C) holds NaN or inf at (t, x, z, u, du, p)."""
    inst = instrument(model, jacobian)
    args = inst.symbols.args()
    values = [np.asarray(v, dtype=float).ravel() for v in (t, x, z, u, du, p)]
    found = []
    for record in inst.records:
        if record.category == "model":
            continue
        bad = []
        for name, expr in record.contribution.items():
            if not isinstance(expr, (ca.SX, ca.MX, ca.DM)) or expr.numel() == 0:
                continue
            value = np.asarray(ca.Function("block", args, [expr])(*values), dtype=float)
            if not np.all(np.isfinite(value)):
                bad.append(name)
        if bad:
            found.append((record.label, bad))
    return found


def describe(found: list[tuple[str, list[str]]]) -> str:
    """One line for a message: ``strut (spring_damper): f, K; ...``."""
    return "; ".join(f"{label}: {', '.join(blocks)}" for label, blocks in found)
