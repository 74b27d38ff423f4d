"""KernelMeta: its dict form round-trips exactly, its counts mean what the Model says."""
from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from modeler.kernel_meta import COUNTS, KernelMeta
from modeler.loader import load_model, load_model_file
from modeler.model import Model
from modeler.pipeline import build
from modeler.runtime import GeneratedNumpyKernels
from modeler.symbolic import derive

GOLDEN = Path(__file__).resolve().parents[1] / "generated"

#: the keys of the dict form, in the order the generated files have always embedded them
KEYS = ["model", "jacobian", "n_x", "n_z", "n_g", "n_u", "n_p", "n_y", "n_elastic", "bodies",
        "quaternions", "omegas", "x_names", "z_names", "x0", "z0", "parameters", "inputs",
        "n_signals", "u_names", "controllers", "u0_controllers", "outputs", "constraints",
        "forces"]


def controlled() -> Model:
    """A signal and two controllers (one output and state, one with two states), so that
    u = [signal, outputs..., states...] has every part."""
    m = Model("ctrl_meta", gravity=(0.0, 0.0, -9.81))
    b = m.rigid_body("mass", 1.0, np.eye(3) * 0.01)
    m.prismatic("guide", b.marker("g"), m.ground.marker_at("g", (0.0, 0.0, 0.0)), axis=(0, 0, 1))
    m.input("offset", lambda t, p: 0.01 * t, unit="m")

    def pi(s, c, p, h):
        err = 0.0 - s.position("mass")[2]
        return {"integ": c.integ + h * err}, {"lift": 40.0 * err + 30.0 * c.integ}

    def filt(s, c, p, h):
        return {"a": 0.5 * c.a + 0.5 * c.b, "b": 0.9 * c.b}, {}

    m.controller("pi", states={"integ": 0.0}, outputs={"lift": 0.25}, law=pi)
    m.controller("filter", states={"a": 1.0, "b": 2.0}, outputs={}, law=filt)
    anchor = m.ground.marker("anchor", (0.0, 0.0, 0.0),
                             displacement=lambda u, p: [0.0, 0.0, u.lift + u.offset])
    m.bushing("spring", b.marker("c"), anchor, stiffness=(0.0, 0.0, 1000.0),
              damping=(0.0, 0.0, 5.0))
    m.output("z", lambda s: s.position("mass")[2], unit="m")
    return m


@pytest.fixture(scope="module", params=["pendulum", "quarter_car", "controlled", "camry2012"])
def derived(request):
    model = controlled() if request.param == "controlled" else load_model(request.param)
    return model, derive(model)


def test_dict_form_round_trips_through_json(derived) -> None:
    _, d = derived
    meta = d.kernel_set.meta
    as_dict = meta.to_dict()
    assert list(as_dict) == KEYS
    text = json.dumps(as_dict)
    back = KernelMeta.from_dict(json.loads(text))
    assert back == meta
    assert json.dumps(back.to_dict()) == text


def test_counts_match_the_model(derived) -> None:
    model, d = derived
    meta, ks = d.kernel_set.meta, d.kernel_set
    signals = len(model.inputs)
    ctrl_out = sum(len(c.outputs) for c in model.controllers.values())
    ctrl_states = sum(len(c.states) for c in model.controllers.values())
    assert meta.n_signals == signals
    assert meta.n_u == len(model.input_names()) == signals + ctrl_out + ctrl_states
    assert (meta.n_controller_outputs, meta.n_controller_states) == (ctrl_out, ctrl_states)
    assert len(meta.u0_controllers) == ctrl_out + ctrl_states
    assert meta.n_p == len(model.parameters) and meta.n_y == len(model.outputs)
    assert meta.n_x == sum(b.n_x for b in model.rigid_bodies)
    assert meta.n_z == sum(b.n_z for b in model.rigid_bodies)
    assert meta.n_g == sum(c.n_equations for c in model.constraints)
    assert meta.n_elastic == sum(int(getattr(b, "nq", 0)) for b in model.rigid_bodies)
    # the kernels' own argument sizes
    dyn = ks.function("dynamics")
    assert [dyn.size1_in(k) for k in range(6)] == [1, meta.n_x, meta.n_z, meta.n_u, meta.n_u,
                                                  meta.n_p]
    assert {k: meta.to_dict()[k] for k in COUNTS} == {k: getattr(meta, k) for k in COUNTS}


def test_controller_part_of_u() -> None:
    meta = derive(controlled()).kernel_set.meta
    assert meta.u_names == ("offset", "lift", "integ", "a", "b")
    assert meta.u0_controllers == (0.25, 0.0, 1.0, 2.0)      # outputs, then states
    assert (meta.n_signals, meta.n_u) == (1, 5)


def test_generated_module_and_artifact_cache_give_the_same_meta(tmp_path) -> None:
    first = build(load_model_file("pendulum"), "numpy", cache=tmp_path)
    second = build(load_model_file("pendulum"), "numpy", cache=tmp_path)
    assert second.artifact_hit and isinstance(second.meta, KernelMeta)
    assert second.meta == first.meta == first.derivation.kernel_set.meta
    assert isinstance(second.kernels, GeneratedNumpyKernels)
    assert second.kernels.meta == first.meta


@pytest.mark.parametrize("path", sorted(GOLDEN.glob("*/numpy/*_kernels.py")),
                         ids=lambda p: p.parent.parent.name)
def test_golden_meta_round_trips(path) -> None:
    """Every shipped model (the Camry too, without deriving it): the embedded META."""
    src = path.read_text()
    start = src.index("META = ")
    stop = src.index("\n}\n", start) + 3
    scope: dict = {}
    exec(src[start:stop], {"_math": math}, scope)
    golden = scope["META"]
    meta = KernelMeta.from_dict(golden)
    assert meta.to_dict() == golden and list(meta.to_dict()) == KEYS
    assert meta.n_u == len(meta.u_names) == meta.n_signals + len(meta.u0_controllers)


def test_a_drifted_count_is_rejected() -> None:
    d = derive(controlled()).kernel_set.meta.to_dict()
    d["n_u"] = d["n_signals"]           # the old "n_u = signals only" reading
    with pytest.raises(ValueError, match=r"n_u = 1, its table gives 5"):
        KernelMeta.from_dict(d)


def test_frozen() -> None:
    meta = derive(load_model("pendulum")).kernel_set.meta
    with pytest.raises(dataclasses.FrozenInstanceError):
        meta.model = "other"
    with pytest.raises(dataclasses.FrozenInstanceError):
        meta.bodies[0].mass = 2.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        meta.parameters[0].default = 0.0
    with pytest.raises(AttributeError):
        meta.n_x = 3                    # a count is a property of the tables
    assert isinstance(meta.bodies, tuple) and isinstance(meta.x0, tuple)
