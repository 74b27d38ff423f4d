"""Generation-time analysis for the C runtime: fixed sparse patterns and elimination order.

Everything here depends only on the kernels' sparsity patterns, never on values, so it is
computed once when the C sources are generated and emitted as static index arrays
(``<model>_model.c``). The C runtime then does a fixed amount of work per step.

Two saddle systems are factored (unknowns: velocity coordinates, then constraint rows)::

    step        [ T  G^T ]   T = M - h D - h^2 K S Z     (n_z x n_z)
                [ B   0  ]   B = G + h C S Z             (n_g x n_z)
    projection  [ W  G^T ]   W = M or I
                [ G   0  ]

S = (I - h A)^-1 is block diagonal: A only couples the coordinates of each quaternion, so
the blocks are the connected components of A's pattern (4x4 per body, 1x1 elsewhere) and
S Z is stored as one small dense block per component.

Each saddle matrix is factored as P A P^T = L U (the symmetric projection matrix as
L D L^T on the same storage) without pivoting, on the fill pattern of a symbolic
elimination in a fixed order: minimum degree, except that a constraint row may only
be eliminated after every velocity coordinate it touches, or that order with all velocity
coordinates first, whichever the cost model says is cheaper. The (1,1) block is a perturbed
mass matrix, so the velocity pivots are nonzero, and a constraint row's pivot is then an
entry of -B T^-1 G^T, nonzero while the constraints are independent. The runtime still
checks every pivot and reports a singular matrix.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from modeler.codegen.ir import Sparsity
from modeler.kernel_meta import ConstraintMeta, KernelMeta


#: column-compressed (CSC) pattern of a kernel output, CasADi's order (the code generator's)
Pattern = Sparsity


@dataclass
class Factor:
    """Fill pattern of P A P^T = L U for an n x n matrix, rows in pivot order (CSR).

    With condensed coordinates (``cond``, see :class:`Condensed`) the sparse part is the
    n x n system of the other unknowns and ``size`` counts them all; original indices are
    those of the whole system. perm[k]: original index of the k-th pivot; rowptr/col:
    pattern of L + U (columns sorted, permuted indices); diag[k]: position of the pivot in
    col; flops: multiply-adds of one LU of the sparse part. The U part of row k (after the pivot) as runs of consecutive columns:
    runs run_ptr[k] .. run_ptr[k+1]-1, run r stored from position run_pos[r], run_len[r]
    entries long. The pattern is structurally symmetric: tpos[p] is the position of the
    transposed entry. The runtime eliminates right-looking, pivot by pivot: for each run of
    row k and each L entry (i, k) (k's U entries q in order, i = col[q], at tpos[q]), row i
    is updated from position target[t] (t counting up), a dense axpy of the run's length.
    Every entry receives its updates in increasing pivot order, as in the row-by-row
    algorithm, so the factors are the same to the last bit. The index lists are derived
    from the pattern when the Factor is made.

    Right-hand sides that vanish in the first ``n_zero`` original unknowns (the
    projection's [0; -c]) leave every forward-sweep unknown zero that no nonzero one
    reaches through L: the sweep then visits only the rows live_rows, row live_rows[r]
    with its L entries at positions live_pos[live_ptr[r]:live_ptr[r+1]] (live columns).
    With n_zero = 0 the lists stay empty (no such solves).

    A ``symmetric`` matrix (the projection's [W G^T; G 0]) is factored as L D L^T on the same
    storage: pivot k takes its multipliers from its U row (l_ik = u_ki / u_kk) and updates
    only the upper parts (columns >= i) of the rows below, half of the work. Those updates
    are the quadruples sym[4 t: 4 t + 4] = (destination, source, length, multiplier
    position), t in sym_ptr[k] .. sym_ptr[k+1]-1; L and U then sit where the LU keeps them,
    so the same solves apply.
    """

    n: int
    perm: list[int]
    rowptr: list[int]
    col: list[int]
    diag: list[int]
    flops: int
    position: dict[tuple[int, int], int] = field(repr=False)
    n_zero: int = 0
    symmetric: bool = False
    run_ptr: list[int] = field(init=False)
    run_pos: list[int] = field(init=False)
    run_len: list[int] = field(init=False)
    tpos: list[int] = field(init=False)
    target: list[int] = field(init=False)
    live_rows: list[int] = field(init=False)
    live_ptr: list[int] = field(init=False)
    live_pos: list[int] = field(init=False)
    sym_ptr: list[int] = field(init=False)     # (symmetric only; then run_*, target empty)
    sym: list[int] = field(init=False)
    cond: Condensed | None = None

    def __post_init__(self) -> None:
        n, rowptr, col, diag = self.n, self.rowptr, self.col, self.diag
        at = {(k, col[p]): p for k in range(n) for p in range(rowptr[k], rowptr[k + 1])}
        self.run_ptr, self.run_pos, self.run_len = [0], [], []
        run_col = []
        for k in range(n):
            for p in range(diag[k] + 1, rowptr[k + 1]):
                if p > diag[k] + 1 and col[p] == col[p - 1] + 1:
                    self.run_len[-1] += 1
                else:
                    run_col.append(col[p])
                    self.run_pos.append(p)
                    self.run_len.append(1)
            self.run_ptr.append(len(run_col))
        self.tpos = [at[(col[p], k)] for k in range(n) for p in range(rowptr[k], rowptr[k + 1])]
        self.target = [at[(col[q], run_col[r])] for k in range(n if not self.symmetric else 0)
                       for r in range(self.run_ptr[k], self.run_ptr[k + 1])
                       for q in range(diag[k] + 1, rowptr[k + 1])]
        self.sym_ptr, self.sym = ([0] if self.symmetric else []), []
        for k in range(n if self.symmetric else 0):
            for q in range(diag[k] + 1, rowptr[k + 1]):
                i = col[q]
                for r in range(self.run_ptr[k], self.run_ptr[k + 1]):
                    c0, length = run_col[r], self.run_len[r]
                    skip = max(0, i - c0)
                    if skip < length:
                        self.sym += [at[(i, c0 + skip)], self.run_pos[r] + skip,
                                     length - skip, self.tpos[q]]
            self.sym_ptr.append(len(self.sym) // 4)
        if self.symmetric:     # the runs only serve to derive sym: the runtime needs neither
            self.run_ptr, self.run_pos, self.run_len = [], [], []
        live = [False] * n
        self.live_rows, self.live_ptr, self.live_pos = [], ([0] if self.n_zero else []), []
        for i in range(n if self.n_zero else 0):
            reached = [p for p in range(rowptr[i], diag[i]) if live[col[p]]]
            live[i] = self.perm[i] >= self.n_zero or bool(reached)
            if live[i]:
                self.live_rows.append(i)
                self.live_pos += reached
                self.live_ptr.append(len(self.live_pos))

    @property
    def nnz(self) -> int:
        """Doubles of storage: L + U, then the condensed blocks."""
        return len(self.col) + (self.cond.size if self.cond else 0)

    @property
    def size(self) -> int:
        """Unknowns of the whole system (the sparse pivots and the condensed coordinates)."""
        return self.n + (len(self.cond.cols) if self.cond else 0)

    @property
    def update_flops(self) -> int:
        """Multiply-adds of one factorisation as the runtime does it (L D L^T: about half),
        the condensation included."""
        lu = sum(self.sym[2::4]) if self.symmetric else self.flops
        return lu + (self.cond.flops(self.symmetric) if self.cond else 0)

    def pos(self, i: int, j: int) -> int:
        """Storage position of original entry (i, j); it must be in the pattern."""
        return self.position[(i, j)]


@dataclass
class Condensed:
    """Velocity coordinates eliminated before the sparse LU, group by group.

    A velocity coordinate is condensable when its row and column of the velocity block
    hold only the diagonal: it couples to the rest only through the constraint rows of its
    G column (the elastic coordinates of a modal body at inertia order 0 under the modal
    Jacobian: Me - h De - h^2 Ke is diagonal). Consecutive coordinates with the same
    constraint rows form a group g (c coordinates from col0, r rows) whose entries sit in
    dense blocks after the sparse L + U storage: e (the c diagonal entries), b (B's r x c
    block, row-major: B[i, k] at b + i c + k, padded with zero rows to a multiple of 4) and
    gt (G^T's c x r block, row-major with its rows padded to a multiple of 8: G^T[k, i] at
    gt + k pad8(r) + i). Eliminating the group subtracts B E^-1 G^T from the r x r block of
    its rows, entry (i, l) at the sparse position s[s_off + i r + l]: a small dense matrix
    product (register tiles of 4 x 8) instead of c sparse pivots with r x r updates each.
    The padding is never written, so it stays zero (the runtime zeroes the storage).

    grp[8 g: 8 g + 8] = (c, r, e, b, gt, s_off, col0, row_off); rows[row_off: row_off + r]
    are original indices of the constraint rows.
    """

    grp: list[int]
    rows: list[int]
    s: list[int]
    cols: list[int]
    size: int

    @property
    def n_groups(self) -> int:
        return len(self.grp) // 8

    def flops(self, symmetric: bool = False) -> int:
        """Multiply-adds of one condensation: the r x r product (its upper triangle when
        symmetric) and the scaling of B."""
        return sum(c * ((r * (r + 1) // 2 if symmetric else r * r) + r)
                   for c, r in zip(self.grp[0::8], self.grp[1::8]))


#: a group of fewer condensable coordinates is left to the sparse LU (it costs about as much
#: there; the chain's translations, one coordinate per group, stay sparse)
MIN_CONDENSED = 4


def _condensable(n_z: int, entries: set[tuple[int, int]]) -> list[tuple[list[int], list[int]]]:
    """Groups (coordinates, constraint rows) of condensable velocity coordinates (see
    :class:`Condensed`): runs of consecutive coordinates with the same rows, at least
    MIN_CONDENSED long, in increasing order."""
    adj: list[set[int]] = [set() for _ in range(n_z)]
    for i, j in entries:
        if i != j:
            if i < n_z:
                adj[i].add(j)
            if j < n_z:
                adj[j].add(i)
    groups: list[tuple[list[int], list[int]]] = []
    for j in range(n_z):
        if any(v < n_z for v in adj[j]):
            continue
        rows = sorted(adj[j])
        if groups and groups[-1][0][-1] == j - 1 and groups[-1][1] == rows:
            groups[-1][0].append(j)
        else:
            groups.append(([j], rows))
    return [g for g in groups if len(g[0]) >= MIN_CONDENSED]


def _with_condensed(f: Factor, keep: list[int],
                    groups: list[tuple[list[int], list[int]]]) -> Factor:
    """``f`` (a factor of the reduced system, unknowns ``keep``) in the original indices,
    with the condensed groups' blocks appended to its storage."""
    if f.n_zero:      # the velocity unknowns of the whole system, the condensed included
        f.n_zero += sum(len(cols) for cols, _ in groups)
    f.perm = [keep[v] for v in f.perm]
    f.position = {(keep[i], keep[j]): p for (i, j), p in f.position.items()}
    grp, rows_all, s_all, cols_all = [], [], [], []
    base = len(f.col)
    for cols, rows in groups:
        c, r = len(cols), len(rows)
        r4, r8 = -(-r // 4) * 4, -(-r // 8) * 8        # rows padded to multiples of 4, 8
        e, b, gt = base, base + c, base + c + r4 * c
        base = gt + c * r8
        grp += [c, r, e, b, gt, len(s_all), cols[0], len(rows_all)]
        rows_all += rows
        cols_all += cols
        s_all += [f.position[(a, d)] for a in rows for d in rows]
        for k, j in enumerate(cols):
            f.position[(j, j)] = e + k
            for i, a in enumerate(rows):
                f.position[(a, j)] = b + i * c + k
                f.position[(j, a)] = gt + k * r8 + i
    if groups:
        f.cond = Condensed(grp, rows_all, s_all, cols_all, base - len(f.col))
    return f


@dataclass
class Rows:
    """A CSC kernel output by rows: row i holds the nonzeros pos[ptr[i]:ptr[i+1]] (in the
    kernel's storage order) in the columns col[ptr[i]:ptr[i+1]]."""

    ptr: list[int]
    pos: list[int]
    col: list[int]

    @classmethod
    def of(cls, pattern: Pattern) -> Rows:
        by_row = sorted((i, j, k) for k, (i, j) in enumerate(pattern.entries()))
        ptr = [0] * (pattern.nrow + 1)
        for i, _, _ in by_row:
            ptr[i + 1] += 1
        for i in range(pattern.nrow):
            ptr[i + 1] += ptr[i]
        return cls(ptr, [k for _, _, k in by_row], [j for _, j, _ in by_row])


@dataclass
class Products:
    """Sums of products a[i] b[j] into storage entries, one group per destination:
    group g adds to entry dest[g] the pairs (a index, b index) pairs[ptr[g]:ptr[g+1]]."""

    dest: list[int]
    ptr: list[int]
    pairs: list[tuple[int, int]]

    @classmethod
    def of(cls, triples: list[tuple[int, int, int]]) -> Products:
        """From (destination, a index, b index) triples (grouped by sorting)."""
        dest, ptr, pairs = [], [], []
        for d, a, b in sorted(triples):
            if not dest or dest[-1] != d:
                dest.append(d)
                ptr.append(len(pairs))
            pairs.append((a, b))
        return cls(dest, ptr + [len(pairs)], pairs)


@dataclass
class Plan:
    """All index arrays the C runtime needs for one model (see module docstring)."""

    n_x: int
    n_z: int
    n_g: int
    # S Z: dense blocks per component of A
    blk_ptr: list[int]          # rows of block b: blk_rows[blk_ptr[b]:blk_ptr[b+1]]
    blk_rows: list[int]
    blk_cols_ptr: list[int]     # columns of Z touching block b
    blk_cols: list[int]
    blk_sz: list[int]           # first S Z entry of block b (column-major r x c block)
    blk_a: list[int]            # first entry of block b in the dense (I - hA) storage
    a_dest: list[int]           # A nonzero -> position in the dense block storage
    z_dest: list[int]           # Z nonzero -> S Z entry
    sz_row: list[int]
    sz_col: list[int]
    step: Factor
    proj: Factor
    # step matrix assembly: positions in step-factor storage
    m_step: list[int]
    d_step: list[int]
    g_step_b: list[int]         # G (i, j) -> B entry (n_z + i, j)
    g_step_t: list[int]         # G (i, j) -> G^T entry (j, n_z + i)
    ksz: Products               # (K nonzero, S Z entry) per step entry: T -= h^2 K SZ
    csz: Products               # (C nonzero, S Z entry) per step entry: B += h C SZ
    # projection matrix assembly
    m_proj: list[int]
    eye_proj: list[int]         # diagonal (i, i), i < n_z
    g_proj_b: list[int]
    g_proj_t: list[int]
    # G, K, C and the constraints kernel's Z by rows (products with vectors)
    g_rows: Rows
    k_rows: Rows
    c_rows: Rows
    z_rows: Rows

    @property
    def n_sz(self) -> int:
        return len(self.sz_row)

    @property
    def n_ablk(self) -> int:
        return self.blk_a[-1]


def _components(n: int, pattern: Pattern) -> list[list[int]]:
    """Connected components of the symmetrised pattern of an n x n matrix, sorted."""
    parent = list(range(n))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for i, j in pattern.entries():
        ri, rj = find(i), find(j)
        if ri != rj:
            parent[max(ri, rj)] = min(ri, rj)
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(find(i), []).append(i)
    return sorted(groups.values())


#: cost model of one factorisation in the C runtime (measured on the chain and the Camry):
#: about 2.2 ns per update target (one row and one run) plus 0.33 ns per multiply-add
COST_PER_TARGET_NS, COST_PER_FLOP_NS = 2.2, 0.33


def factor_cost_ns(f: Factor) -> float:
    """Estimated time of one factorisation with ``f`` (cost model above)."""
    targets = len(f.sym) // 4 if f.symmetric else len(f.target)
    return COST_PER_TARGET_NS * targets + COST_PER_FLOP_NS * f.update_flops


def order_and_fill(n: int, n_z: int, entries: set[tuple[int, int]],
                   zero_top: bool = False, symmetric: bool = False,
                   leaves: list[tuple[list[int], list[int]]] | tuple = ()) -> Factor:
    """The elimination order and fill pattern of an n x n saddle matrix.

    Unknowns < n_z are velocity coordinates, the rest constraint rows. Two candidate orders:
    constrained minimum degree (a constraint row becomes eligible once every velocity
    coordinate adjacent to it in the original matrix has been eliminated; ties go to the
    lowest index), and the same order with every velocity coordinate moved before the
    constraint rows (the Schur complement order; the same fill when the velocity block is
    block diagonal, as in a projection of rigid bodies, but runs of consecutive columns are
    longer). The cheaper by :func:`factor_cost_ns` is kept (the first on a tie), so the
    result is deterministic. zero_top: the right-hand sides solved with it vanish in the
    velocity rows (Factor's live rows are then those of [0; c]); symmetric: the matrix is
    (its values, not only its pattern), factor it as L D L^T. Condensable velocity
    coordinates (:class:`Condensed`) are taken out first; the orders are those of the rest,
    whose constraint rows of a group then form a dense block.

    ``leaves`` (rows, coordinates): constraint rows that may also become eligible once the
    given velocity coordinates are all eliminated — those of a body that no other
    constraint touches (a wheel on its hub). Then the rows' pivot block is
    -G_b S_b^-1 G_b^T (plus the same kind of terms of bodies eliminated before), with G_b
    the rows' columns of that body alone: nonsingular when S_b is (as the strict rule
    needs too) and G_b has full row rank, which a joint's equations have on either body
    when they have it at all (they depend on the relative pose of the joint's two markers,
    which one body moving alone spans), and no other row is pivoted on that body's
    account. Eliminating the rows adds
    G_c^T (G_b S_b^-1 G_b^T)^-1 G_c to the other body's block (the leaf's inertia carried
    by the joint), so that body's later pivots keep their sign. With leaves, the
    constrained minimum-degree order with them is a third candidate.
    """
    groups = _condensable(n_z, entries)
    condensed = {j for cols, _ in groups for j in cols}
    keep = [v for v in range(n) if v not in condensed]
    index = {v: k for k, v in enumerate(keep)}
    reduced = {(index[i], index[j]) for i, j in entries if i in index and j in index}
    for _, rows in groups:
        reduced |= {(index[a], index[b]) for a in rows for b in rows}
    n, n_z = len(keep), n_z - len(condensed)
    order = _min_degree(n, n_z, reduced)
    candidates = [order, [v for v in order if v < n_z] + [v for v in order if v >= n_z]]
    leaves_reduced = [([index[r] for r in rows], [index[c] for c in coords if c in index])
                      for rows, coords in leaves]
    if leaves_reduced:
        candidates.append(_min_degree(n, n_z, reduced, leaves_reduced))
    factors = [_fill(n, reduced, o, n_z if zero_top else 0, symmetric) for o in candidates]
    return _with_condensed(min(factors, key=factor_cost_ns), keep, groups)


def _min_degree(n: int, n_z: int, entries: set[tuple[int, int]],
                leaves: list[tuple[list[int], list[int]]] | tuple = ()) -> list[int]:
    """Constrained minimum-degree order (see :func:`order_and_fill`; ``leaves`` in the
    reduced indices)."""
    adj: list[set[int]] = [set() for _ in range(n)]
    for i, j in entries:
        if i != j:
            adj[i].add(j)
            adj[j].add(i)
    # a row is eligible once no velocity coordinate it touches is left (waiting = 0), or,
    # for a leaf's rows, once none of the leaf's own coordinates is left
    waiting = [sum(1 for j in adj[i] if j < n_z) if i >= n_z else 0 for i in range(n)]
    touches = [[c for c in adj[i] if c >= n_z] for i in range(n_z)]
    leaf_waiting = [len(coords) for _, coords in leaves]
    leaf_of_coord: dict[int, list[int]] = {}
    for k, (_, coords) in enumerate(leaves):
        for c in coords:
            leaf_of_coord.setdefault(c, []).append(k)
    freed = [False] * n
    for k, (rows, _) in enumerate(leaves):
        if leaf_waiting[k] == 0:
            for r in rows:
                freed[r] = True
    alive = [True] * n
    order: list[int] = []
    for _ in range(n):
        best = min((len(adj[i]), i) for i in range(n)
                   if alive[i] and (waiting[i] == 0 or freed[i]))[1]
        nbrs = sorted(adj[best])
        order.append(best)
        alive[best] = False
        for a in nbrs:
            adj[a].discard(best)
            adj[a].update(b for b in nbrs if b != a)
        if best < n_z:
            for c in touches[best]:
                waiting[c] -= 1
            for k in leaf_of_coord.get(best, ()):
                leaf_waiting[k] -= 1
                if leaf_waiting[k] == 0:
                    for r in leaves[k][0]:
                        freed[r] = True
    return order


def _fill(n: int, entries: set[tuple[int, int]], order: list[int], n_zero: int,
          symmetric: bool = False) -> Factor:
    """The Factor of the symbolic elimination of the pattern in the given pivot order."""
    adj: list[set[int]] = [set() for _ in range(n)]
    for i, j in entries:
        if i != j:
            adj[i].add(j)
            adj[j].add(i)
    later: list[list[int]] = []
    for best in order:
        nbrs = sorted(adj[best])
        later.append(nbrs)
        for a in nbrs:
            adj[a].discard(best)
            adj[a].update(b for b in nbrs if b != a)
    rank = {v: k for k, v in enumerate(order)}
    rows: list[set[int]] = [{k} for k in range(n)]
    for k, nbrs in enumerate(later):
        for v in nbrs:
            rows[k].add(rank[v])      # U part of row k
            rows[rank[v]].add(k)      # L part of row rank[v]
    rowptr, col, diag = [0], [], []
    for k in range(n):
        cols = sorted(rows[k])
        diag.append(len(col) + cols.index(k))
        col += cols
        rowptr.append(len(col))
    n_upper = [rowptr[k + 1] - diag[k] - 1 for k in range(n)]
    flops = sum(n_upper[j] for k in range(n) for j in col[rowptr[k]:diag[k]])
    position = {}
    for k in range(n):
        for p in range(rowptr[k], rowptr[k + 1]):
            position[(order[k], order[col[p]])] = p
    return Factor(n, order, rowptr, col, diag, flops, position, n_zero=n_zero,
                  symmetric=symmetric)


def leaf_constraints(meta: KernelMeta) -> list[tuple[list[int], list[int]]]:
    """(rows, coordinates) for :func:`order_and_fill`'s leaves: each body that exactly one
    constraint element touches, with that element's rows (unknown indices n_z + row) and
    the body's velocity coordinates, where the rows are no more than the coordinates."""
    n_z = meta.n_z
    bodies = {b.name: b for b in meta.bodies}
    touching: dict[str, list[ConstraintMeta]] = {}
    for c in meta.constraints:
        for name in dict.fromkeys(c.bodies):
            if name in bodies:
                touching.setdefault(name, []).append(c)
    leaves = []
    for name, (c,) in ((n, cs) for n, cs in touching.items() if len(cs) == 1):
        z0, z1 = bodies[name].z
        r0, r1 = c.rows
        if 0 < r1 - r0 <= z1 - z0:
            leaves.append(([n_z + r for r in range(r0, r1)], list(range(z0, z1))))
    return leaves


def make_plan(meta: KernelMeta, sparsity: dict[str, dict[str, Pattern]]) -> Plan:
    """The plan of a model from its size description and kernel output patterns."""
    n_x, n_z, n_g = meta.n_x, meta.n_z, meta.n_g
    dyn, con = sparsity["dynamics"], sparsity["constraints"]
    A, Z, M, D, K = dyn["A"], dyn["Z"], dyn["M"], dyn["D"], dyn["K"]
    G, C = con["G"], sparsity["constraints_jac_x"]["C"]

    # S Z blocks
    blocks = _components(n_x, A)
    block_of = {r: b for b, rows in enumerate(blocks) for r in rows}
    z_by_block: dict[int, set[int]] = {}
    for i, j in Z.entries():
        z_by_block.setdefault(block_of[i], set()).add(j)
    blk_ptr, blk_rows, blk_cols_ptr, blk_cols, blk_sz, blk_a = [0], [], [0], [], [0], [0]
    sz_index: dict[tuple[int, int], int] = {}
    sz_row, sz_col = [], []
    for b, rows in enumerate(blocks):
        cols = sorted(z_by_block.get(b, ()))
        blk_rows += rows
        blk_ptr.append(len(blk_rows))
        blk_cols += cols
        blk_cols_ptr.append(len(blk_cols))
        for j in cols:
            for i in rows:
                sz_index[(i, j)] = len(sz_row)
                sz_row.append(i)
                sz_col.append(j)
        blk_sz.append(len(sz_row))
        blk_a.append(blk_a[-1] + len(rows) ** 2)
    a_dest = []
    for i, j in A.entries():
        b = block_of[i]
        rows = blocks[b]
        a_dest.append(blk_a[b] + rows.index(j) * len(rows) + rows.index(i))  # column-major
    z_dest = [sz_index[e] for e in Z.entries()]
    sz_by_row: dict[int, list[int]] = {}
    for s, (i, j) in enumerate(zip(sz_row, sz_col)):
        sz_by_row.setdefault(i, []).append(s)

    def product(P: Pattern, row_offset: int) -> list[tuple[int, int, int]]:
        return [(row_offset + i, k, s) for k, (i, m) in enumerate(P.entries())
                for s in sz_by_row.get(m, ())]

    ksz, csz = product(K, 0), product(C, n_z)
    g_entries = G.entries()

    # step matrix pattern and factor
    step_entries = {(i, i) for i in range(n_z)}
    step_entries |= set(M.entries()) | set(D.entries())
    step_entries |= {(i, sz_col[s]) for i, _, s in ksz} | {(i, sz_col[s]) for i, _, s in csz}
    step_entries |= {(n_z + i, j) for i, j in g_entries} | {(j, n_z + i) for i, j in g_entries}
    leaves = leaf_constraints(meta)
    step = order_and_fill(n_z + n_g, n_z, step_entries, leaves=leaves)

    proj_entries = {(i, i) for i in range(n_z)} | set(M.entries())
    proj_entries |= {(n_z + i, j) for i, j in g_entries} | {(j, n_z + i) for i, j in g_entries}
    proj = order_and_fill(n_z + n_g, n_z, proj_entries, zero_top=True, symmetric=True,
                          leaves=leaves)

    def products(prod: list[tuple[int, int, int]], f: Factor) -> Products:
        return Products.of([(f.pos(i, sz_col[s]), k, s) for i, k, s in prod])

    return Plan(
        n_x=n_x, n_z=n_z, n_g=n_g,
        blk_ptr=blk_ptr, blk_rows=blk_rows, blk_cols_ptr=blk_cols_ptr, blk_cols=blk_cols,
        blk_sz=blk_sz, blk_a=blk_a, a_dest=a_dest, z_dest=z_dest, sz_row=sz_row,
        sz_col=sz_col, step=step, proj=proj,
        m_step=[step.pos(i, j) for i, j in M.entries()],
        d_step=[step.pos(i, j) for i, j in D.entries()],
        g_step_b=[step.pos(n_z + i, j) for i, j in g_entries],
        g_step_t=[step.pos(j, n_z + i) for i, j in g_entries],
        ksz=products(ksz, step), csz=products(csz, step),
        m_proj=[proj.pos(i, j) for i, j in M.entries()],
        eye_proj=[proj.pos(i, i) for i in range(n_z)],
        g_proj_b=[proj.pos(n_z + i, j) for i, j in g_entries],
        g_proj_t=[proj.pos(j, n_z + i) for i, j in g_entries],
        g_rows=Rows.of(G), k_rows=Rows.of(K), c_rows=Rows.of(C), z_rows=Rows.of(con["Z"]),
    )
