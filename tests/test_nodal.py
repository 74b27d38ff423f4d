"""Kernels in nodal form (flexible bodies under the modal Jacobian): the generated C and
NumPy kernels equal the plain CasADi kernels, the core carries no mode-shape products, a
wrong nodal form is caught when lowered, and the C runtime follows the reference algorithm."""
from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pytest

from modeler.codegen import CodegenError, lower
from modeler.resources import models_dir
from modeler.model import Model
from modeler.pipeline import build, simulate
from modeler.runtime import CasadiKernels, RuntimeOptions, simulate_reference
from modeler.runtime.c.kernels import CKernels
from modeler.symbolic import derive, parameter_vector

NODAL = ("dynamics", "dynamics_f", "constraints", "constraints_g")


def beam_model(inner_modes: int = 4) -> Model:
    """A spinning flexible beam (Buckens frame, inertia order 0) pinned at its root node,
    held by a spring-damper at its tip node and a bushing 5 cm off its middle node (the
    offset turns with the node: rotational mode shapes enter); the tip height as output."""
    sys.path.insert(0, str(models_dir()))
    import free_flex

    m = Model("nodal_beam", gravity=(0.0, 0.0, -9.81))
    sid = free_flex.build_sid(10, inner_modes)
    beam = m.flexible_body("beam", sid, position=(0.0, 0.0, 1.0), angular_velocity=(0, 0, 1.0),
                           inertia_order=0)
    base = np.array([0.0, 0.0, 1.0])
    m.spherical("pin", m.ground.marker("pin", tuple(base + sid.node(1).origin0)),
                beam.node_marker("root", 1))
    tip = sid.node(11).origin0
    tip_marker = beam.node_marker("tip", 11)
    m.spring_damper("spring", tip_marker,
                    m.ground.marker("anchor", tuple(base + tip + [0.0, 0.0, 0.5])),
                    stiffness=2000.0, damping=20.0)
    m.output("tip_z", lambda s: s.position(tip_marker)[2], unit="m")
    m.bushing("mount", beam.node_marker("mid", 6, offset=(0.0, 0.05, 0.0)),
              m.ground.marker("mount", tuple(base + sid.node(6).origin0 + [0.0, 0.05, 0.0])),
              stiffness=(1e4, 2e4, 3e4), damping=(10.0, 20.0, 30.0))
    return m


@pytest.fixture(scope="module")
def beam():
    model = beam_model()
    return build(model, "c", "modal"), build(model, "numpy", "modal")


def test_only_the_modal_jacobian_of_a_flexible_model_is_nodal():
    ks = derive(beam_model(), "modal").kernel_set
    assert set(ks.nodal) == set(NODAL)
    assert ks.nodal["dynamics"].post == (("f", "f_eta", "rows"),)
    assert ks.nodal["constraints"].post == (("G", "G_eta", "cols"),)
    assert not derive(beam_model(), "full").kernel_set.nodal


def test_nodal_kernels_equal_the_plain_kernels(beam):
    """C and NumPy kernels in nodal form against CasADi's plain functions on random
    arguments (the nodal coordinates of nodes with rotations, both post products)."""
    c_built, np_built = beam
    ks = c_built.derivation.kernel_set
    c_k, ca_k = CKernels(c_built.kernels, ks), CasadiKernels(ks)
    rng = np.random.default_rng(5)
    for _ in range(3):
        args = [rng.uniform(0, 1, 1)] + [rng.uniform(-1, 1, n) for n in
                                         (ks.meta.n_x, ks.meta.n_z, 0, 0)]
        args.append(parameter_vector(ks.meta) * rng.uniform(0.9, 1.1, len(ks.meta.parameters)))
        for name in NODAL:
            want = ca_k(name, *args)
            for got in (c_k(name, *args), np_built.kernels(name, *args)):
                for g, w in zip(got, want):
                    scale = max(1.0, float(np.max(np.abs(w), initial=0.0)))
                    assert np.max(np.abs(np.asarray(g) - w), initial=0.0) <= 1e-12 * scale, name


def test_the_core_leaves_the_mode_shape_products_to_the_nodal_loops():
    """The constraints kernel's core sees the beam only through its nodes: its operation
    count does not change with the number of modes (16 and 20 here), while the plain
    kernel's grows with the elastic columns of G (nq terms per entry); the products with
    E are the post's and prologue's multiply-adds, which do grow."""
    counts = {}
    for inner in (4, 8):
        ks = derive(beam_model(inner), "modal").kernel_set
        nodal = {k.name: k for k in lower(ks).kernels}
        plain = {k.name: k for k in lower(dataclasses.replace(ks, nodal={})).kernels}
        counts[inner] = (nodal["constraints"].n_ops, nodal["constraints"].nodal.flops,
                         plain["constraints"].n_ops)
        assert nodal["dynamics"].n_ops < plain["dynamics"].n_ops
    (core4, flops4, plain4), (core8, flops8, plain8) = counts[4], counts[8]
    assert core4 == core8 and flops8 > flops4 and plain8 > plain4


def test_a_wrong_nodal_form_is_rejected_when_lowered():
    ks = derive(beam_model(), "modal").kernel_set
    form = ks.nodal["constraints"]
    block = form.blocks[0]
    wrong = dataclasses.replace(block, E=tuple(tuple(2.0 * v for v in row) for row in block.E))
    broken = dataclasses.replace(ks, nodal={**ks.nodal, "constraints":
                                            dataclasses.replace(form, blocks=(wrong,))})
    with pytest.raises(CodegenError, match="nodal form differs from the kernel in output 'g'"):
        lower(broken)


def test_c_runtime_follows_the_reference_with_nodal_kernels(beam):
    """0.5 s of the pinned beam: the C runtime on its nodal kernels equals the reference
    algorithm on the same kernels, and the reference algorithm on CasADi's plain kernels
    (no nodal form at all)."""
    c_built, _ = beam
    ks = c_built.derivation.kernel_set
    params = parameter_vector(c_built.meta)
    opts = RuntimeOptions(h=1e-3, t_end=0.5)
    c_res = simulate(c_built, params, opts)
    ref = simulate_reference(CKernels(c_built.kernels, ks), params, opts)
    plain = simulate_reference(CasadiKernels(ks), params, opts)
    assert len(c_res.t) == len(ref.t) == len(plain.t) == 501
    assert np.max(np.abs(c_res.x - ref.x)) <= 1e-9
    assert np.max(np.abs(c_res.x - plain.x)) <= 1e-9
    assert np.max(np.abs(c_res.x[-1] - c_res.x[0])) > 1e-3       # it moved
    assert c_res.position_residual.max() < 1e-13 and c_res.velocity_residual.max() < 1e-13


def test_two_flexible_bodies_each_get_their_nodal_products():
    """Two pinned beams joined by a spring-damper between nodes of each: the nodal load and
    G's rows reach both bodies (one post product per body); C and NumPy kernels equal the
    plain CasADi kernels."""
    sys.path.insert(0, str(models_dir()))
    import free_flex

    m = Model("two_beams", gravity=(0.0, 0.0, -9.81))
    sid = free_flex.build_sid(6, 2)
    beams = []
    for k, y in enumerate((0.0, 0.5)):
        base = np.array([0.0, y, 1.0])
        beam = m.flexible_body(f"beam{k}", sid, position=tuple(base), inertia_order=0)
        m.spherical(f"pin{k}", m.ground.marker(f"pin{k}", tuple(base + sid.node(1).origin0)),
                    beam.node_marker("root", 1))
        beams.append(beam)
    m.spring_damper("link", beams[0].node_marker("tip", 7), beams[1].node_marker("tip", 7),
                    stiffness=500.0, damping=5.0)
    c_built, np_built = build(m, "c", "modal"), build(m, "numpy", "modal")
    ks = c_built.derivation.kernel_set
    ir = {k.name: k for k in lower(ks).kernels}
    assert {p.block for p in ir["dynamics"].nodal.posts} == {0, 1}
    assert {p.block for p in ir["constraints"].nodal.posts} == {0, 1}
    c_k, ca_k = CKernels(c_built.kernels, ks), CasadiKernels(ks)
    rng = np.random.default_rng(8)
    args = [rng.uniform(0, 1, 1)] + [rng.uniform(-1, 1, n) for n in
                                     (ks.meta.n_x, ks.meta.n_z, 0, 0)]
    args.append(parameter_vector(ks.meta))
    for name in NODAL:
        want = ca_k(name, *args)
        for got in (c_k(name, *args), np_built.kernels(name, *args)):
            for g, w in zip(got, want):
                scale = max(1.0, float(np.max(np.abs(w), initial=0.0)))
                assert np.max(np.abs(np.asarray(g) - w), initial=0.0) <= 1e-12 * scale, name
