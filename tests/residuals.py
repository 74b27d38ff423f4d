"""Constraint residuals recomputed by CasADi from logged states (shared by tests)."""
from __future__ import annotations

import casadi as ca
import numpy as np

from modeler.runtime import CasadiKernels


def worst_residuals(built, params, res, every: int = 1) -> tuple[float, float]:
    """max |g| and max |G z + g_t| along a result (every ``every``-th logged state),
    recomputed by CasADi's plain kernels from the logged t, x, z (independent of the
    runtime's own log). Controller outputs are not logged: constraint rows whose g or g_t
    depend on u or du are left out when the model has controllers (the Camry's two driven
    tie rods); the signal inputs come from the inputs kernel."""
    d, meta = built.derivation, built.meta
    ref = CasadiKernels(d.kernel_set)
    n_g, n_u = meta.n_g, meta.n_u
    n_signals = meta.n_signals
    rows = np.arange(n_g)
    if n_signals < n_u:
        eq, sym = d.equations, d.symbols
        driven = set(ca.jacobian(eq.g, sym.u).sparsity().row())
        driven |= set(ca.jacobian(eq.gt, ca.vertcat(sym.u, sym.du)).sparsity().row())
        rows = np.array([r for r in range(n_g) if r not in driven], dtype=int)
    zeros = np.zeros(n_u)
    worst_g = worst_v = 0.0
    for t, x, z in list(zip(res.t, res.x, res.z))[::every]:
        u, du = zeros.copy(), zeros.copy()
        if n_signals:
            signals = ref("inputs", t, x, z, zeros, zeros, params)
            u[:n_signals], du[:n_signals] = np.atleast_1d(signals[0]), np.atleast_1d(signals[1])
        g, G, gt, _ = ref("constraints", t, x, z, u, du, params)
        worst_g = max(worst_g, np.max(np.abs(np.atleast_1d(g)[rows]), initial=0.0))
        v = G.reshape(n_g, -1) @ z + gt
        worst_v = max(worst_v, np.max(np.abs(np.atleast_1d(v)[rows]), initial=0.0))
    return worst_g, worst_v
