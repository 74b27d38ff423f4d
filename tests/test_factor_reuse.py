"""Factorisations reused over several steps (RuntimeOptions.refactor_every, docs/method.md §4).

Truth: the same method with a factorisation every step, and the method's own error (the
run at h against h / 2). Reusing the step matrix makes the step a W-method (its matrix a
few steps old), still first order: the difference from the every-step run must vanish
with h and stay a small part of the method's own error. The rig is where reuse is hardest: a wheel spinning at 100 rad/s
on a hinge at the end of a swinging arm, so the wheel's body axes turn by 0.1 rad per step
and its bearing carries a large gyroscopic moment. The reused factors are realigned to the
bodies' axes of their pose (the wheel's inertia and joint rows do not change with its
spin, their components in the spinning axes do); without that realignment the same runs
differ at first order and by far more, which the last test shows.
"""
from __future__ import annotations

import numpy as np
import pytest

from modeler.model import Model
from modeler.pipeline import build, simulate
from modeler.runtime import RuntimeOptions, simulate_reference
from modeler.runtime import reference as reference_module
from modeler.runtime.errors import SimulationError
from modeler.symbolic import parameter_vector

SPIN = 100.0        # wheel spin [rad/s]


def spinning_wheel_on_arm() -> Model:
    """An arm (2 kg, 0.5 m along world y) on a hinge about world x at the origin, released
    horizontal under gravity; at its end a wheel (5 kg, axisymmetric about its y axis, the
    arm's direction) on a hinge about y, spinning at SPIN."""
    m = Model("spinning_wheel", gravity=(0.0, 0.0, -9.81))
    arm = m.rigid_body("arm", 2.0, (0.05, 0.01, 0.05), position=(0.0, 0.25, 0.0))
    wheel = m.rigid_body("wheel", 5.0, (0.3, 0.5, 0.3), position=(0.0, 0.5, 0.0),
                         angular_velocity=(0.0, SPIN, 0.0))
    m.revolute("pivot", arm.marker_at("pivot", (0.0, 0.0, 0.0)),
               m.ground.marker("pivot", (0.0, 0.0, 0.0)), axis=(1, 0, 0))
    m.revolute("axle", wheel.marker("axle"), arm.marker_at("axle", (0.0, 0.5, 0.0)),
               axis=(0, 1, 0))
    return m


_BUILT: dict = {}


def built(backend: str = "numpy"):
    if backend not in _BUILT:
        _BUILT[backend] = build(spinning_wheel_on_arm(), backend)
    return _BUILT[backend]


def wheel_run(h: float, every: int, t_end: float = 0.5, **options):
    b = built()
    return simulate_reference(b.kernels, parameter_vector(b.meta),
                              RuntimeOptions(h=h, t_end=t_end, refactor_every=every, **options))


def wheel_centre(h: float, every: int, **options) -> np.ndarray:
    """The wheel centre every 2 ms."""
    res = wheel_run(h, every, **options)
    i = built().meta.x_names.index("wheel.rx")
    return res.x[::max(1, int(round(2e-3 / h))), i:i + 3]


def test_reused_factorisations_stay_first_order_and_close_to_every_step():
    """Wheel centre over 0.5 s: refactoring every third step moves it from the every-step
    run by a few per cent of the method's own error (the run at h against h / 2; measured
    3.4, 4.3, 4.8 % at h = 1, 0.5, 0.25 ms), and that difference vanishes with h (1.75,
    1.19, 0.69 mm): a first-order method still, with a slightly larger error constant."""
    own, reuse = {}, {}
    for h in (1e-3, 5e-4, 2.5e-4):
        every = wheel_centre(h, 1)
        own[h] = np.max(np.abs(every - wheel_centre(h / 2, 1)[:len(every)]))
        reuse[h] = np.max(np.abs(wheel_centre(h, 3) - every))
        print(f"h = {h:g}: method's own error {own[h]:.3e} m, reuse vs every step "
              f"{reuse[h]:.3e} m")
    for h in own:
        assert reuse[h] < 0.1 * own[h], (h, reuse[h], own[h])
    assert reuse[2.5e-4] < reuse[5e-4] < reuse[1e-3]
    assert reuse[2.5e-4] < 0.5 * reuse[1e-3]


def test_c_runtime_reuses_like_the_reference():
    """The C runtime's reuse (and realignment) against the NumPy reference: 0.5 s with the
    factors kept for four steps, every coordinate to 1e-9."""
    c, n = built("c"), built()
    opts = RuntimeOptions(h=1e-3, t_end=0.5, refactor_every=4)
    rc = simulate(c, parameter_vector(c.meta), opts)
    rn = simulate_reference(n.kernels, parameter_vector(n.meta), opts)
    assert rc.backend == "c"
    assert np.max(np.abs(rc.x - rn.x)) <= 1e-9
    assert np.max(np.abs(rc.z - rn.z)) <= 1e-8
    # the residuals a reused projection factor leaves stay far inside the tolerance
    assert rc.position_residual.max() < 1e-10 and rc.velocity_residual.max() < 1e-9


def test_dynamics_f_kernel_is_the_dynamics_kernel_without_k_and_d():
    """What the reusing steps evaluate: M, f, Z, A of the dynamics_f kernel equal the
    dynamics kernel's (C and NumPy kernels, random states, round-off), on the rig and on
    the nodal Camry kernels (the flexible car body's nodal form)."""
    from modeler.loader import load_model
    from modeler.runtime.c.kernels import CKernels

    camry = build(load_model("camry2012", {}), "c", "modal")
    rng = np.random.default_rng(3)
    for b in (built("c"), camry):
        meta = b.meta
        for kernels in (CKernels(b.kernels, b.derivation.kernel_set), build(
                b.derivation.model, "numpy", meta.jacobian).kernels):
            for _ in range(2):
                x = np.array(meta.x0) + rng.uniform(-0.01, 0.01, meta.n_x)
                z = rng.uniform(-1.0, 1.0, meta.n_z)
                u = rng.uniform(-0.01, 0.01, len(meta.u_names))
                args = (0.1, x, z, u, u, parameter_vector(meta))
                full, part = kernels("dynamics", *args), kernels("dynamics_f", *args)
                assert len(part) == 4
                for a, b_ in zip(full[:4], part):
                    scale = max(1.0, float(np.max(np.abs(a), initial=0.0)))
                    assert np.max(np.abs(a - b_), initial=0.0) <= 1e-13 * scale


def test_without_realignment_the_reuse_is_wrong(monkeypatch):
    """The realignment is what makes the reuse right: with it switched off (the factors
    applied in the spinning wheel's axes of an earlier step) the projection no longer
    converges (max |g| 3.1e-8 m at the third step, after its three corrections, stops the
    run at the default tolerance; with the realignment it stays below 1e-10 m), and with the tolerance opened the wheel
    centre leaves the every-step run by more than the method's own error at h = 1 ms."""
    every = wheel_centre(1e-3, 1)
    own = np.max(np.abs(every - wheel_centre(5e-4, 1)[:len(every)]))
    assert wheel_run(1e-3, 3).position_residual.max() < 1e-10
    monkeypatch.setattr(reference_module, "realign", lambda v, *args, **kw: np.array(v))
    with pytest.raises(SimulationError, match="position projection did not converge"):
        wheel_run(1e-3, 3)
    wrong = np.max(np.abs(wheel_centre(1e-3, 3, projection_fail_tol=1.0, velocity_fail_tol=1.0)
                          - every))
    print(f"without realignment: {wrong:.3e} m against the method's own {own:.3e} m")
    assert wrong > own


@pytest.mark.parametrize("options,field", [
    ({"refactor_every": 0}, "refactor_every"),
    ({"refactor_every": 2.5}, "refactor_every"),
    ({"refactor_every": 3, "projection": "newton"}, "projection='simplified'"),
    ({"refactor_every": 3, "velocity_constraint": "linearised"}, "velocity_constraint"),
], ids=["zero", "float", "newton", "linearised"])
def test_refactor_every_is_checked(options, field):
    with pytest.raises(ValueError, match=field):
        RuntimeOptions(**options).check()
