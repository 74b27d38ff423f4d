"""The anti-roll bar element: its law against the exact two-slider oscillator, its loads
free of net force and moment, its Jacobians in the audit, and its input errors."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from modeler.audit import AuditOptions, audit
from modeler.model import Model, ModelError
from modeler.model.geometry import rotation_about
from modeler.pipeline import build
from modeler.runtime import RuntimeOptions, simulate_reference
from modeler.symbolic import parameter_vector
from modeler.symbolic.element_laws import force_stencil

TRACK = 1.4          # [m] between the sliders
MASS = 2.0           # [kg] each slider


def bar_rig(k: float, v_left: float, v_right: float, free_frame: bool = False,
            axis=(0.0, 0.0, 1.0)) -> Model:
    """Two sliders on vertical prismatic joints a track apart, coupled by an anti-roll bar
    (P on the sliders, Q on the frame) and nothing else; no gravity. The frame is the
    ground or, with ``free_frame``, a free body (tilted, so the bar's axis is not a world
    axis). Outputs: the bar's quantities and the sliders' heights above their joints."""
    m = Model("bar_rig", gravity=(0.0, 0.0, 0.0))
    if free_frame:
        tilt = rotation_about((1.0, 0.0, 0.0), 0.3)
        frame = m.rigid_body("frame", 30.0, (3.0, 1.0, 3.5), orientation=tilt,
                             angular_velocity=(0.4, -0.2, 0.7))
        axis = tilt @ np.asarray(axis)
    else:
        tilt, frame = np.eye(3), m.ground
    ends = {}
    for side, y, v in (("left", TRACK / 2, v_left), ("right", -TRACK / 2, v_right)):
        # the slider 0.2 m above its guide point along the axis (frame coordinates)
        body = m.rigid_body(f"slider_{side}", MASS, (0.01, 0.01, 0.01),
                            position=tilt @ np.array([0.1, y, 0.2]), orientation=tilt,
                            velocity=v * np.asarray(axis))
        P, Q = body.marker("end"), frame.marker(f"guide_{side}", (0.1, y, 0.0))
        m.prismatic(f"guide_{side}", P, Q, axis=axis)
        ends[side] = (P, Q)
    m.anti_roll_bar("bar", ends["left"], ends["right"], stiffness=k, axis=axis)
    for key in ("travel_left", "travel_right", "difference", "force"):
        m.output(key, lambda s, key=key: s.quantity("bar", key))
    return m


def test_the_bar_is_the_exact_two_mass_oscillator_in_the_difference_only():
    """m s_L'' = -k delta, m s_R'' = +k delta: delta = s_L - s_R oscillates at
    w = sqrt(2 k / m), delta(t) = (v_L - v_R) / w sin(w t) from the design pose; the sum
    s_L + s_R moves at the constant speed v_L + v_R (the bar has no stiffness in it)."""
    k, v_left, v_right, h = 100.0, 0.3, -0.1, 1e-4
    w = np.sqrt(2.0 * k / MASS)
    built = build(bar_rig(k, v_left, v_right), "numpy")
    res = simulate_reference(built.kernels, parameter_vector(built.meta),
                             RuntimeOptions(h=h, t_end=1.0))
    names = [o.name for o in built.meta.outputs]
    y = {n: res.y[:, i] for i, n in enumerate(names)}
    s0 = y["travel_left"][0], y["travel_right"][0]
    assert s0[0] == pytest.approx(0.2) and s0[1] == pytest.approx(0.2)   # n . (P - Q) in the design pose
    delta = (v_left - v_right) / w * np.sin(w * res.t)
    err = np.max(np.abs(y["difference"] - delta))
    print(f"bar oscillator: max |delta - truth| = {err:.2e} m of {np.max(np.abs(delta)):.3f}")
    assert err < 1e-2 * np.max(np.abs(delta))      # implicit Euler, w h = 1e-3, 1.6 periods
    np.testing.assert_allclose(y["difference"], y["travel_left"] - y["travel_right"], atol=1e-12)
    np.testing.assert_allclose(y["force"], k * y["difference"], rtol=1e-12, atol=1e-12)
    total = y["travel_left"] + y["travel_right"] - sum(s0)
    np.testing.assert_allclose(total, (v_left + v_right) * res.t, atol=1e-9)


def test_the_loads_have_no_net_force_or_moment():
    """The bar is internal to the vehicle: at arbitrary marker poses its four loads sum to
    zero force and zero moment about the world origin (each reaction sits at its P)."""
    model = bar_rig(50.0, 0.0, 0.0, free_frame=True)
    elem = model.validate().element("bar")
    rng = np.random.default_rng(3)
    Qs = []
    for _ in range(4):
        R, _ = np.linalg.qr(rng.standard_normal((3, 3)))
        Qs.append(np.concatenate([rng.standard_normal(3), R.reshape(-1, order="F")]))
    Qh = [ca.SX.sym(f"Q{j}", 12) for j in range(4)]
    Vh = [ca.SX.sym(f"V{j}", 6) for j in range(4)]
    p_ns = {elem.params["stiffness"].name: 700.0}
    st = force_stencil(elem, Qh, Vh, lambda d: d, 0.0, {}, p_ns, None)
    fn = ca.Function("loads", Qh, st.loads)
    loads = [np.array(L).ravel() for L in fn(*Qs)]
    force = sum(L[0:3] for L in loads)
    moment = sum(np.cross(Q[0:3], L[0:3]) + L[3:6] for Q, L in zip(Qs, loads))
    scale = max(np.abs(L).max() for L in loads)
    assert scale > 1.0
    np.testing.assert_allclose(force, 0.0, atol=1e-12 * scale)
    np.testing.assert_allclose(moment, 0.0, atol=1e-12 * scale)


def test_the_bar_passes_the_jacobian_audit_on_a_free_tilted_frame():
    """AD, central differences and the SymPy derivation of the law agree on the rig with a
    free, spinning frame (the axis turns with it)."""
    result = audit(bar_rig(400.0, 0.2, -0.3, free_frame=True),
                   AuditOptions(t_end=0.05, h=1e-3, n_trajectory=1, n_random=1))
    assert result.passed, result.summary()
    bar = next(e for e in result.elements if e.name == "bar")
    assert bar.sympy == "checked"
    assert {c.reference for c in bar.checks} >= {"ad", "fd", "sympy"}


@pytest.mark.parametrize("kwargs, field, expected", [
    ({"axis": (0.0, 0.0, 0.0)}, "axis", "non-zero 3-vector"),
    ({"left": "slider_left.end"}, "left", "pair (P, Q)"),
    ({"right": ("slider_right.end", "slider_right.end")}, "right.Q", "to itself"),
    ({"stiffness": "stiff"}, "stiffness", "number"),
])
def test_bad_input_names_the_bar_and_the_field(kwargs, field, expected):
    m = Model("bad_bar", gravity=(0.0, 0.0, 0.0))
    for side, y in (("left", 0.7), ("right", -0.7)):
        body = m.rigid_body(f"slider_{side}", 1.0, (0.1, 0.1, 0.1), position=(0.0, y, 0.3))
        body.marker("end")
        m.ground.marker(f"guide_{side}", (0.0, y, 0.0))
    args = {"left": ("slider_left.end", "ground.guide_left"),
            "right": ("slider_right.end", "ground.guide_right"), "stiffness": 10.0}
    args.update(kwargs)
    m.anti_roll_bar("bar", **args)
    with pytest.raises(ModelError) as info:
        m.validate()
    text = str(info.value)
    assert "bar" in text and field in text and expected in text, text
