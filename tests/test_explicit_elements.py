"""Force elements declared ``explicit``: in f, not in the approximate step Jacobians."""
from __future__ import annotations

import numpy as np
import pytest

from modeler.loader import load_model
from modeler.model import ModelError
from modeler.runtime import CasadiKernels, RuntimeOptions
from modeler.runtime.reference import ReferenceRuntime
from modeler.runtime.statics import static_equilibrium
from modeler.symbolic import derive, parameter_vector

STRUT = ("stiffness", "damping", "preload")


def _quarter_car(explicit: bool):
    m = load_model("quarter_car", {})
    next(e for e in m.elements if e.name == "strut").explicit = explicit
    return m


def _dynamics(derivation, p, rng):
    """M, f, Z, A, K, D (dense) at a random state near the design pose."""
    meta = derivation.kernel_set.meta
    fn = derivation.kernel_set.function("dynamics")
    x = np.array(meta.x0) + 1e-3 * rng.standard_normal(meta.n_x)
    z = 0.1 * rng.standard_normal(meta.n_z)
    n_u = fn.sparsity_in(3).nnz()
    out = fn(0.0, x, z, np.zeros(n_u), np.zeros(n_u), p)
    return [np.array(v.full()) for v in out]


@pytest.mark.parametrize("jacobian", ["simplified", "modal"])
def test_an_explicit_element_leaves_exactly_its_own_terms_out_of_K_and_D(jacobian):
    """The quarter car's strut declared explicit: f, M are unchanged, and K, D lose exactly
    the strut's terms, i.e. the change that zeroing the strut's parameters (its law is
    linear in them) makes to the implicit model's K and D. The full Jacobian ignores the
    flag. meta marks the element only where it is left out."""
    implicit, explicit = derive(_quarter_car(False), jacobian), derive(_quarter_car(True), jacobian)
    meta = implicit.kernel_set.meta
    p = parameter_vector(meta)
    names = [q.name for q in meta.parameters]
    p_zero = p.copy()
    for field in STRUT:
        p_zero[names.index(f"strut.{field}")] = 0.0
    a = _dynamics(implicit, p, np.random.default_rng(1))
    b = _dynamics(explicit, p, np.random.default_rng(1))
    c = _dynamics(implicit, p_zero, np.random.default_rng(1))
    b0 = _dynamics(explicit, p_zero, np.random.default_rng(1))
    for k in range(4):                                        # M, f, Z, A
        assert np.array_equal(a[k], b[k])
    for k in (4, 5):                                          # K, D
        strut = a[k] - c[k]
        assert np.max(np.abs(strut)) > 1e2                     # the strut is stiff enough to show
        np.testing.assert_allclose(b[k] - b0[k], 0.0, atol=1e-9 * np.max(np.abs(a[k])))
        np.testing.assert_allclose(a[k] - b[k], strut, rtol=0, atol=1e-9 * np.max(np.abs(a[k])))
    assert [f.explicit for f in explicit.kernel_set.meta.forces] == \
        [f.name == "strut" for f in meta.forces]
    full_i, full_e = derive(_quarter_car(False), "full"), derive(_quarter_car(True), "full")
    assert not any(f.explicit for f in full_e.kernel_set.meta.forces)
    for u, v in zip(_dynamics(full_i, p, np.random.default_rng(2)),
                    _dynamics(full_e, p, np.random.default_rng(2))):
        assert np.array_equal(u, v)


def test_static_equilibrium_with_an_explicit_element_is_the_same():
    """Where K lacks an explicit element's stiffness the static equilibrium differentiates f
    numerically; it finds the equilibrium of the implicit model (same f) to its tolerance."""
    results = []
    for explicit in (False, True):
        d = derive(_quarter_car(explicit), "simplified")
        meta = d.kernel_set.meta
        rt = ReferenceRuntime(CasadiKernels(d.kernel_set), parameter_vector(meta), RuntimeOptions())
        x0, _ = rt.initial_state()
        x, lam, res = static_equilibrium(rt, 0.0, x0)
        assert res <= 1e-9
        results.append((x, lam))
    np.testing.assert_allclose(results[0][0], results[1][0], rtol=0, atol=1e-8)
    np.testing.assert_allclose(results[0][1], results[1][1], rtol=1e-6, atol=1e-6)


def test_explicit_is_checked():
    m = _quarter_car(False)
    next(e for e in m.elements if e.name == "strut").explicit = "yes"
    next(e for e in m.elements if e.name == "tie_rod").explicit = True
    with pytest.raises(ModelError) as info:
        m.validate()
    found = {(p.element, p.field): p.message for p in info.value.problems}
    assert "expected True or False" in found[("strut", "explicit")]
    assert "a constraint is always in it" in found[("tie_rod", "explicit")]


def test_every_force_constructor_takes_explicit():
    """``explicit=`` on force_law, joint_spring_damper and tire, as on spring_damper and
    bushing, lands in the element and in the derivation's meta."""
    from modeler.model import Model

    m = Model("explicit_keywords")
    body = m.rigid_body("body", 10.0, np.eye(3), position=(0.0, 0.0, 1.0))
    wheel = m.rigid_body("wheel", 5.0, np.diag([0.4, 0.6, 0.4]), position=(0.0, 0.5, 1.0))
    m.revolute("hub", wheel.marker("hub"), body.marker_at("hub", (0.0, 0.5, 1.0)), axis=(0, 1, 0))
    m.force_law("law", (body.marker("top"), m.ground.marker_at("top", (0.0, 0.0, 2.0))),
                law=lambda L, Ld, p: 100.0 * L, explicit=True)
    m.joint_spring_damper("hub_spring", "hub", stiffness=10.0, explicit=True)
    m.tire("tire", wheel.marker("centre"), explicit=True)
    m.spring_damper("spring", body.marker("bottom"), m.ground.marker_at("bottom", (0, 0, 0)),
                    stiffness=1e3)
    m.validate()
    assert [e.explicit for e in m.elements if not e.is_constraint] == [True, True, True, False]
    for jacobian, left_out in (("simplified", {"law", "hub_spring", "tire"}), ("full", set())):
        meta = derive(m, jacobian=jacobian).kernel_set.meta
        assert {f.name for f in meta.forces if f.explicit} == left_out
