"""The 2012 Toyota Camry (issue 5): structure, given data, static equilibrium."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from modeler.cli.info import describe
from modeler.loader import load_model
from modeler.pipeline import build
from modeler.runtime import RuntimeOptions
from modeler.runtime.reference import ReferenceRuntime
from modeler.runtime.statics import static_equilibrium
from modeler.symbolic import parameter_vector

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "models" / "camry2012"))
import model as camry  # noqa: E402
import vehicle_data as vd  # noqa: E402

GIVEN = {  # CAMRY.md body table: mass [kg], CoG [m]
    "car_body": (1006.5, (0.000, 0.000, 0.602)),
    "carrier_fl": (17.32, (1.413, 0.765, 0.297)), "carrier_fr": (17.32, (1.413, -0.765, 0.297)),
    "wheel_fl": (39.04, (1.413, 0.805, 0.297)), "wheel_fr": (39.04, (1.413, -0.805, 0.297)),
    "carrier_rl": (22.94, (-1.377, 0.750, 0.299)), "carrier_rr": (22.94, (-1.377, -0.750, 0.299)),
    "wheel_rl": (28.35, (-1.377, 0.790, 0.299)), "wheel_rr": (28.35, (-1.377, -0.790, 0.299)),
    "engine": (254.63, (1.558, 0.000, 0.460)),
}


@pytest.mark.parametrize("flexible", ["true", "false"])
def test_structure_and_given_data(flexible):
    info = describe(load_model("camry2012", {"flexible": flexible}))
    assert info["n_bodies"] == 10 and info["n_constraints"] == 21
    assert info["n_constraint_equations"] == 41
    assert info["n_elastic"] == (40 if flexible == "true" else 0)
    bodies = {b["name"]: b for b in info["bodies"]}
    assert set(bodies) == set(GIVEN)
    for name, (mass, cog) in GIVEN.items():
        assert bodies[name]["mass"] == pytest.approx(mass, rel=1e-12, abs=0)
        assert np.allclose(bodies[name]["cog"], cog, rtol=0, atol=1e-9)
    kinds = [c["kind"] for c in info["constraints"]]
    assert kinds.count("connection_rod") == 13 and kinds.count("point_on_axis") == 4
    assert kinds.count("revolute") == 4
    # the engine mounts, soft at h = 1 ms, are explicit in the step (docs/camry.md)
    assert [f["name"] for f in info["forces"] if f["explicit"]] == [
        "engine_mount_right", "engine_mount_left", "engine_mount_rear"]


@pytest.mark.parametrize("flexible", ["false", "true"])
def test_static_equilibrium(flexible):
    """Vertical tire forces carry the weight; the car-body CoG sits near z = 0.602 m."""
    built = build(load_model("camry2012", {"flexible": flexible, "maneuver": "straight"}), "numpy")
    meta = built.meta
    rt = ReferenceRuntime(built.kernels, parameter_vector(meta), RuntimeOptions())
    x0, _ = rt.initial_state()
    x, _, res = static_equilibrium(rt, 0.0, x0)
    u, du = rt.inputs(0.0)
    y = built.kernels("outputs", 0.0, x, np.zeros(meta["n_z"]), u, du, rt.p)[0]
    names = [o["name"] for o in meta["outputs"]]
    fz = sum(y[names.index(f"tire_Fz_{c}")] for c in ("fl", "fr", "rl", "rr"))
    weight = sum(m for m, _ in GIVEN.values()) * vd.G
    assert res <= 1e-9
    assert fz == pytest.approx(weight, rel=1e-3)
    body = next(b for b in meta["bodies"] if b["name"] == "car_body")
    assert x[body["x"][0] + 2] == pytest.approx(0.602, abs=2e-3)
    # the preloads were calibrated for equilibrium at the design pose, so the struts sit
    # near their design (free) length and carry about their preload
    for corner in ("fl", "fr", "rl", "rr"):
        force = y[names.index(f"strut_force_{corner}")]
        assert force == pytest.approx(-camry.STRUT_PRELOAD[corner], rel=0.02)
