"""Index loops of the C runtime written out as straight-line C for one model (generation time).

The runtime's loops (``modeler_runtime.c``, ``modeler_linalg.c``) walk fixed sparsity
patterns through index arrays: every multiply-add loads its indices, and every row ends its
loop with a branch whose trip count changes from row to row. The patterns are known when
the model's code is generated, so two of those loops are printed instead, with constant
offsets and in exactly the loops' order of operations, so the results are the same to the
last bit (with the default ``-ffp-contract=fast`` both forms fuse the same multiply-add
chains; tests/test_c_runtime.py compares the trajectories bit for bit):

- the two **triangular sweeps** of a solve with a factor (:class:`~.plan.Factor`): a
  forward sweep y = L^-1 P b and a backward sweep y = U^-1 y, x = P^T y, one statement per
  row (``y[i] = b[p] - v[q] * y[j] - ...``; ascending columns forward, descending
  backward, subtracted one by one);
- the **row-wise sparse products** y += alpha A v of a kernel output by rows
  (:class:`~.plan.Rows`; glue.WRITTEN_PRODUCTS says which: G z), with the loop's four
  partial sums per row;
- the step matrix's **sums of products** K S Z and C S Z (:class:`~.plan.Products`), one
  sum per destination entry from 0.0 in the pairs' order.

Written out, the solves and products lose their loop overhead; the factorisations stay
loops, since their updates are bound by loads and stores (benchmarks/README.md has the
measurements).
"""
from __future__ import annotations

from modeler.codegen.options import CodegenOptions

from .plan import Factor, Products, Rows

#: the default bound on written-out terms (CodegenOptions.max_unrolled_terms): beyond it the
#: loops stay, since the compile time grows faster than the function
MAX_TERMS = CodegenOptions().max_unrolled_terms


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


def sweep_body(f: Factor, zero_top: bool, max_terms: int = MAX_TERMS) -> list[str] | None:
    """Statements of ``void sweeps(const double* v, const double* b, double* x, double* y)``
    (v: the factors, b: the right-hand side, x: the solution, original order; y: n doubles
    of work), or None when the factor is too large (``max_terms``). zero_top: the
    right-hand side vanishes in the first n_zero unknowns (``modeler_lu_solve_zero_top``):
    the forward sweep visits the live rows only."""
    if sweep_terms(f, zero_top) > max_terms:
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
    return _with_voids(lines, ("v", "b", "x", "y"))


def matvec_body(rows: Rows, max_terms: int = MAX_TERMS) -> list[str] | None:
    """Statements of ``void matvec_add(const double* nz, double alpha, const double* v,
    double* y)``: y += alpha A v for the output A by rows (nz: its nonzeros in the kernel's
    order), each row's terms in four partial sums as ``rows_matvec_add`` takes them (term t
    into sum t % 4, a remainder after the last full group of four into the first), or None
    beyond ``max_terms``."""
    if len(rows.pos) > max_terms:
        return None
    lines = []
    for i in range(len(rows.ptr) - 1):
        p0, end = rows.ptr[i], rows.ptr[i + 1]
        full = p0 + (end - p0) // 4 * 4
        sums: list[list[str]] = [[], [], [], []]
        for p in range(p0, end):
            sums[(p - p0) % 4 if p < full else 0].append(f" + nz[{rows.pos[p]}] * v[{rows.col[p]}]")
        tokens = []
        for k, terms in enumerate(sums):
            tokens += [" + " if k % 2 else ("(" if k == 0 else ") + ("), "(0.0", *terms, ")"] \
                if terms else [" + " if k % 2 else ("(" if k == 0 else ") + ("), "0.0"]
        lines += _statement(f"y[{i}] += alpha * (", tokens, "));")
    return _with_voids(lines, ("nz", "alpha", "v", "y"))


def products_body(pr: Products, max_terms: int = MAX_TERMS) -> list[str] | None:
    """Statements of ``void add_products(const double* a, const double* b, double alpha,
    double* y)``: y[dest[g]] += alpha (sum of a[i] b[j] over group g's pairs, in order from
    0.0), as ``add_products`` takes them, or None beyond ``max_terms``."""
    if len(pr.pairs) > max_terms:
        return None
    lines = []
    for g, d in enumerate(pr.dest):
        terms = [f" + a[{i}] * b[{j}]" for i, j in pr.pairs[pr.ptr[g]:pr.ptr[g + 1]]]
        lines += _statement(f"y[{d}] += alpha * (0.0", terms, ");")
    return _with_voids(lines, ("a", "b", "alpha", "y"))


def _with_voids(lines: list[str], names: tuple[str, ...]) -> list[str]:
    """``lines`` after ``(void)name;`` for every parameter: a model without constraints never
    reads the projection's b, an empty product none of its inputs, and a cast of a parameter
    that is used costs nothing (no guessing from the text which ones are)."""
    return [f"(void){name};" for name in names] + lines
