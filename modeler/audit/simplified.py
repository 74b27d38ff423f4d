"""What an approximate Jacobian costs: the simplified one, or the modal one
(``AuditOptions.variant``); "simplified" below stands for either.

1. Per element and block: the norm of what the simplified variant drops, relative to the
   full block (‖J_full − J_simplified‖_F / ‖J_full‖_F, max over the sampled states).
2. One step: the linearly implicit Euler step (one Newton iteration, the runtime's step) with
   the full and the simplified Jacobian against the fully converged implicit Euler step,
   each followed by the same projection (positions, quaternion renormalisation, velocities).
   The converged step solves, with inputs frozen at t_n as the runtime's step uses them,

       x1 = x_n + h Z(x1) z1
       M(x1) (z1 - z_n) = h f(t_n, x1, z1) - G(x1)^T mu
       G(x1) z1 + g_t(t_n, x1) = 0

   by Newton iterations (matrix: the step's block matrix at the iterate) to round-off. Its
   first iterate from (x_n, z_n) with the full Jacobian is exactly the runtime's step.
3. The trajectory deviation of a run with the simplified Jacobian from the full-Jacobian run
   over the model's manoeuvre [0, t_end].
"""
from __future__ import annotations

import logging

import casadi as ca
import numpy as np

from ..runtime import RuntimeOptions, SimulationError, simulate_reference
from ..runtime.reference import ReferenceRuntime
from ..runtime.state import normalize_quaternions
from .instrument import instrument
from .states import reference_kernels

log = logging.getLogger(__name__)


def _fro(a) -> float:
    return float(np.linalg.norm(np.asarray(a, float)))


def dropped_blocks(inst_full, inst_simpl, states, p) -> list[dict]:
    """Per element and contribution block: what the simplified variant drops."""
    simpl = {(r.category, r.name): r for r in inst_simpl.records}
    rows = []
    for rec in inst_full.records:
        other = simpl.get((rec.category, rec.name))
        if other is None:
            continue
        keys = [k for k in rec.contribution if k in other.contribution and k not in ("f", "g")]
        if not keys:
            continue
        fn = ca.Function("drop", inst_full.symbols.args(),
                         [ca.densify(rec.contribution[k]) for k in keys])
        fs = ca.Function("drop_s", inst_simpl.symbols.args(),
                         [ca.densify(other.contribution[k]) for k in keys])
        worst = {k: (0.0, 0.0, 0.0) for k in keys}
        for st in states:
            a, b = fn(*st.args(p)), fs(*st.args(p))
            a = a if isinstance(a, (list, tuple)) else [a]
            b = b if isinstance(b, (list, tuple)) else [b]
            for k, va, vb in zip(keys, a, b):
                full = np.array(va.full())
                diff = _fro(full - np.array(vb.full()))
                norm = _fro(full)
                ratio = diff / norm if norm > 0 else (0.0 if diff == 0 else np.inf)
                if ratio >= worst[k][0]:
                    worst[k] = (ratio, diff, norm)
        for k in keys:
            ratio, diff, norm = worst[k]
            rows.append({"element": rec.name, "kind": rec.kind, "category": rec.category,
                         "block": k, "dropped_relative": float(ratio),
                         "dropped_norm": float(diff), "full_norm": float(norm)})
    return rows


def _block_matrix(rt, t, x, z, u, du):
    """The step matrix of the runtime at (x, z) and the pieces of the residual."""
    h = rt.opt.h
    M, f, Z, A, K, D = rt.k("dynamics", t, x, z, u, du, rt.p)
    _, G, gt, _ = rt.constraints(t, x, z, u, du)
    G = np.asarray(G, float).reshape(rt.n_g, z.size)
    (C,) = rt.k("constraints_jac_x", t, x, z, u, du, rt.p)
    C = np.asarray(C, float).reshape(rt.n_g, x.size)
    n_x, n_z, n_g = x.size, z.size, rt.n_g
    J = np.zeros((n_x + n_z + n_g,) * 2)
    J[:n_x, :n_x] = np.eye(n_x) - h * A
    J[:n_x, n_x:n_x + n_z] = -h * Z
    J[n_x:n_x + n_z, :n_x] = -h * K
    J[n_x:n_x + n_z, n_x:n_x + n_z] = M - h * D
    J[n_x:n_x + n_z, n_x + n_z:] = G.T
    J[n_x + n_z:, :n_x] = C
    J[n_x + n_z:, n_x:n_x + n_z] = G
    return J, (M, f, Z, G, gt)


def converged_implicit_euler(rt, t, x, z, u, du, max_iter: int = 60):
    """The implicit Euler step solved to round-off (see the module docstring).

    Returns (x1, z1, iterations, last update size); x1 before renormalisation."""
    h = rt.opt.h
    n_x, n_z = x.size, z.size
    x1, z1, mu = x.copy(), z.copy(), np.zeros(rt.n_g)
    last, it = np.inf, 0
    for it in range(1, max_iter + 1):
        J, (M, f, Z, G, gt) = _block_matrix(rt, t, x1, z1, u, du)
        r = np.concatenate([x1 - x - h * Z @ z1, M @ (z1 - z) - h * f + G.T @ mu, G @ z1 + gt])
        delta = np.linalg.solve(J, -r)
        x1 = x1 + delta[:n_x]
        z1 = z1 + delta[n_x:n_x + n_z]
        mu = mu + delta[n_x + n_z:]
        size = max(np.max(np.abs(delta[:n_x])) / max(1.0, np.max(np.abs(x1))),
                   np.max(np.abs(delta[n_x:n_x + n_z]), initial=0.0)
                   / max(1.0, np.max(np.abs(z1), initial=0.0)))
        if size < 1e-15 or (it > 3 and size >= last):
            last = min(size, last)
            break
        last = size
    return x1, z1, it, last


def project(rt, t_new, x, z, M):
    """The runtime's projection after a step (as in simulate_reference)."""
    x = x.copy()
    normalize_quaternions(x, rt.quats)
    u, du = rt.inputs(t_new)
    x, z, _, _ = rt.project(t_new, x, z, u, du, M)
    return x, z


def one_step_errors(kernels_full, kernels_simpl, p, states, h_values) -> list[dict]:
    rows = []
    for st in states:
        if not st.consistent:
            continue
        for h in h_values:
            ropt = RuntimeOptions(h=h, t_end=max(h, 1.0))
            rt_f = ReferenceRuntime(kernels_full, p, ropt)
            rt_s = ReferenceRuntime(kernels_simpl, p, ropt)
            try:
                M = rt_f.mass_matrix(st.t, st.x, st.z, st.u, st.du)
                xc, zc, iters, last = converged_implicit_euler(rt_f, st.t, st.x, st.z, st.u,
                                                               st.du)
                xc, zc = project(rt_f, st.t + h, xc, zc, M)
                row = {"state": st.label, "h": h, "newton_iterations": iters,
                       "newton_last_update": float(last)}
                for name, rt in (("full", rt_f), ("simplified", rt_s)):
                    x1, z1, _, _ = rt.step(st.t, st.x, st.z, st.u, st.du)
                    x1, z1 = project(rt, st.t + h, x1, z1, M)
                    row[f"{name}_dx"] = float(np.max(np.abs(x1 - xc)))
                    row[f"{name}_dz"] = float(np.max(np.abs(z1 - zc)))
                row["step_dx"] = float(np.max(np.abs(xc - st.x)))
                row["step_dz"] = float(np.max(np.abs(zc - st.z)))
            except (np.linalg.LinAlgError, SimulationError) as exc:
                row = {"state": st.label, "h": h, "error": str(exc)}
            rows.append(row)
    return rows


def trajectory_deviation(kernels_simpl, p, options, run_full) -> dict:
    ropt = RuntimeOptions(h=options.h, t_end=options.t_end)
    out = {"t_end": options.t_end, "h": options.h}
    try:
        run_s = simulate_reference(kernels_simpl, p, ropt)
        out["status"] = "ok"
    except SimulationError as exc:
        run_s = exc.result
        out["status"] = f"simplified run stopped: {exc}"
    if run_full is None:
        out["status"] = "no full-Jacobian run"
        return out
    n = min(len(run_s.t), len(run_full.t))
    dx = np.max(np.abs(run_s.x[:n] - run_full.x[:n]), axis=1)
    dz = np.max(np.abs(run_s.z[:n] - run_full.z[:n]), axis=1)
    motion_x = float(np.max(np.abs(run_full.x[:n] - run_full.x[0]), initial=0.0))
    motion_z = float(np.max(np.abs(run_full.z[:n]), initial=0.0))
    out.update({
        "max_dx": float(np.max(dx, initial=0.0)), "max_dz": float(np.max(dz, initial=0.0)),
        "motion_x": motion_x, "motion_z": motion_z,
        "relative_dx": float(np.max(dx, initial=0.0) / motion_x) if motion_x > 0 else 0.0,
        "relative_dz": float(np.max(dz, initial=0.0) / motion_z) if motion_z > 0 else 0.0,
        "t": run_full.t[:n].tolist(), "dx": dx.tolist(), "dz": dz.tolist(),
    })
    return out


def audit_simplified(model, inst_full, states, p, options, assembler, run_full) -> dict:
    variant = options.variant
    if variant not in ("simplified", "modal"):
        raise ValueError(f"variant: expected 'simplified' or 'modal', got {variant!r}")
    inst_s = instrument(model, variant, assembler)
    kernels_f = reference_kernels(model, "full")
    kernels_s = reference_kernels(model, variant)
    h_values = (options.h, 10 * options.h)
    return {
        "variant": variant,
        "dropped": dropped_blocks(inst_full, inst_s, states, p),
        "one_step": one_step_errors(kernels_f, kernels_s, p, states, h_values),
        "trajectory": trajectory_deviation(kernels_s, p, options, run_full),
    }
