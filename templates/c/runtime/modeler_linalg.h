/* Linear algebra of the modeler C runtime (internal header).
 *
 * Sparse LU on a fill pattern fixed at generation time (no pivoting: the order makes the
 * pivots nonzero, each is still checked), tiny dense solves with partial pivoting, and the
 * rank check of the constraint Jacobian (Householder QR with column pivoting, initial
 * conditions only). No function allocates.
 */
#ifndef MODELER_LINALG_H
#define MODELER_LINALG_H

#include "modeler_runtime.h"

/* Factor the matrix whose entries sit in val (the plan's storage order) in place, the
 * condensed coordinates first (modeler_runtime.h), then the sparse pivots: L's
 * multipliers below the diagonal, U above it, and on the diagonal the reciprocal pivots
 * 1 / u_kk (so neither the elimination nor the solve divides more than once per pivot).
 * w: n zeroed doubles, returned zeroed. Returns -1, or the original index of the first
 * pivot that is zero relative to its row (|pivot| <= 1e-14 max |entry of that row|: a
 * condensed coordinate's row as given, a sparse pivot's row after the condensation, before
 * the sparse elimination). A NaN pivot is not reported here; it shows up as a non-finite
 * solution. b_is_g: the constraint rows below the velocity block equal the constraint
 * columns' transpose in the condensed coordinates (the condensation's product is then
 * symmetric and half of it is computed). */
int modeler_lu_factor(const modeler_factor_plan* f, double* val, double* w, int b_is_g);

/* The same for a symmetric matrix (the projection's; its plan has the sym updates):
 * L D L^T, L taken from the U rows and only the upper parts updated; the factors sit where
 * modeler_lu_factor puts them, so the solves are shared. The lower triangle of val is read
 * only for the pivots' row scales (so the condensation keeps both triangles) and then
 * overwritten by L. */
int modeler_ldl_factor(const modeler_factor_plan* f, double* val, double* w);

/* Solve with the factors: x = A^-1 b (original order, all unknowns); y: 2 (n +
 * n_cond_cols) doubles of work. The sweeps are f->sweeps where the model has them written
 * out, else loops over the pattern (the same operations in the same order). */
void modeler_lu_solve(const modeler_factor_plan* f, const double* val, const double* b,
                      double* x, double* y);

/* The same for a b that is zero in the velocity rows (the plan's live rows): the forward
 * sweep skips the unknowns that stay zero, the condensed coordinates need no elimination
 * from the right-hand side. */
void modeler_lu_solve_zero_top(const modeler_factor_plan* f, const double* val,
                               const double* b, double* x, double* y);

/* Solve the r x r system a X = b for c right-hand sides in place (both column-major),
 * partial pivoting (a is overwritten by its factors, 1 / pivot on the diagonal); returns
 * 0, or 1 for an exactly singular a. */
int modeler_dense_solve(int r, int c, double* a, double* b);

/* Numerical rank of the nr x nc column-major matrix a (overwritten), with the tolerance
 * of numpy.linalg.matrix_rank scaled by 1e3: max(nr, nc) eps |r_00| 1e3. When the rank is
 * below nc, flags[j] = 1 for every column j in the support of the null space (entries of
 * the normalised null vectors above 1e-8), else 0. perm: nc ints of work. */
int modeler_rank(int nr, int nc, double* a, int* perm, double* flags);

#endif /* MODELER_LINALG_H */
