"""Sample states for the audit: the consistent initial state, states along a reference run
(the model's own manoeuvre: its input signals over [0, t_end]) and seeded random
perturbations of those (quaternions renormalised; constraints then no longer hold, which
the Jacobian checks do not need)."""
from __future__ import annotations

import logging

import numpy as np

from ..runtime import CasadiKernels, RuntimeOptions, SimulationError, simulate_reference
from ..runtime.reference import ReferenceRuntime
from ..runtime.state import normalize_quaternions
from ..symbolic import derive
from .instrument import X_UNITS, Z_UNITS

log = logging.getLogger(__name__)


def reference_kernels(model, jacobian: str = "full") -> CasadiKernels:
    """Kernels of ``model`` evaluated by CasADi (no code generation needed)."""
    return CasadiKernels(derive(model, jacobian).kernel_set)


def sample_states(model, p: np.ndarray, options, kernels=None):
    """Returns (states, run, note): the sampled :class:`State` list, the full-Jacobian
    reference :class:`~modeler.runtime.Result` (or None) and a note on how it went."""
    from .checker import State

    kernels = kernels or reference_kernels(model, "full")
    meta = kernels.meta
    ropt = RuntimeOptions(h=options.h, t_end=options.t_end)
    rt = ReferenceRuntime(kernels, p, ropt)
    x0, z0 = rt.initial_state()
    u0, du0 = rt.inputs(0.0)
    states = [State("initial", 0.0, x0, z0, u0, du0)]
    note = f"reference run: t_end = {options.t_end:g} s, h = {options.h:g} s"
    run = None
    if options.n_trajectory > 0:
        try:
            run = simulate_reference(kernels, p, ropt)
        except SimulationError as exc:
            run = exc.result
            note += f"; the run stopped early ({exc}), states taken from what it computed"
            log.warning("audit reference run of %s: %s", model.name, exc)
        n = len(run.t)
        if n > 1:
            picks = np.unique(np.linspace(0, n - 1, options.n_trajectory + 1)[1:].round()
                              .astype(int))
            for i in picks:
                t = float(run.t[i])
                u, du = rt.inputs(t)
                states.append(State(f"t={t:.3g}s", t, run.x[i].copy(), run.z[i].copy(), u, du))
    rng = np.random.default_rng(options.seed)
    base = list(states)
    quats = meta.quaternions
    n_x = meta.n_x
    is_q = np.zeros(n_x, bool)
    for k in quats:
        is_q[k:k + 4] = True
    n_z = meta.n_z
    is_w = np.zeros(n_z, bool)
    for b in meta.bodies:
        is_w[b.z[0] + 3:b.z[0] + 6] = True
    sig_x = np.where(is_q, options.sigma_p, options.sigma_r)
    sig_z = np.where(is_w, options.sigma_w, options.sigma_v)
    # other coordinates (elastic q, q' of flexible bodies, ...) have no common scale: a
    # uniform σ would excite stiff modes to unphysical forces (and FD round-off with
    # them); perturb them by half their largest magnitude over the sampled states instead
    other_x = ~np.isin([n.rsplit(".", 1)[-1] for n in meta.x_names], list(X_UNITS))
    other_z = ~np.isin([n.rsplit(".", 1)[-1] for n in meta.z_names], list(Z_UNITS))
    sig_x[other_x] = 0.5 * np.max(np.abs([s.x[other_x] for s in base]), axis=0)
    sig_z[other_z] = 0.5 * np.max(np.abs([s.z[other_z] for s in base]), axis=0)
    for k in range(options.n_random):
        src = base[k % len(base)]
        x = src.x + sig_x * rng.standard_normal(n_x)
        normalize_quaternions(x, quats)
        z = src.z + sig_z * rng.standard_normal(n_z)
        states.append(State(f"random{k}({src.label})", src.t, x, z, src.u.copy(),
                            src.du.copy(), consistent=False))
    return states, run, note
