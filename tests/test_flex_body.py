"""Flexible bodies in the derivation and runtime (issue 4): SID equations against an
independent particle sum, chain-rule Jacobians on node markers, the cantilever against
Euler-Bernoulli, momentum of a free flexible body."""
from __future__ import annotations

import importlib.util
import itertools
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import scipy.linalg as sla
from scipy import sparse

from modeler.flex.cms import sid_from_fe
from modeler.flex.nodes import NodeTable
from modeler.loader import load_model
from modeler.model import Model, ModelError, box_inertia
from modeler.model.geometry import rotation_from_quaternion
from modeler.pipeline import build, simulate
from modeler.runtime import CasadiKernels, RuntimeOptions, simulate_reference
from modeler.runtime.reference import ReferenceRuntime
from modeler.runtime.statics import static_equilibrium
from modeler.symbolic import derive, parameter_vector

MODELS = Path(__file__).resolve().parent.parent / "models"


def _module(name):
    spec = importlib.util.spec_from_file_location(f"_test_{name}", MODELS / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _random_state(meta, rng, q_scale=0.1):
    x = rng.normal(size=meta.n_x) * q_scale
    z = rng.normal(size=meta.n_z)
    for k in meta.quaternions:
        x[k:k + 4] = rng.normal(size=4)
        x[k:k + 4] /= np.linalg.norm(x[k:k + 4])
    return x, z


def _rel(a, b):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b), initial=0.0) / max(1.0, np.max(np.abs(b), initial=0.0)))


# ---------------------------------------------------------------- particle-sum truth
def truss_lattice():
    """A 2 x 2 x 5 lattice of point masses joined by axial springs (3-DOF nodes)."""
    pts = np.array([(0.25 * i, 0.1 * j, 0.08 * k) for i in range(5) for j in range(2)
                    for k in range(2)])
    pts = pts - pts.mean(axis=0) + [0.03, -0.01, 0.02]          # FE origin off the CoG
    rng = np.random.default_rng(7)
    masses = rng.uniform(0.5, 2.0, len(pts))
    n = len(pts)
    K = np.zeros((3 * n, 3 * n))
    for a, b in itertools.combinations(range(n), 2):
        d = pts[b] - pts[a]
        if np.linalg.norm(d) > 0.3:
            continue
        e = d / np.linalg.norm(d)
        ke = 1e5 / np.linalg.norm(d) * np.outer(e, e)
        for (i, j), s in (((a, a), 1), ((b, b), 1), ((a, b), -1), ((b, a), -1)):
            K[3 * i:3 * i + 3, 3 * j:3 * j + 3] += s * ke
    M = np.diag(np.repeat(masses, 3))
    nodes = NodeTable(np.arange(1, n + 1), pts, dofs_per_node=3)
    return sparse.csr_matrix(M), sparse.csr_matrix(K), nodes, masses


def test_sid_equations_equal_particle_sum():
    """M(x) and f(x, z) of the SID body equal sums over the lumped masses of the same FE
    body: values and first q-derivatives at q = 0 on random r, p, v, omega, q'.

    The SID is a first-order Taylor expansion: it has no terms of second order in the
    elastic motion (J2, and the gyroscopic term -2 ∫ (Φq)~ (Φq')~ ω dm, bilinear in q and
    q'). The q-derivative of f is therefore compared with q' = 0 and with omega = 0 apart.
    """
    M_fe, K_fe, nodes, masses = truss_lattice()
    sid = sid_from_fe(M_fe, K_fe, nodes, mode="free", boundary_nodes=[1, 20], n_inner=5,
                      interface_nodes=list(nodes.ids))
    model = Model("particles", gravity=(0.3, -0.2, -9.81))
    model.flexible_body("body", sid)
    d = derive(model)
    sym, eq = d.symbols, d.equations
    x, z = sym.x, sym.z
    p, q = x[3:7], x[7:]
    v, w, qd = z[0:3], z[3:6], z[6:]
    from modeler.symbolic.quaternion import rotation
    A = rotation(p)
    gvec = ca.DM([0.3, -0.2, -9.81])
    M_true, f_true = ca.SX(d.layout.n_z, d.layout.n_z), ca.SX(d.layout.n_z, 1)
    for node, m_i in zip(sid.nodes, masses):
        phi = ca.DM(node.phi)
        s = ca.DM(node.origin0) + phi @ q
        v_i = v + A @ (ca.cross(w, s) + phi @ qd)
        B = ca.jacobian(v_i, z)
        accel_velocity_part = ca.jtimes(v_i, x, eq.Z @ z)   # dB/dt z
        M_true += m_i * B.T @ B
        f_true += m_i * B.T @ (gvec - accel_velocity_part)
    f_true += ca.vertcat(ca.SX.zeros(6, 1), -ca.DM(sid.Ke) @ q - ca.DM(sid.De) @ qd)
    exprs = [eq.M, M_true, eq.f, f_true, ca.jacobian(ca.vec(eq.M), q),
             ca.jacobian(ca.vec(M_true), q), ca.jacobian(eq.f, q), ca.jacobian(f_true, q)]
    fn = ca.Function("cmp", [x, z, sym.p], exprs)
    rng = np.random.default_rng(3)
    pv = parameter_vector(d.kernel_set.meta)
    names = ["M", "f", "dM/dq", "df/dq"]
    for trial in range(6):
        xv, zv = _random_state(d.kernel_set.meta, rng)
        xv[7:] = 0.0
        zv[6:] *= trial % 2                  # alternate: q' = 0 / omega = 0
        zv[3:6] *= 1 - trial % 2
        out = [np.array(o) for o in fn(xv, zv, pv)]
        for k in range(0, len(out), 2):
            assert _rel(out[k], out[k + 1]) <= 1e-10, names[k // 2]
        # values at q = 0 hold with every velocity at once
        xv, zv = _random_state(d.kernel_set.meta, rng)
        xv[7:] = 0.0
        out = [np.array(o) for o in fn(xv, zv, pv)]
        for k in range(0, 6, 2):
            assert _rel(out[k], out[k + 1]) <= 1e-10, names[k // 2]


def _skew(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


@pytest.mark.parametrize("reduction", ["clamped", "free"])
def test_inertia_order_zero_takes_every_inertia_term_at_q_zero(reduction):
    """inertia_order=0: M and f of the body equal the SID's terms at q = q' = 0, written
    out here in NumPy from the SID arrays (a Craig-Bampton body, whose couplings mc0, Ct0,
    Cr0 are not zero, and a free body in a mean-axis frame), at random states with q and
    q' far from zero; the first-order body differs there."""
    if reduction == "clamped":
        sid = _module("cantilever").build_sid(elements=6, modes=3)
    else:
        sid = _module("free_flex").build_sid(elements=6, inner_modes=2)
    gravity = np.array([0.3, -0.2, -9.81])
    out = {}
    for order in (0, 1):
        model = Model("order", gravity=tuple(gravity))
        model.flexible_body("body", sid, inertia_order=order)
        d = derive(model)
        out[order] = (d.kernel_set.function("dynamics"), parameter_vector(d.kernel_set.meta),
                      d.kernel_set.meta)
    fn, pv, meta = out[0]
    nq = sid.nq
    mc0, Ct, Cr0, Oe0 = sid.mc0, sid.Ct0, sid.Cr0, sid.Oe0
    rng = np.random.default_rng(5)
    for _ in range(3):
        x, z = _random_state(meta, rng, q_scale=0.3)
        A = rotation_from_quaternion(x[3:7])
        w, q, qd = z[3:6], x[7:], z[6:]
        M = np.zeros((6 + nq, 6 + nq))
        M[:3, :3] = sid.m * np.eye(3)
        M[:3, 3:6] = A @ _skew(mc0).T
        M[:3, 6:] = A @ Ct.T
        M[3:6, 3:6] = sid.J0
        M[3:6, 6:] = Cr0.T
        M[6:, 6:] = sid.Me
        M = np.triu(M) + np.triu(M, 1).T
        Omega = np.array([w[0] ** 2, w[1] ** 2, w[2] ** 2, w[0] * w[1], w[1] * w[2],
                          w[0] * w[2]])
        g_K = A.T @ gravity
        f = np.concatenate([sid.m * gravity - A @ np.cross(w, np.cross(w, mc0)),
                            -np.cross(w, sid.J0 @ w) + np.cross(mc0, g_K),
                            -Oe0 @ Omega - sid.Ke @ q - sid.De @ qd + Ct @ g_K])
        args = [0.0, x, z, np.zeros(0), np.zeros(0), pv]
        M0, f0 = (np.array(o) for o in fn(*args)[:2])
        f0 = f0.ravel()
        assert _rel(M0, M) <= 1e-12 and _rel(f0, f) <= 1e-12
        f1 = np.array(out[1][0](*args)[1]).ravel()     # J(q) w, Gr(q') w: another moment
        assert np.max(np.abs(f1[3:6] - f[3:6])) > 1e-3 * np.max(np.abs(f[3:6]))


def test_inertia_order_must_be_zero_or_one():
    m = Model("bad_order")
    m.flexible_body("beam", _module("free_flex").build_sid(elements=4, inner_modes=1),
                    inertia_order=2)
    with pytest.raises(ModelError) as err:
        m.validate()
    assert "beam.inertia_order" in str(err.value) and "expected 0 or 1, got 2" in str(err.value)


# ---------------------------------------------------------------- Jacobians on node markers
def flexible_assembly() -> Model:
    fb = _module("free_flex")
    sid = fb.build_sid(elements=10, inner_modes=3)
    m = Model("flex_elements")
    beam = m.flexible_body("beam", sid, position=(0.0, 0.0, 1.0))
    link = m.rigid_body("link", 0.5, box_inertia(0.5, (0.3, 0.05, 0.05)), position=(1.15, 0, 1.0))
    end = beam.node_marker("end", 11)
    middle = beam.node_marker("middle", 6, offset=(0.0, 0.01, 0.0))
    start = beam.node_marker("start", 1)
    m.revolute("hinge", end, link.marker_at("hinge", end.world_position()), axis=(0, 1, 0))
    m.connection_rod("rod", m.ground.marker("anchor", (0.0, 0.4, 1.5)), middle)
    m.spring_damper("spring", start, m.ground.marker("s", (-1.5, 0.2, 1.3)), 300.0, 4.0)
    m.bushing("mount", middle, link.marker("b", (0.1, 0.0, 0.0)), (1e3, 2e3, 3e3), (5, 6, 7),
              rotational_stiffness=(10.0, 20.0, 30.0), rotational_damping=(0.1, 0.2, 0.3))
    m.applied_torque("torque", start, [0.1, -0.2, 0.3], frame="body")
    return m


@pytest.mark.parametrize("jacobian", ["full", "simplified", "modal"])
def test_structured_jacobians_on_flexible_markers(jacobian):
    d = derive(flexible_assembly(), jacobian)
    ks, meta = d.kernel_set, d.kernel_set.meta
    pv = parameter_vector(meta)
    rng = np.random.default_rng(11)
    for _ in range(3):
        xv, zv = _random_state(meta, rng, q_scale=0.05)
        args = [0.2, xv, zv, np.zeros(0), np.zeros(0), pv]
        M, f, Z, A, K, D = [np.array(o) for o in ks.function("dynamics")(*args)]
        g, G, gt, _ = [np.array(o) for o in ks.function("constraints")(*args)]
        C = np.array(ks.function("constraints_jac_x")(*args))
        ref = {k: np.array(fn(*args)) for k, fn in d.reference.items()}
        if jacobian == "full":
            assert _rel(K, ref["K"]) <= 1e-12 and _rel(D, ref["D"]) <= 1e-12
        assert _rel(G, ref["G"]) <= 1e-12 and _rel(gt, ref["gt"]) <= 1e-12
        assert _rel(C @ Z, ref["C"] @ Z) <= 1e-12
        assert _rel(A, ref["A"]) <= 1e-12


def test_simplified_jacobian_drops_only_velocity_terms():
    full, simple = derive(flexible_assembly(), "full"), derive(flexible_assembly(), "simplified")
    meta = full.kernel_set.meta
    pv = parameter_vector(meta)
    xv, zv = _random_state(meta, np.random.default_rng(2), q_scale=0.05)
    at_rest = [0.0, xv, np.zeros(meta.n_z), np.zeros(0), np.zeros(0), pv]
    moving = [0.0, xv, zv, np.zeros(0), np.zeros(0), pv]
    kf = [np.array(o) for o in full.function("dynamics")(*at_rest)]
    ksim = [np.array(o) for o in simple.function("dynamics")(*at_rest)]
    assert _rel(ksim[4], kf[4]) <= 1e-12            # no velocity: the variants agree
    kf = [np.array(o) for o in full.function("dynamics")(*moving)]
    ksim = [np.array(o) for o in simple.function("dynamics")(*moving)]
    assert _rel(ksim[1], kf[1]) == 0.0               # same forces, only the Jacobian differs
    assert _rel(ksim[5], kf[5]) > 1e-6               # Coriolis/gyroscopic part of D dropped


def test_modal_jacobian_keeps_only_modal_terms_on_elastic_coordinates():
    """modal = simplified on the reference-frame and rigid-body blocks; on the elastic rows
    and columns only the body's own -Ke, -De (the element couplings are explicit)."""
    model = flexible_assembly()
    simple, modal = derive(model, "simplified"), derive(flexible_assembly(), "modal")
    meta = simple.kernel_set.meta
    beam = next(b for b in meta.bodies if b.name == "beam")
    qx = np.arange(beam.x[0] + 7, beam.x[1])
    qz = np.arange(beam.z[0] + 6, beam.z[1])
    fx = np.setdiff1d(np.arange(meta.n_x), qx)
    fz = np.setdiff1d(np.arange(meta.n_z), qz)
    pv = parameter_vector(meta)
    sid = model.bodies["beam"].sid
    rng = np.random.default_rng(4)
    for _ in range(2):
        xv, zv = _random_state(meta, rng, q_scale=0.05)
        args = [0.3, xv, zv, np.zeros(0), np.zeros(0), pv]
        ks = [np.array(o) for o in simple.function("dynamics")(*args)]
        km = [np.array(o) for o in modal.function("dynamics")(*args)]
        for a, b in zip(km[:4], ks[:4]):           # M, f, Z, A: the same model
            # (to round-off: the modal variant's nodal form sums f's elastic rows as
            # E^T times the nodal loads)
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-14 * max(1.0, np.abs(b).max()))
        Ks, Ds, Km, Dm = ks[4], ks[5], km[4], km[5]
        assert _rel(Km[np.ix_(fz, fx)], Ks[np.ix_(fz, fx)]) <= 1e-12
        assert _rel(Dm[np.ix_(fz, fz)], Ds[np.ix_(fz, fz)]) <= 1e-12
        np.testing.assert_allclose(Km[np.ix_(qz, qx)], -sid.Ke, rtol=0,
                                   atol=1e-12 * np.abs(sid.Ke).max())
        np.testing.assert_allclose(Dm[np.ix_(qz, qz)], -sid.De, rtol=0,
                                   atol=1e-12 * max(1.0, np.abs(sid.De).max()))
        assert np.all(Km[np.ix_(fz, qx)] == 0) and np.all(Dm[np.ix_(fz, qz)] == 0)
        assert np.all(Dm[np.ix_(qz, fz)] == 0)
        # what modal drops is real: the simplified variant couples elements and modes
        assert _rel(Ks[np.ix_(qz, qx)], -sid.Ke) > 1e-6


def test_modal_jacobian_converges_to_the_full_jacobian_run():
    """The Jacobian variants are W-methods of the same equations: each is first-order
    consistent, so runs with different variants differ at O(h). Over 0.1 s of the
    assembly's fall (about 0.9 m) modal and simplified stay within mm of full and the
    difference shrinks with h, modal's about as much as simplified's."""
    built = {j: build(flexible_assembly(), "numpy", j) for j in ("full", "simplified", "modal")}
    diffs = {"simplified": [], "modal": []}
    for h in (1e-3, 5e-4):
        runs = {j: simulate_reference(b.kernels, parameter_vector(b.meta),
                                      RuntimeOptions(h=h, t_end=0.1)) for j, b in built.items()}
        for j in diffs:
            diffs[j].append(np.max(np.abs(runs[j].x - runs["full"].x)))
    print(f"flexible assembly, max |dx| vs full at h = 1e-3, 5e-4: {diffs}")
    for j, (d1, d2) in diffs.items():
        assert d1 < 5e-3 and d1 / d2 > 1.4, (j, d1, d2)
    assert diffs["modal"][0] < 2.0 * diffs["simplified"][0]


def test_structured_jacobians_against_finite_differences():
    d = derive(flexible_assembly())
    ks, meta = d.kernel_set, d.kernel_set.meta
    pv = parameter_vector(meta)
    dyn = ks.function("dynamics")
    xv, zv = _random_state(meta, np.random.default_rng(5), q_scale=0.05)
    args = [0.1, xv, zv, np.zeros(0), np.zeros(0), pv]
    K, D = np.array(dyn(*args)[4]), np.array(dyn(*args)[5])
    fd_K = np.zeros_like(K)
    for j in range(meta.n_x):
        h = 1e-6 * max(1.0, abs(xv[j]))
        xp, xm = xv.copy(), xv.copy()
        xp[j] += h
        xm[j] -= h
        fd_K[:, j] = (np.array(dyn(0.1, xp, zv, [], [], pv)[1]) -
                      np.array(dyn(0.1, xm, zv, [], [], pv)[1]))[:, 0] / (2 * h)
    fd_D = np.zeros_like(D)
    for j in range(meta.n_z):
        h = 1e-6 * max(1.0, abs(zv[j]))
        zp, zm = zv.copy(), zv.copy()
        zp[j] += h
        zm[j] -= h
        fd_D[:, j] = (np.array(dyn(0.1, xv, zp, [], [], pv)[1]) -
                      np.array(dyn(0.1, xv, zm, [], [], pv)[1]))[:, 0] / (2 * h)
    assert _rel(K, fd_K) <= 1e-6 and _rel(D, fd_D) <= 1e-6


# ---------------------------------------------------------------- cantilever
def test_cantilever_frequencies_and_tip_deflection():
    cant = _module("cantilever")
    EI = cant.SECTION.E * cant.SECTION.Iy
    rho_a, L = cant.SECTION.rho * cant.SECTION.A, cant.LENGTH
    d = derive(load_model("cantilever"))
    k, meta = CasadiKernels(d.kernel_set), d.kernel_set.meta
    P = 25.0
    pv = parameter_vector(meta, {"gravity.z": 0.0, "tip_force": P})
    rt = ReferenceRuntime(k, pv, RuntimeOptions())
    x0, _ = rt.initial_state()
    x, _, res = static_equilibrium(rt, 0.0, x0)
    z0, none = np.zeros(meta.n_z), np.zeros(0)
    tip = k("outputs", 0.0, x, z0, none, none, pv)[0][0]
    assert res <= 1e-9
    assert tip == pytest.approx(P * L ** 3 / (3 * EI), rel=5e-3)
    # eigenfrequencies of the linearised constrained simulation model
    M, _, Z, _, K, _ = k("dynamics", 0.0, x, z0, none, none, pv)
    G = rt.constraints(0.0, x, z0, none, none)[1]
    N = sla.null_space(G)
    lam = np.sort(sla.eigvals(-N.T @ K @ Z @ N, N.T @ M @ N).real)
    f_hz = np.sqrt(lam) / (2 * np.pi)
    beta_l = np.array([1.87510, 4.69409, 7.85476, 10.99554])
    euler_bernoulli = beta_l ** 2 * np.sqrt(EI / (rho_a * L ** 4)) / (2 * np.pi)
    bending = f_hz[0:8:2]            # square section: each bending frequency twice
    assert np.allclose(f_hz[1:8:2], bending, rtol=1e-6)
    assert np.all(np.abs(bending / euler_bernoulli - 1) < 5e-3)


# ---------------------------------------------------------------- free flexible body
def _momenta(kernels, pv, x, z):
    M = kernels("dynamics", 0.0, x, z, np.zeros(0), np.zeros(0), pv)[0]
    h = M @ z
    A = rotation_from_quaternion(x[3:7])
    return h[0:3], np.cross(x[0:3], h[0:3]) + A @ h[3:6]


def test_free_flex_conserves_momentum():
    """Spin about the principal z axis with first-mode vibration: momentum conserved to
    round-off over 2 s at h = 1e-4 while implicit Euler damps the vibration. The 20k steps
    run in C (equal to the NumPy reference: tests/test_c_runtime.py); the momenta come
    from the NumPy kernels."""
    model = load_model("free_flex")
    built = build(model, "numpy")
    pv = parameter_vector(built.meta)
    res = simulate(build(model, "c"), pv, RuntimeOptions(h=1e-4, t_end=2.0, log_every=500))
    lin0, ang0 = _momenta(built.kernels, pv, res.x[0], res.z[0])
    for x, z in zip(res.x[1:], res.z[1:]):
        lin, ang = _momenta(built.kernels, pv, x, z)
        assert np.linalg.norm(lin - lin0) <= 1e-6 * np.linalg.norm(lin0)
        assert np.linalg.norm(ang - ang0) <= 1e-6 * np.linalg.norm(ang0)
    q_first = np.abs(res.x[:, 7:]).max(axis=1)
    assert q_first[-1] < q_first[0]                  # the vibration is there and decays


def test_free_flex_tumbling_drift_is_first_order_in_h():
    """A general tumble: implicit Euler changes the angular momentum at O(h)."""
    built = build(load_model("free_flex", {"tumble": "0.5"}), "numpy")
    pv = parameter_vector(built.meta)
    drift = []
    for h in (1e-3, 1e-4):
        res = simulate_reference(built.kernels, pv, RuntimeOptions(h=h, t_end=0.1,
                                                                   log_every=10 ** 6))
        ang0, ang1 = (_momenta(built.kernels, pv, res.x[i], res.z[i])[1] for i in (0, -1))
        drift.append(np.linalg.norm(ang1 - ang0) / np.linalg.norm(ang0))
    assert 7.0 < drift[0] / drift[1] < 13.0


# ---------------------------------------------------------------- errors
def test_bad_flexible_body_input_is_reported(tmp_path):
    bad = tmp_path / "broken.sid.npz"
    bad.write_bytes(b"not a zip file")
    m = Model("broken")
    m.flexible_body("body", bad)
    fb = _module("free_flex")
    other = m.flexible_body("beam", fb.build_sid(elements=4, inner_modes=1))
    other.node_marker("nowhere", 99)
    with pytest.raises(ModelError) as err:
        m.validate()
    text = str(err.value)
    assert "body.sid" in text and "could not load SID data" in text
    assert "beam.nowhere.node" in text and "99" in text
