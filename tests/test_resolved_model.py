"""Model.validate() returns a frozen ResolvedModel and leaves the declared model as it was;
the derived frames it holds agree with geometry done by hand."""
from __future__ import annotations

from dataclasses import FrozenInstanceError, fields

import numpy as np
import pytest

from modeler.model import Marker, Model, ModelError, ResolvedModel, box_inertia

TILT = np.pi / 6           # the body's design rotation about world x [rad]
C, S = np.cos(TILT), np.sin(TILT)
RX = np.array([[1.0, 0.0, 0.0], [0.0, C, -S], [0.0, S, C]])   # A_WB


def _model() -> Model:
    """A tilted body on a hinge with a tilted axis, a rod, a McPherson strut, a bar and a
    joint spring; marker references are strings (resolution must not rewrite them) but the
    rod's (its default length is the design distance of Marker objects)."""
    m = Model("resolved")
    arm = m.rigid_body("arm", 2.0, box_inertia(2.0, (0.4, 0.1, 0.1)), position=(0.0, 0.0, 1.0),
                       orientation=RX)
    slider = m.rigid_body("slider", 1.0, np.eye(3) * 0.01, position=(1.0, 0.0, 0.0))
    arm.marker("hinge", (0.0, 0.0, 0.0))
    arm.marker("tip", (0.3, 0.4, 0.0))                  # body axes; world: see the test
    slider.marker("top", (0.0, 0.0, 0.5))
    slider.marker("side", (0.0, 0.3, 0.0))
    m.ground.marker("hinge", (0.0, 0.0, 1.0))
    m.ground.marker("anchor", (0.0, 0.0, 0.0))
    m.ground.marker("guide", (1.0, 0.0, 0.0))
    m.revolute("hinge", "arm.hinge", "ground.hinge", axis=(0.0, 2.0, 2.0))   # 45 deg in yz
    m.connection_rod("rod", m.ground.markers["anchor"], arm.markers["tip"])
    m.point_on_axis("strut", "slider.top", "ground.guide", axis=(0.0, 0.0, 3.0))
    m.anti_roll_bar("bar", ("arm.tip", "ground.anchor"), ("slider.side", "ground.guide"),
                    stiffness=100.0)
    m.joint_spring_damper("hinge_spring", "hinge", stiffness=5.0)
    return m


def _snapshot(model: Model) -> list[dict]:
    """vars() of every element, arrays and containers copied (identity kept alongside)."""
    out = []
    for e in model.elements:
        out.append({k: (v, np.array(v, copy=True) if isinstance(v, np.ndarray)
                        else dict(v) if isinstance(v, dict)
                        else tuple(v) if isinstance(v, tuple) else v)
                    for k, v in vars(e).items()})
    return out


def _same_snapshot(before: list[dict], after: list[dict]) -> bool:
    if len(before) != len(after):
        return False
    for b, a in zip(before, after):
        if b.keys() != a.keys():
            return False
        for key in b:
            (obj_b, val_b), (obj_a, val_a) = b[key], a[key]
            if obj_b is not obj_a:
                return False
            if isinstance(val_b, np.ndarray):
                if not np.array_equal(val_b, val_a):
                    return False
            elif isinstance(val_b, dict):
                if val_b.keys() != val_a.keys() or any(val_b[k] is not val_a[k] for k in val_b):
                    return False
            elif isinstance(val_b, tuple):
                if len(val_b) != len(val_a) or any(x is not y for x, y in zip(val_b, val_a)):
                    return False
            elif val_b is not val_a and val_b != val_a:
                return False
    return True


def test_validate_returns_the_resolved_model():
    m = _model()
    r = m.validate()
    assert isinstance(r, ResolvedModel) and r.model is m
    assert [e.name for e in r.elements] == [e.name for e in m.elements]
    assert all(e.resolved and all(isinstance(mk, Marker) for mk in e.markers)
               for e in r.elements)
    assert r.element("hinge").markers == (m.bodies["arm"].markers["hinge"],
                                          m.ground.markers["hinge"])
    assert [e.name for e in r.constraints] == ["hinge", "rod", "strut"]
    assert [e.name for e in r.forces] == ["bar", "hinge_spring"]
    assert r.name == m.name and r.rigid_bodies == m.rigid_bodies
    assert r.validate() is r


def test_the_resolved_model_is_frozen():
    r = _model().validate()
    with pytest.raises(FrozenInstanceError):
        r.elements = ()
    with pytest.raises(FrozenInstanceError):
        r.model = None
    hinge = r.element("hinge")
    with pytest.raises(FrozenInstanceError):
        hinge.frame_P = np.eye(3)
    with pytest.raises(FrozenInstanceError):
        hinge.markers = ()
    with pytest.raises(TypeError):
        hinge.params["x"] = None
    with pytest.raises(TypeError):
        r.bodies["other"] = None
    with pytest.raises(TypeError):
        r.parameters["other"] = None


def test_a_second_validate_gives_an_equal_result():
    m = _model()
    first, second = m.validate(), m.validate()
    assert first == second
    assert first.elements[0] is not second.elements[0]          # fresh copies each time
    for a, b in zip(first.elements, second.elements):
        for f in fields(a):
            va, vb = getattr(a, f.name), getattr(b, f.name)
            if isinstance(va, np.ndarray):
                assert np.array_equal(va, vb), (a.name, f.name)
    assert first != _model().validate()           # another declaration, another model


def test_the_hinge_frames_rotate_the_tilted_axis_into_each_body():
    """axis (0, 2, 2): the unit axis n = (0, 1, 1)/sqrt 2 at 45 deg in the world yz plane;
    the arm is turned 30 deg about x, so in its axes n sits at 45 - 30 = 15 deg."""
    hinge = _model().validate().element("hinge")
    r2 = np.sqrt(0.5)
    n_W = np.array([0.0, r2, r2])
    np.testing.assert_allclose(hinge.frame_P[:, 2], [0.0, np.cos(np.pi / 12),
                                                      np.sin(np.pi / 12)], atol=1e-15)
    np.testing.assert_allclose(hinge.frame_Q[:, 2], n_W, atol=1e-15)   # ground: world axes
    # the same world frame J from both sides, a rotation whose z axis is n
    J = RX @ hinge.frame_P
    np.testing.assert_allclose(J, hinge.frame_Q, atol=1e-15)
    np.testing.assert_allclose(J.T @ J, np.eye(3), atol=1e-15)
    assert np.linalg.det(J) == pytest.approx(1.0, abs=1e-15)
    # x = e_x x n / |e_x x n| = (0, -1, 1)/sqrt 2, y = n x x = e_x
    np.testing.assert_allclose(J[:, 0], [0.0, -r2, r2], atol=1e-15)
    np.testing.assert_allclose(J[:, 1], [1.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_array_equal(hinge.axis_W, [0.0, 2.0, 2.0])        # as declared


def test_the_rod_and_the_other_derived_fields_by_hand():
    r = _model().validate()
    # arm.tip in world: (0, 0, 1) + RX (0.3, 0.4, 0) = (0.3, 0.4 cos, 1 + 0.4 sin)
    tip_W = np.array([0.3, 0.4 * C, 1.0 + 0.4 * S])
    rod = r.element("rod")
    np.testing.assert_allclose(rod.markers[1].world_position(), tip_W, atol=1e-15)
    assert rod.params["length"].default == pytest.approx(np.linalg.norm(tip_W), abs=1e-15)
    assert rod.params["length"].default == pytest.approx(np.sqrt(0.09 + 0.16 + 1.0 + 0.8 * S))
    # the strut's axis in the ground (world) axes, normalised
    np.testing.assert_allclose(r.element("strut").axis_B, [0.0, 0.0, 1.0], atol=1e-15)
    # the bar: n = z in both Q bodies (the ground), travel s = n . (r_P - r_Q) per side
    bar = r.element("bar")
    for axis in bar.axis_B:
        np.testing.assert_allclose(axis, [0.0, 0.0, 1.0], atol=1e-15)
    side_W = np.array([1.0, 0.3, 0.0])                  # slider.side: (1, 0, 0) + (0, 0.3, 0)
    assert bar.offset0 == pytest.approx((tip_W[2] - 0.0) - (side_W[2] - 0.0), abs=1e-15)
    # the joint spring acts through the resolved hinge, on its markers
    spring = r.element("hinge_spring")
    assert spring.joint_element is r.element("hinge")
    assert spring.markers == r.element("hinge").markers


def test_validate_leaves_the_declared_model_unchanged():
    m = _model()
    before = _snapshot(m)
    m.validate()
    m.validate()
    assert _same_snapshot(before, _snapshot(m))
    assert m.element("hinge").markers == ("arm.hinge", "ground.hinge")
    hinge = m.element("hinge")
    assert not hinge.resolved and hinge.frame_P is None and hinge.frame_Q is None
    spring = m.element("hinge_spring")
    assert spring.markers == () and spring.joint_element is None
    hinge.explicit = False                              # a declaration stays editable


def test_a_failing_validation_collects_every_problem_and_changes_nothing():
    m = _model()
    m.revolute("bad_axis", "slider.top", "ground.guide", axis=(0.0, 0.0, 0.0))
    m.spherical("unknown", "nobody.p", "ground.anchor")
    before = _snapshot(m)
    with pytest.raises(ModelError) as info:
        m.validate()
    fields_ = {(p.element, p.field) for p in info.value.problems}
    assert {("bad_axis", "axis"), ("unknown", "P")} <= fields_
    assert _same_snapshot(before, _snapshot(m))


def test_derivation_reads_the_resolved_elements():
    """derive() accepts the declaration or its resolution and gives the same kernels."""
    import casadi as ca

    from modeler.symbolic import derive

    m = _model()
    a, b = derive(m), derive(m.validate())
    assert a.model is m                     # the declaration; the assembler resolves it
    args = [np.full(s.shape, 0.1) for s in a.symbols.args()]
    for name in ("constraints", "dynamics"):
        fa, fb = a.function(name), b.function(name)
        for out_a, out_b in zip(fa.call(args), fb.call(args)):
            np.testing.assert_array_equal(np.array(ca.DM(out_a)), np.array(ca.DM(out_b)))
