"""String marker references ("body.marker") work wherever Marker objects do: the same
default lengths (the design distance), the same kernels and trajectory; a bad reference is
reported on the element's field with the markers that are known."""
from __future__ import annotations

import numpy as np
import pytest

from modeler.model import Model, ModelError, box_inertia
from modeler.runtime import CasadiKernels, RuntimeOptions, simulate_reference
from modeler.symbolic import derive, parameter_vector

# design pose [m]: the arm's tip (1, 0, 0); the bob's top (1, 0, -0.2) and side
# (1.1, 0, -0.3); the ground anchor (1.4, 0, 0.1)
ROD_LENGTH = 0.2                                   # |tip - top|
SPRING_LENGTH = float(np.hypot(0.3, 0.4))           # |side - anchor| = 0.5


def _model(strings: bool) -> Model:
    """An arm on a hinge with a bob hanging from its tip on a rod, tied to ground by a
    spring, a bushing and an anti-roll bar, pushed by a force; every marker reference a
    ``"body.marker"`` string if ``strings``, else the Marker object."""
    m = Model("strings" if strings else "objects")
    arm = m.rigid_body("arm", 2.0, box_inertia(2.0, (1.0, 0.05, 0.05)), position=(0.5, 0, 0))
    bob = m.rigid_body("bob", 1.0, box_inertia(1.0, (0.2, 0.2, 0.2)), position=(1.0, 0, -0.3))
    mk = {"ground.o": m.ground.marker("o"), "ground.anchor": m.ground.marker(
              "anchor", (1.4, 0.0, 0.1)), "ground.bush": m.ground.marker("bush", (1.0, 0, -0.3)),
          "arm.o": arm.marker("o", (-0.5, 0, 0)), "arm.tip": arm.marker("tip", (0.5, 0, 0)),
          "arm.l": arm.marker("l", (0.2, 0.1, 0)), "arm.r": arm.marker("r", (0.2, -0.1, 0)),
          "bob.top": bob.marker("top", (0, 0, 0.1)), "bob.side": bob.marker("side", (0.1, 0, 0)),
          "bob.l": bob.marker("l", (0, 0.1, 0)), "bob.r": bob.marker("r", (0, -0.1, 0))}
    ref = (lambda name: name) if strings else mk.__getitem__
    m.revolute("hinge", ref("ground.o"), ref("arm.o"), axis=(0, 1, 0))
    m.connection_rod("rod", ref("arm.tip"), ref("bob.top"))
    m.spring_damper("spring", ref("bob.side"), ref("ground.anchor"), stiffness=200.0,
                    damping=2.0)
    m.bushing("bush", ref("bob.top"), ref("ground.bush"), stiffness=(50.0, 50.0, 50.0))
    m.anti_roll_bar("bar", (ref("bob.l"), ref("arm.l")), (ref("bob.r"), ref("arm.r")),
                    stiffness=300.0)
    m.applied_force("push", ref("bob.side"), (0.0, 5.0, 0.0))
    m.output("side_y", lambda s: s.position(ref("bob.side"))[1], unit="m")
    return m


def _run(model: Model):
    ks = derive(model).kernel_set
    return ks.meta, simulate_reference(CasadiKernels(ks), parameter_vector(ks.meta),
                                       RuntimeOptions(h=1e-3, t_end=0.05))


def test_string_markers_give_the_design_distance_as_default_length():
    for strings in (True, False):
        params = _model(strings).parameters
        assert params["rod.length"].default == pytest.approx(ROD_LENGTH, abs=1e-15)
        assert params["spring.free_length"].default == pytest.approx(SPRING_LENGTH, abs=1e-15)


def test_string_markers_give_the_same_kernels_and_trajectory_as_marker_objects():
    meta_s, run_s = _run(_model(strings=True))
    meta_o, run_o = _run(_model(strings=False))
    assert [p.to_dict() for p in meta_s.parameters] == [p.to_dict() for p in meta_o.parameters]
    assert run_s.ok and run_o.ok and len(run_s.t) == 51
    # the pushed bob moves: the comparison is not of two resting states
    assert np.ptp(run_s.y[:, 0]) > 1e-4
    for field in ("x", "z", "y", "lam"):
        np.testing.assert_array_equal(getattr(run_s, field), getattr(run_o, field))


def _problems(model: Model) -> dict:
    with pytest.raises(ModelError) as info:
        model.validate()
    return {(p.element, p.field): p.message for p in info.value.problems}


def test_a_bad_string_reference_names_the_element_field_and_known_markers():
    m = Model("bad_ref")
    bob = m.rigid_body("bob", 1.0, np.eye(3), position=(0, 0, -1))
    for name in ("top", "side", "bottom", "front"):
        bob.marker(name)
    m.ground.marker("o")
    m.spring_damper("spring", "bob.tpo", "ground.o", stiffness=1.0)
    m.connection_rod("rod", "ground.o", "bb.top")
    m.spherical("ball", "bobtop", "ground.o")
    found = _problems(m)
    assert found == {
        ("spring", "P"): "unknown marker 'bob.tpo'; known markers of body 'bob': top, side, "
                         "bottom, front (did you mean top?)",
        ("rod", "Q"): "unknown body 'bb' in 'bb.top'; known bodies: ground, bob",
        ("ball", "P"): "expected a Marker or a 'body.marker' string, got 'bobtop'"}
    # the default lengths the bad references left undefined are not blamed
    assert ("spring", "free_length") not in found and ("rod", "length") not in found


def test_a_marker_declared_after_its_element_is_named_on_the_default_length():
    m = Model("late")
    bob = m.rigid_body("bob", 1.0, np.eye(3), position=(0, 0, -1))
    m.ground.marker("o")
    m.spring_damper("spring", "bob.top", "ground.o", stiffness=1.0)
    bob.marker("top")
    found = _problems(m)
    assert list(found) == [("spring", "free_length")]
    assert "declared before the element" in found[("spring", "free_length")]
    # with the length given, the same declaration order is valid
    m2 = Model("late_given")
    bob2 = m2.rigid_body("bob", 1.0, np.eye(3), position=(0, 0, -1))
    m2.ground.marker("o")
    m2.spring_damper("spring", "bob.top", "ground.o", stiffness=1.0, free_length=1.0)
    bob2.marker("top")
    assert m2.validate().element("spring").markers[0] is bob2.markers["top"]
