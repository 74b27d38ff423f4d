"""The Jacobian checker: every element's structured blocks against full AD, central finite
differences and (for elementary elements) an independent SymPy derivation.

Error measure (one number per block, reference and state)::

    err(a, b) = max_ij |a_ij - b_ij| / max(1, max_ij |b_ij|)

with ``a`` the structured (analytic) block and ``b`` the reference. It is relative to the
largest entry of the reference block, and absolute for blocks whose entries are all below 1
(in the block's SI units), so exact zeros and tiny blocks do not divide by zero. The same
normalisation per entry gives the heatmaps (their maximum is the block error).

Central differences use the scaled step h_j = h · max(1, |v_j|) for coordinate v_j, with
h = √ε ≈ 1.5e-8 for the check; the step sweep repeats them for h = 1e-2 ... 1e-10 so the
truncation (∝ h²) and round-off (∝ ε/h) branches are visible.

Used by ``modeler audit`` and by the tests: :func:`audit` returns an :class:`AuditResult`.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..model.parameters import parameter_metas, parameter_values
from ..symbolic.assemble import Assembler
from .instrument import ElementRecord, Instrumentation, instrument
from .sympy_laws import reference_for

log = logging.getLogger(__name__)

EPS = float(np.finfo(float).eps)
SQRT_EPS = math.sqrt(EPS)
SWEEP_STEPS = tuple(10.0 ** -k for k in range(2, 11))


@dataclass(frozen=True)
class Tolerances:
    """Pass limits of the error measure (see the module docstring)."""

    ad: float = 1e-12      # structured vs full AD: round-off
    fd: float = 1e-6       # structured vs central differences at h = √ε
    sympy: float = 1e-12   # CasADi law derivative vs the SymPy derivation
    sum: float = 1e-12     # Σ element contributions vs the assembled equations

    def of(self, reference: str) -> float:
        return getattr(self, reference)


@dataclass(frozen=True)
class AuditOptions:
    """Which states to sample and how.

    t_end, h [s]: the reference run (full Jacobian) whose states are sampled, and the
    manoeuvre of the simplified-Jacobian comparison; n_trajectory states evenly spread over
    it (after t = 0); n_random seeded random perturbations of the sampled states
    (positions σ_r [m], quaternions σ_p (renormalised), velocities σ_v [m/s], σ_w [rad/s]).
    """

    t_end: float = 1.0
    h: float = 1e-3
    n_trajectory: int = 2
    n_random: int = 2
    seed: int = 0
    sigma_r: float = 0.02
    sigma_p: float = 0.05
    sigma_v: float = 0.5
    sigma_w: float = 2.0
    fd_step: float = SQRT_EPS
    #: fallback step where round-off dominates at fd_step (the optimal central step ε^(1/3))
    fd_fallback_step: float | None = EPS ** (1.0 / 3.0)
    sweep: tuple[float, ...] = SWEEP_STEPS
    simplified: bool = True
    #: the approximate Jacobian whose cost the simplified section measures against the full
    #: one: "simplified" or "modal" (modeler.symbolic.assemble.JACOBIANS)
    variant: str = "simplified"
    tolerances: Tolerances = field(default_factory=Tolerances)


@dataclass
class State:
    """A sample point of the kernel arguments."""

    label: str
    t: float
    x: np.ndarray
    z: np.ndarray
    u: np.ndarray
    du: np.ndarray
    consistent: bool = True

    def args(self, p: np.ndarray) -> list:
        return [self.t, self.x, self.z, self.u, self.du, p]


@dataclass
class Check:
    """One element, block and reference: the worst error over the sampled states."""

    element: str
    kind: str
    category: str
    block: str
    label: str
    reference: str           # "ad" | "fd" | "sympy" | "sum"
    tolerance: float
    error: float = 0.0
    state: str = ""
    entry: tuple[str, str] = ("", "")
    per_state: dict[str, float] = field(default_factory=dict)
    matrix: np.ndarray | None = None   # entrywise relative error, max over states
    support: np.ndarray | None = None  # max |a| + |b| over states (where the block lives)
    rows: list[str] = field(default_factory=list)
    cols: list[str] = field(default_factory=list)
    informational: bool = False
    note: str = ""
    kind_of_block: str = "jacobian"
    steps: dict[str, float] = field(default_factory=dict)  # FD step used per state

    @property
    def passed(self) -> bool:
        return self.informational or (math.isfinite(self.error) and self.error <= self.tolerance)

    def update(self, label: str, a: np.ndarray, b: np.ndarray) -> None:
        rel = relative_error_matrix(a, b)
        err = float(np.max(rel, initial=0.0))
        if not np.all(np.isfinite(a)) or not np.all(np.isfinite(b)):
            err = math.inf
        self.per_state[label] = err
        self.matrix = rel if self.matrix is None else np.maximum(self.matrix, rel)
        sup = np.abs(np.atleast_2d(a)) + np.abs(np.atleast_2d(b))
        self.support = sup if self.support is None else np.maximum(self.support, sup)
        if err > self.error or not self.state:
            self.error, self.state = err, label
            self.entry = ("", "")
            if rel.size and self.rows and err > 0:
                i, j = np.unravel_index(int(np.argmax(rel)), rel.shape)
                self.entry = (self.rows[i] if i < len(self.rows) else str(i),
                              self.cols[j] if j < len(self.cols) else str(j))

    def update_fd(self, label: str, a: np.ndarray, fd_at, options) -> None:
        """FD comparison at h = fd_step; if that misses the tolerance, also at the fallback
        step (round-off-dominated differences of badly scaled functions) and keep the better
        one. A wrong Jacobian is wrong at every step, so this only removes FD noise."""
        b = fd_at(options.fd_step)
        h = options.fd_step
        if options.fd_fallback_step and relative_error(a, b) > self.tolerance:
            b2 = fd_at(options.fd_fallback_step)
            if relative_error(a, b2) < relative_error(a, b):
                b, h = b2, options.fd_fallback_step
        self.steps[label] = h
        self.update(label, a, b)

    def describe(self) -> str:
        verdict = "ok" if self.passed else "FAILED"
        where = f" at state {self.state}, entry ({self.entry[0]}, {self.entry[1]})" \
            if self.entry != ("", "") else f" at state {self.state}"
        return (f"element {self.element!r} ({self.kind}), block {self.block} [{self.label}] "
                f"vs {REFERENCE_NAMES[self.reference]}: error {self.error:.3g} "
                f"(tolerance {self.tolerance:.0e}){where}: {verdict}")


REFERENCE_NAMES = {"ad": "full AD", "fd": "central FD", "sympy": "SymPy",
                   "sum": "assembled equations"}


@dataclass
class ElementResult:
    name: str
    kind: str
    category: str
    bodies: list[str]
    checks: list[Check] = field(default_factory=list)
    sympy: str = "n/a"  # "checked", "no SymPy reference" or "n/a"

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)

    def worst(self, reference: str) -> Check | None:
        cands = [c for c in self.checks if c.reference == reference and not c.informational]
        return max(cands, key=lambda c: c.error / c.tolerance) if cands else None


@dataclass
class AuditResult:
    """Everything the audit found; ``passed`` is False if any check exceeds its tolerance."""

    model: str
    model_args: dict
    options: AuditOptions
    states: list[State]
    elements: list[ElementResult]
    sweep: dict[str, dict[str, list[float]]]
    sweep_state: str
    simplified: dict | None = None
    trajectory_note: str = ""

    @property
    def checks(self) -> list[Check]:
        return [c for e in self.elements for c in e.checks]

    @property
    def failures(self) -> list[Check]:
        return [c for c in self.checks if not c.passed]

    @property
    def passed(self) -> bool:
        return not self.failures

    def summary(self) -> str:
        lines = [f"audit of {self.model}: {'PASSED' if self.passed else 'FAILED'} "
                 f"({len(self.checks)} checks, {len(self.elements)} elements, "
                 f"{len(self.states)} states)"]
        lines += ["  " + c.describe() for c in self.failures]
        return "\n".join(lines)


# ---------------------------------------------------------------------- measures
def relative_error_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a, b = np.atleast_2d(np.asarray(a, float)), np.atleast_2d(np.asarray(b, float))
    scale = max(1.0, float(np.max(np.abs(b), initial=0.0)))
    return np.abs(a - b) / scale


def relative_error(a, b) -> float:
    """max|a - b| / max(1, max|b|)."""
    return float(np.max(relative_error_matrix(a, b), initial=0.0))


def _dense(v) -> np.ndarray:
    return np.array(ca.DM(v).full(), dtype=float)


# ---------------------------------------------------------------------- finite differences
class _Evaluator:
    """Numeric evaluation of a record's blocks and of the functions for differences."""

    def __init__(self, inst: Instrumentation, rec: ElementRecord):
        sym = inst.symbols
        self.args = sym.args()
        self.rec = rec
        outs = []
        for b in rec.blocks:
            outs += [ca.densify(b.structured),
                     ca.densify(b.ad if b.ad is not None else ca.SX(0, 0))]
        self.blocks_fn = ca.Function("audit_blocks", self.args, outs)
        self.fd_fns = [ca.Function(f"fd_{k}", self.args, [ca.densify(b.fd_of)])
                       if b.fd_of is not None else None for k, b in enumerate(rec.blocks)]
        self.Z_fn = ca.Function("Z", self.args, [ca.densify(inst.equations.Z)])
        self.law_fns = []
        for lb in rec.law_blocks:
            extra = [sym.t, sym.u, sym.p]
            value_fn = ca.Function(f"law_{len(self.law_fns)}", lb.placeholders + extra,
                                   [ca.densify(lb.value), ca.densify(lb.structured)])
            actual_fn = ca.Function(f"act_{len(self.law_fns)}", self.args,
                                    [ca.densify(a) for a in lb.actual])
            self.law_fns.append((value_fn, actual_fn))
        self._maps: dict = {}

    def blocks(self, args) -> list[tuple[np.ndarray, np.ndarray | None]]:
        out = self.blocks_fn(*args)
        out = out if isinstance(out, (list, tuple)) else [out]
        res = []
        for k, b in enumerate(self.rec.blocks):
            s, a = _dense(out[2 * k]), _dense(out[2 * k + 1])
            res.append((s, a if b.ad is not None else None))
        return res

    def _mapped(self, key, fn, n):
        if (key, n) not in self._maps:
            self._maps[(key, n)] = fn.map(n)
        return self._maps[(key, n)]

    def fd(self, k: int, args, h: float) -> np.ndarray:
        """Central differences of block k's function in its direction, scaled step."""
        b = self.rec.blocks[k]
        fn = self.fd_fns[k]
        t, x, z, u, du, p = args
        x, z = np.asarray(x, float), np.asarray(z, float)
        u, du = np.atleast_1d(np.asarray(u, float)), np.atleast_1d(np.asarray(du, float))
        if b.fd_wrt == "x":
            steps = h * np.maximum(1.0, np.abs(x))
            dirs = np.diag(steps)
            X = np.hstack([x[:, None] + dirs, x[:, None] - dirs])
            cols = [X, np.repeat(z[:, None], X.shape[1], 1)]
            T = np.full((1, X.shape[1]), t)
            U, DU = np.repeat(u[:, None], X.shape[1], 1), np.repeat(du[:, None], X.shape[1], 1)
        elif b.fd_wrt == "z":
            steps = h * np.maximum(1.0, np.abs(z))
            dirs = np.diag(steps)
            Zs = np.hstack([z[:, None] + dirs, z[:, None] - dirs])
            cols = [np.repeat(x[:, None], Zs.shape[1], 1), Zs]
            T = np.full((1, Zs.shape[1]), t)
            U, DU = np.repeat(u[:, None], Zs.shape[1], 1), np.repeat(du[:, None], Zs.shape[1], 1)
        elif b.fd_wrt == "Zx":
            Zm = _dense(self.Z_fn(*args))
            steps = np.full(Zm.shape[1], h)
            dirs = Zm * h
            X = np.hstack([x[:, None] + dirs, x[:, None] - dirs])
            cols = [X, np.repeat(z[:, None], X.shape[1], 1)]
            T = np.full((1, X.shape[1]), t)
            U, DU = np.repeat(u[:, None], X.shape[1], 1), np.repeat(du[:, None], X.shape[1], 1)
        elif b.fd_wrt == "t":
            hs = h * max(1.0, abs(t))
            steps = np.array([hs])
            T = np.array([[t + hs, t - hs]])
            U = np.column_stack([u + hs * du, u - hs * du]) if u.size else np.zeros((0, 2))
            DU = np.repeat(du[:, None], 2, 1)
            cols = [np.repeat(x[:, None], 2, 1), np.repeat(z[:, None], 2, 1)]
        else:
            raise ValueError(f"unknown difference direction {b.fd_wrt!r}")
        n = T.shape[1]
        P = np.repeat(np.asarray(p, float)[:, None], n, 1)
        vals = _dense(self._mapped(k, fn, n)(T, cols[0], cols[1], U, DU, P))
        m = n // 2
        return (vals[:, :m] - vals[:, m:]) / (2 * steps[None, :])

    def law(self, j: int, args, p):
        """(placeholder values, value, structured Jacobian) of law block j at a state."""
        value_fn, actual_fn = self.law_fns[j]
        acts = actual_fn(*args)
        acts = acts if isinstance(acts, (list, tuple)) else [acts]
        vals = [_dense(a)[:, 0] if _dense(a).size else np.zeros(0) for a in acts]
        out = value_fn(*vals, args[0], args[3], p)
        return vals, _dense(out[0])[:, 0], _dense(out[1])

    def law_fd(self, j: int, vals: list[np.ndarray], t, u, p, h: float) -> np.ndarray:
        lb = self.rec.law_blocks[j]
        value_fn, _ = self.law_fns[j]
        base = vals[lb.wrt]
        steps = h * np.maximum(1.0, np.abs(base))
        cols = []
        for sign in (1.0, -1.0):
            for i in range(base.size):
                v = [w.copy() for w in vals]
                v[lb.wrt][i] += sign * steps[i]
                cols.append(_dense(value_fn(*v, t, u, p)[0])[:, 0])
        vals_m = np.column_stack(cols) if cols else np.zeros((0, 0))
        m = base.size
        return (vals_m[:, :m] - vals_m[:, m:]) / (2 * steps[None, :])


# ---------------------------------------------------------------------- the audit
def _new_check(rec: ElementRecord, name: str, label: str, reference: str, tol: Tolerances,
               rows, cols, note="", informational=False, kind="jacobian") -> Check:
    return Check(rec.name, rec.kind, rec.category, name, label, reference, tol.of(reference),
                 rows=list(rows), cols=list(cols), note=note, informational=informational,
                 kind_of_block=kind)


def check_record(inst: Instrumentation, rec: ElementRecord, states: list[State],
                 p: np.ndarray, options: AuditOptions, param_values: dict[str, float],
                 sweep_state: State | None = None) -> tuple[ElementResult, dict]:
    """All checks of one element at the given states; returns the result and its sweep."""
    tol = options.tolerances
    ev = _Evaluator(inst, rec)
    res = ElementResult(rec.name, rec.kind, rec.category, rec.bodies)
    checks: dict[tuple[str, str], Check] = {}
    for b in rec.blocks:
        if b.ad is not None:
            checks[(b.name, "ad")] = _new_check(rec, b.name, b.label, "ad", tol, b.rows, b.cols,
                                                b.note, informational=b.informational,
                                                kind=b.kind)
        if b.fd_of is not None:
            checks[(b.name, "fd")] = _new_check(rec, b.name, b.label, "fd", tol, b.rows, b.cols,
                                                b.note, kind=b.kind)
    sympy_ref = reference_for(rec.element) if rec.element is not None and rec.law_blocks \
        else None
    if rec.law_blocks:
        res.sympy = "checked" if sympy_ref is not None else "no SymPy reference"
    for lb in rec.law_blocks:
        checks[(lb.name, "fd")] = _new_check(rec, lb.name, lb.label, "fd", tol, lb.rows,
                                             lb.cols, kind="factor")
        if sympy_ref is not None and lb.name in sympy_ref.blocks:
            checks[(lb.name, "sympy")] = _new_check(rec, lb.name, lb.label, "sympy", tol,
                                                    lb.rows, lb.cols, kind="factor")
    for st in states:
        args = st.args(p)
        for k, (b, (s, a)) in enumerate(zip(rec.blocks, ev.blocks(args))):
            if a is not None:
                checks[(b.name, "ad")].update(st.label, s, a)
            if b.fd_of is not None:
                checks[(b.name, "fd")].update_fd(st.label, s,
                                                 lambda h: ev.fd(k, args, h), options)
        for j, lb in enumerate(rec.law_blocks):
            vals, _, jac = ev.law(j, args, p)
            checks[(lb.name, "fd")].update_fd(
                st.label, jac, lambda h: ev.law_fd(j, vals, st.t, st.u, p, h), options)
            if (lb.name, "sympy") in checks:
                ref = sympy_ref.evaluate(vals, param_values)[lb.name]
                checks[(lb.name, "sympy")].update(st.label, jac, ref)
    res.checks = list(checks.values())
    sweep: dict[str, list[float]] = {}
    if sweep_state is not None:
        args = sweep_state.args(p)
        blocks = ev.blocks(args)
        for k, b in enumerate(rec.blocks):
            if b.fd_of is None:
                continue
            s = blocks[k][0]
            sweep[b.name] = [relative_error(s, ev.fd(k, args, h)) for h in options.sweep]
        for j, lb in enumerate(rec.law_blocks):
            vals, _, jac = ev.law(j, args, p)
            sweep[lb.name] = [relative_error(jac, ev.law_fd(j, vals, sweep_state.t,
                                                            sweep_state.u, p, h))
                              for h in options.sweep]
    return res, sweep


def completeness(inst: Instrumentation, states: list[State], p: np.ndarray,
                 tol: Tolerances) -> ElementResult:
    """Σ of the element contributions against the assembled equations, per quantity.

    A failure means the assembly holds terms no element record accounts for (a new kind of
    contribution that bypasses the instrumented methods)."""
    eq, sym = inst.equations, inst.symbols
    n_g = eq.g.numel()
    totals = {k: ca.SX(getattr(eq, k).size1(), getattr(eq, k).size2())
              for k in ("f", "K", "D", "A", "g", "G", "gt", "C")}
    for rec in inst.records:
        if rec.category in ("body", "force"):
            for k in ("f", "K", "D", "A"):
                if k in rec.contribution:
                    totals[k] = totals[k] + rec.contribution[k]
        elif rec.category == "constraint":
            rs = rec.row_slice
            for k in ("g", "G", "gt", "C"):
                piece = ca.SX(totals[k].size1(), totals[k].size2())
                piece[rs, :] = rec.contribution[k]
                totals[k] = totals[k] + piece
    keys = [k for k in totals if k in ("f", "K", "D", "A") or n_g]
    fn = ca.Function("audit_sum", sym.args(),
                     [ca.densify(totals[k]) for k in keys] + [ca.densify(getattr(eq, k))
                                                              for k in keys])
    res = ElementResult("(all elements)", "sum", "model", [])
    labels = {"f": "Σ f_e = f", "K": "Σ K_e = K", "D": "Σ D_e = D", "A": "Σ A_b = A",
              "g": "Σ g_e = g", "G": "Σ G_e = G", "gt": "Σ g_t,e = g_t", "C": "Σ C_e = C"}
    checks = {k: Check(res.name, "sum", "model", k, labels[k], "sum", tol.sum) for k in keys}
    for st in states:
        out = fn(*st.args(p))
        out = out if isinstance(out, (list, tuple)) else [out]
        for i, k in enumerate(keys):
            checks[k].update(st.label, _dense(out[i]), _dense(out[len(keys) + i]))
    for c in checks.values():
        c.matrix = None  # not shown as a heatmap
    res.checks = list(checks.values())
    return res


def audit(model, options: AuditOptions | None = None, *, assembler: type | None = None,
          params: dict[str, float] | None = None, model_args: dict | None = None,
          states: list[State] | None = None) -> AuditResult:
    """Audit every element of ``model`` (see the module docstring).

    assembler: the Assembler class whose Jacobians are audited (tests inject a wrong one);
    params: parameter overrides by name; states: sample points (default: sampled with
    :func:`modeler.audit.states.sample_states`).
    """
    from .simplified import audit_simplified
    from .states import sample_states

    options = options or AuditOptions()
    assembler = assembler or Assembler  # looked up at call time (tests substitute it)
    inst = instrument(model, "full", assembler)
    # the same rules as --set and the API (positive mass, SPD inertia, ...)
    p = parameter_values(model.name, parameter_metas(model), params)
    param_values = dict(zip(model.parameters, p))
    run = None
    if states is None:
        states, run, note = sample_states(model, p, options)
    else:
        note = "states given by the caller"
    # the sweep at a perturbed state if there is one (nonzero velocities exercise D)
    sweep_state = next((s for s in states if not s.consistent), states[0])
    elements, sweep = [], {}
    for rec in inst.records:
        res, sw = check_record(inst, rec, states, p, options, param_values, sweep_state)
        elements.append(res)
        if sw:
            sweep[rec.name] = sw
    elements.append(completeness(inst, states, p, options.tolerances))
    simplified = None
    if options.simplified:
        simplified = audit_simplified(model, inst, states, p, options, assembler, run)
    result = AuditResult(model.name, dict(model_args or {}), options, states, elements, sweep,
                         sweep_state.label, simplified, note)
    log.info(result.summary())
    return result
