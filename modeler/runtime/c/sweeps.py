"""The triangular sweeps of a factor, written out as straight-line C (generation time).

After P A P^T = L U (:class:`~.plan.Factor`), a solve is a forward sweep y = L^-1 P b and a
backward sweep y = U^-1 y, x = P^T y. The runtime's loops (``modeler_linalg.c``) walk the
fill pattern through index arrays: every multiply-add loads its column index, and every row
ends its loop with a branch whose trip count changes from row to row. The pattern is fixed
at generation time, so the sweeps can be printed instead, one statement per row with
constant offsets (``y[i] = b[p] - v[q] * y[j] - ...``). The terms keep the loops' order
(ascending columns forward, descending backward, subtracted one by one), so the written
sweeps give the loops' results to the last bit (``-std=c99`` keeps the compiler from
contracting them into fused multiply-adds, in the loops and here alike).

Measured on the flexible Camry (stand-alone harness, benchmarks/README.md): the step's
solve 1.5 -> 0.7 us, the projection's zero-top solve 0.75 -> 0.26 us. The factorisations
stay loops: written out, the projection's L D L^T ran no faster and the step's LU slower
(its 18k updates are bound by their loads and stores, not by the loop overhead).
"""
from __future__ import annotations

from .plan import Factor

#: beyond this many multiply-adds (both sweeps) the sweeps stay loops: the code would grow
#: past ~300 KB per factor (a chain of 80 bodies has ~6k) for a compile-time cost
SWEEPS_MAX_TERMS = 20000


def sweep_terms(f: Factor, zero_top: bool) -> int:
    """Multiply-adds of one solve's two sweeps (the zero-top forward sweep: live rows)."""
    forward = len(f.live_pos) if zero_top else sum(f.diag[i] - f.rowptr[i] for i in range(f.n))
    return forward + sum(f.rowptr[i + 1] - f.diag[i] - 1 for i in range(f.n))


def _statement(head: str, terms: list[str], tail: str = ";", width: int = 96) -> list[str]:
    """``head`` followed by the terms and ``tail``, wrapped after whole terms (continuation
    lines indented by 4 more)."""
    lines, line = [], head
    for term in terms:
        if len(line) + len(term) > width:
            lines.append(line)
            line = "    "
        line += term
    return lines + [line + tail]


def sweep_body(f: Factor, zero_top: bool) -> list[str] | None:
    """Statements of ``void sweeps(const double* v, const double* b, double* x, double* y)``
    (v: the factors, b: the right-hand side, x: the solution, original order; y: n doubles
    of work), or None when the factor is too large (:data:`SWEEPS_MAX_TERMS`). zero_top: the
    right-hand side vanishes in the first n_zero unknowns (``modeler_lu_solve_zero_top``):
    the forward sweep visits the live rows only."""
    if sweep_terms(f, zero_top) > SWEEPS_MAX_TERMS:
        return None
    col, lines = f.col, []

    def terms(positions) -> list[str]:
        return [f" - v[{p}] * y[{col[p]}]" for p in positions]

    if zero_top:
        live = set(f.live_rows)
        lines += [f"y[{i}] = 0.0;" for i in range(f.n) if i not in live]
        for r, i in enumerate(f.live_rows):
            lines += _statement(f"y[{i}] = b[{f.perm[i]}]",
                                terms(f.live_pos[f.live_ptr[r]:f.live_ptr[r + 1]]))
    else:
        for i in range(f.n):
            lines += _statement(f"y[{i}] = b[{f.perm[i]}]", terms(range(f.rowptr[i], f.diag[i])))
    for i in reversed(range(f.n)):
        lines += _statement(f"y[{i}] = (y[{i}]", terms(range(f.rowptr[i + 1] - 1, f.diag[i], -1)),
                            f") * v[{f.diag[i]}];")
    lines += [f"x[{f.perm[i]}] = y[{i}];" for i in range(f.n)]
    # a model without constraints never reads the projection's b (nor, without pivots, v)
    unused = [name for name in ("v", "b") if not any(f"{name}[" in line for line in lines)]
    return [f"(void){name};" for name in unused] + lines
