"""The Camry driving its manoeuvres in the C runtime (issue 5).

One compiled library per variant serves every manoeuvre (the parameter maneuver_id selects
it). The C runtime is checked against the NumPy reference algorithm on the flexible DLC;
the generated NumPy kernels are checked against the C kernels along that run, which
together make the C and NumPy runtimes agree (a full NumPy-kernel run of the flexible Camry
takes minutes per simulated second)."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from modeler.loader import load_model
from modeler.pipeline import build, simulate
from modeler.runtime import RuntimeOptions, simulate_reference
from modeler.runtime.c.kernels import CKernels
from modeler.symbolic import parameter_vector

CAMRY = Path(__file__).resolve().parent.parent / "models" / "camry2012"
sys.path.insert(0, str(CAMRY))
import maneuvers as mv  # noqa: E402
import model as camry  # noqa: E402
import report  # noqa: E402

pytestmark = pytest.mark.xdist_group("camry")
VARIANTS = {"flexible": ("true", "full"), "rigid": ("false", "full"),
            "simplified": ("true", "simplified"), "modal": ("true", "modal")}
_BUILT: dict = {}


def built(variant: str):
    if variant not in _BUILT:
        flexible, jacobian = VARIANTS[variant]
        _BUILT[variant] = build(load_model("camry2012", {"flexible": flexible}), "c", jacobian)
    return _BUILT[variant]


def run(variant: str, maneuver: str, t_end: float | None = None):
    b = built(variant)
    params = parameter_vector(b.meta, {"maneuver_id": camry.MANEUVER_IDS[maneuver]})
    t_end = t_end or mv.MANEUVERS[maneuver].duration
    res = simulate(b, params, RuntimeOptions(h=1e-3, t_end=t_end, static_start=True))
    return res, report.summarize(res, maneuver)


@pytest.mark.parametrize("variant", ["rigid", "flexible", "modal"])
def test_maneuvers(variant):
    _, straight = run(variant, "straight")
    assert straight["speed_error_kmh"] < 0.5
    _, dlc = run(variant, "dlc")
    assert dlc["cones_hit"] == 0 and dlc["passed"], dlc
    _, step = run(variant, "step_steer")
    # a passenger car at 80 km/h: yaw-rate gain 0.1-0.4 1/s per rad of steering-wheel
    # angle, ISO 7401 response time 0.08-0.4 s, steady lateral acceleration ~4 m/s^2
    assert 0.1 < step["yaw_rate_gain"] < 0.4, step
    assert 0.08 < step["yaw_rate_response_time_s"] < 0.4, step
    assert 3.5 < step["steady_lateral_acceleration"] < 4.5, step
    print(variant, straight, dlc, step)


def test_flexible_rigid_simplified_and_modal_on_the_dlc():
    """All four variants are stable at h = 1 ms on the DLC and pass it. The rigid car body is
    a different model: a torsionally stiff body (26 Hz) changes the handling a little but
    measurably (strut forces). The simplified and modal Jacobians are the same model
    integrated by W-methods: their difference from the full Jacobian must be far smaller
    than that modelling difference."""
    runs = {v: run(v, "dlc") for v in VARIANTS}
    for v, (res, fig) in runs.items():
        assert res.ok and fig["passed"], (v, fig)
    flex = runs["flexible"][0]
    diff = {}
    for other in ("rigid", "simplified", "modal"):
        res = runs[other][0]
        n = min(len(res.t), len(flex.t))
        dy = np.max(np.abs(res.column("car_body.ry")[:n] - flex.column("car_body.ry")[:n]))
        droll = np.max(np.abs(res.column("roll")[:n] - flex.column("roll")[:n]))
        dstrut = max(np.max(np.abs(res.column(f"strut_force_{c}")[:n]
                                   - flex.column(f"strut_force_{c}")[:n]))
                     for c in camry.CORNERS)
        diff[other] = (dy, droll, dstrut)
        print(f"flexible vs {other}: max |dy| {dy * 1e3:.3f} mm, max |droll| "
              f"{np.degrees(droll):.4f} deg, max |dstrut| {dstrut:.1f} N")
    dy, droll, dstrut = diff["rigid"]
    assert dstrut > 1.0                       # the flexible body does change the struts
    assert dy < 0.01 * mv.DLC_OFFSET          # ... but not the path: < 1 % of the lane offset
    for jac in ("simplified", "modal"):
        assert all(d < 0.25 * r for d, r in zip(diff[jac], diff["rigid"])), (jac, diff)


@pytest.mark.parametrize("variant", ["flexible", "modal"])
def test_c_runtime_equals_reference_on_flexible_dlc(variant):
    """First second of the flexible DLC (full and the default modal Jacobian): the C runtime
    against the NumPy reference algorithm evaluating the same kernels, positions to 1e-6 m;
    NumPy kernels equal C kernels along the run to 1e-12."""
    b = built(variant)
    params = parameter_vector(b.meta, {"maneuver_id": camry.MANEUVER_IDS["dlc"]})
    opts = RuntimeOptions(h=1e-3, t_end=1.0, static_start=True)
    c_res = simulate(b, params, opts)
    ck = CKernels(b.kernels, b.derivation.kernel_set)
    ref = simulate_reference(ck, params, opts)
    assert np.max(np.abs(c_res.x[:, :3] - ref.x[:, :3])) <= 1e-6
    for body in b.meta["bodies"]:
        i = body["x"][0]
        assert np.max(np.abs(c_res.x[:, i:i + 3] - ref.x[:, i:i + 3])) <= 1e-6, body["name"]
    numpy_built = build(load_model("camry2012", {"flexible": "true"}), "numpy",
                        VARIANTS[variant][1])
    pv = params
    for k in (0, len(ref.t) // 2, len(ref.t) - 1):
        x, z = ref.x[k], ref.z[k]
        u = np.zeros(b.meta["n_u"])
        for name in ("dynamics", "constraints"):
            a = ck(name, ref.t[k], x, z, u, u, pv)
            n = numpy_built.kernels(name, ref.t[k], x, z, u, u, pv)
            for got, want in zip(n, a):
                scale = max(1.0, float(np.max(np.abs(want))))
                assert np.max(np.abs(got - want)) <= 1e-12 * scale, name
