"""Model validation: one ModelError listing every problem, and redundant or inconsistent
constraints at the initial pose reported with the elements involved."""
from __future__ import annotations

import numpy as np
import pytest

from modeler.model import Model, ModelError, box_inertia
from modeler.runtime import CasadiKernels, InitialConditionError, RuntimeOptions, \
    simulate_reference
from modeler.symbolic import derive, parameter_vector


def _bad_model() -> Model:
    """Every kind of problem at once, each on its own element so none hides another."""
    m = Model("bad")
    a = m.rigid_body("a", mass=0.0, inertia=[[1, 0.5, 0], [0, 1, 0], [0, 0, 1]],
                     position=(1, 0, 0))                          # zero mass, asymmetric J
    b = m.rigid_body("b", mass=-2.0, inertia=np.diag([1.0, -1.0, 1.0]),
                     position=(2, 0, 0))                          # negative mass, J not PD
    c = m.rigid_body("c", mass=1.0, inertia=np.eye(3), position=(3, 0, 0))
    m.rigid_body("d", mass=1.0, inertia=np.eye(3), position=(4, 0, 0))
    m.rigid_body("d", mass=1.0, inertia=np.eye(3), position=(5, 0, 0))   # duplicate body
    c.marker("p", (0, 0, 0))
    c.marker("p", (0.1, 0, 0))                                    # duplicate marker
    m.spherical("ball", "nobody.m", c.marker("q"))                # unknown body
    m.spherical("ball2", "c.nomarker", a.marker("q2"))            # unknown marker
    # markers coincide: the default length (design distance) is 0
    m.connection_rod("rod", a.marker("r", (0, 0, 0)), c.marker("r", (-2, 0, 0)))
    m.revolute("hinge", b.marker("h"), m.ground.marker("h", (2, 0, 0)), axis=(0, 0, 0))
    m.point_on_axis("guide", c.marker("s"), m.ground.marker("s", (2, 0, 0)), axis=(0, 0, 0))
    m.spring_damper("hinge", a.marker("s1"), b.marker("s1"), stiffness=1.0)  # duplicate
    m.joint_spring_damper("torsion", "guide", damping=0.1)     # not a revolute joint
    m.joint_spring_damper("torsion2", "hinge", stiffness="stiff")   # not a number
    return m


EXPECTED = [  # (element, field, words in the message)
    ("d", "name", "duplicate body"),
    ("c", "markers.p", "duplicate marker"),
    ("hinge", "name", "duplicate element"),
    ("a", "mass", "positive"),
    ("b", "mass", "positive"),
    ("a", "inertia", "symmetric"),
    ("b", "inertia", "positive definite"),
    ("ball", "P", "unknown body 'nobody' in 'nobody.m'; known bodies: ground, a, b, c, d"),
    ("ball2", "P", "unknown marker 'c.nomarker'; known markers of body 'c': p, q, r, s"),
    ("rod", "length", "zero-length"),
    ("hinge", "axis", "non-zero"),
    ("guide", "axis", "non-zero"),
    ("torsion", "joint", "expected the name of a revolute joint, got 'guide'"),
    ("torsion2", "stiffness", "expected a number"),
]


def test_one_error_lists_every_problem_with_element_and_field():
    with pytest.raises(ModelError) as info:
        _bad_model().validate()
    err = info.value
    found = {(p.element, p.field): p.message for p in err.problems}
    for element, field, words in EXPECTED:
        assert (element, field) in found, f"missing {element}.{field} in:\n{err}"
        assert words in found[(element, field)], found[(element, field)]
        # and the single message names it as element.field
        assert f"{element}.{field}: " in str(err)
    assert len(err.problems) == len(EXPECTED), str(err)
    assert f"({len(EXPECTED)} problems)" in str(err).splitlines()[0]


def test_derive_rejects_an_invalid_model_before_any_derivation():
    with pytest.raises(ModelError) as info:
        derive(_bad_model())
    assert len(info.value.problems) == len(EXPECTED)


def test_duplicate_body_name_keeps_the_first_bodys_own_problems():
    """A duplicate body name must not hide the first body's problems, nor turn its markers
    into 'belongs to another model': the first keeps the name, the second is kept aside."""
    m = Model("dup")
    a = m.rigid_body("a", mass=0.0, inertia=np.eye(3), position=(1, 0, 0))
    m.rigid_body("a", mass=1.0, inertia=np.eye(3), position=(2, 0, 0))
    m.spherical("s", m.ground.marker("o"), a.marker("o"))
    with pytest.raises(ModelError) as info:
        m.validate()
    fields = {(p.element, p.field) for p in info.value.problems}
    assert ("a", "name") in fields
    assert ("a", "mass") in fields, str(info.value)
    assert not any("another model" in p.message for p in info.value.problems), str(info.value)


def test_valid_model_passes_and_markers_resolve_from_strings():
    m = Model("ok")
    b = m.rigid_body("b", 1.0, box_inertia(1.0, (0.2, 0.1, 0.1)), position=(0.1, 0, 0))
    b.marker("o", (-0.1, 0, 0))
    m.ground.marker("o")
    m.revolute("hinge", "ground.o", "b.o", axis=(0, 1, 0))
    resolved = m.validate()
    assert resolved.model is m
    assert resolved.element("hinge").markers[1] is b.markers["o"]
    assert m.element("hinge").markers == ("ground.o", "b.o")    # the declaration as written


# ------------------------------------------------------------------ initial conditions
def _initial_error(model) -> InitialConditionError:
    ks = derive(model).kernel_set
    with pytest.raises(InitialConditionError) as info:
        simulate_reference(CasadiKernels(ks), parameter_vector(ks.meta),
                           RuntimeOptions(h=1e-3, t_end=0.01))
    return info.value


def _planar_four_bar_with_four_revolutes() -> Model:
    """3 moving bodies (18 velocities), 4 x 5 = 20 equations: at least 3 are redundant."""
    m = Model("four_bar_4r")
    pts = {"A": (0, 0, 0), "B": (0, 0, 0.2), "C": (0.4, 0, 0.3), "D": (0.45, 0, 0)}
    bodies = []
    for name, s, e in (("crank", "A", "B"), ("coupler", "B", "C"), ("rocker", "D", "C")):
        p0, p1 = np.array(pts[s]), np.array(pts[e])
        body = m.rigid_body(name, 1.0, box_inertia(1.0, (0.3, 0.02, 0.02)),
                            position=0.5 * (p0 + p1))
        body.marker_at("s", p0)
        body.marker_at("e", p1)
        bodies.append(body)
    crank, coupler, rocker = bodies
    m.revolute("j_a", m.ground.marker("a", pts["A"]), crank.markers["s"], axis=(0, 1, 0))
    m.revolute("j_b", crank.markers["e"], coupler.markers["s"], axis=(0, 1, 0))
    m.revolute("j_c", coupler.markers["e"], rocker.markers["e"], axis=(0, 1, 0))
    m.revolute("j_d", m.ground.marker("d", pts["D"]), rocker.markers["s"], axis=(0, 1, 0))
    return m


def _ball_and_rods(rods: list[tuple[str, float | None]]) -> Model:
    """A bar on a ball joint at the origin, its tip tied to a ground point by rods."""
    m = Model("ball_and_rods")
    b = m.rigid_body("bar", 1.0, np.eye(3) * 0.01, position=(0.5, 0, 0))
    m.spherical("ball", m.ground.marker("o"), b.marker("o", (-0.5, 0, 0)))
    anchor = m.ground.marker("anchor", (0.5, 0, 1.0))
    tip = b.marker("tip", (0.5, 0, 0))
    for name, length in rods:
        m.connection_rod(name, anchor, tip, length=length)
    return m


def test_redundant_planar_loop_names_the_joints():
    err = _initial_error(_planar_four_bar_with_four_revolutes())
    msg = str(err)
    assert "redundant constraints" in msg
    assert "rank(G) = 17 < 20" in msg   # 18 velocities - 1 DOF = 17 independent equations
    for joint in ("j_a", "j_b", "j_c", "j_d"):
        assert f"{joint} (revolute)" in msg
    assert err.t == 0.0 and err.step == 0


def test_two_identical_rods_are_redundant_and_both_named():
    msg = str(_initial_error(_ball_and_rods([("rod1", None), ("rod2", None)])))
    assert "redundant constraints" in msg and "rank(G) = 4 < 5" in msg
    assert "rod1 (connection_rod)" in msg and "rod2 (connection_rod)" in msg
    assert "ball" not in msg.split("dependent equations in", 1)[1]


def test_rod_that_cannot_be_met_is_inconsistent_and_named():
    # |anchor - ball| = 1.118 m and the tip is 1 m from the ball, so only rod lengths in
    # 0.118 .. 2.118 m can be met; 3 m cannot
    msg = str(_initial_error(_ball_and_rods([("rod", 3.0)])))
    assert "inconsistent constraints" in msg and "no assembly found" in msg
    assert "rod (connection_rod)" in msg


def test_consistent_rod_of_a_new_length_is_assembled():
    """The same rod with a reachable length: Newton finds the pose, |g| at round-off."""
    ks = derive(_ball_and_rods([("rod", 0.8)])).kernel_set
    res = simulate_reference(CasadiKernels(ks), parameter_vector(ks.meta),
                             RuntimeOptions(h=1e-3, t_end=0.01))
    x = res.x[0]
    r, p = x[0:3], x[3:7]
    e0, e = p[0], p[1:]
    A = (2 * e0 * e0 - 1) * np.eye(3) + 2 * (np.outer(e, e) + e0 * np.array(
        [[0, -e[2], e[1]], [e[2], 0, -e[0]], [-e[1], e[0], 0]]))
    tip = r + A @ np.array([0.5, 0, 0])
    ball = r + A @ np.array([-0.5, 0, 0])
    assert np.linalg.norm(ball) < 1e-12
    assert abs(np.linalg.norm(tip - np.array([0.5, 0, 1.0])) - 0.8) < 1e-12
