"""Generated NumPy kernels of every shipped model equal direct CasADi evaluation of the same
kernel set to 1e-13 relative, on seeded random states, for every kernel and every output."""
from __future__ import annotations

import numpy as np
import pytest

from modeler.loader import load_model
from modeler.pipeline import build
from modeler.runtime import CasadiKernels
from modeler.symbolic import KERNEL_OUTPUTS

TOL = 1e-13
REQUIRED = ("inputs", "dynamics", "constraints", "constraints_jac_x", "outputs", "energy")
MODELS = [("pendulum", {}), ("double_pendulum", {}), ("slider_crank", {}), ("four_bar", {}),
          ("quarter_car", {}), ("chain", {}), ("chain", {"n": "2", "damping": "0"})]


def _states(meta, seed: int, n: int = 5):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        x = np.array(meta.x0) + rng.normal(0.0, 0.05, meta.n_x)
        for k in meta.quaternions:
            x[k:k + 4] /= np.linalg.norm(x[k:k + 4])
        z = rng.normal(0.0, 1.0, meta.n_z)
        u = rng.normal(0.0, 0.02, meta.n_u)
        du = rng.normal(0.0, 0.5, meta.n_u)
        p = np.array([q.default for q in meta.parameters])
        p = p * (1.0 + 0.1 * rng.uniform(-1, 1, p.size))
        yield float(rng.uniform(0.0, 2.0)), x, z, u, du, p


@pytest.fixture(scope="module", params=MODELS, ids=lambda m: m[0] + "".join(
    f"-{k}{v}" for k, v in m[1].items()))
def kernels(request):
    name, args = request.param
    built = build(load_model(name, args), "numpy")
    return built, CasadiKernels(built.derivation.kernel_set)


def test_generated_numpy_equals_casadi(kernels):
    built, reference = kernels
    gen, meta = built.kernels, built.meta
    worst = 0.0
    present = [fn.name() for fn in built.derivation.kernel_set.functions]
    assert set(REQUIRED) <= set(present), present
    for i, state in enumerate(_states(meta, seed=len(meta.x_names) + meta.n_g)):
        for kernel in present:
            outputs = KERNEL_OUTPUTS[kernel]
            got, want = gen(kernel, *state), reference(kernel, *state)
            assert len(got) == len(want) == len(outputs)
            for out, a, b in zip(outputs, got, want):
                b = np.asarray(b, dtype=float).reshape(np.shape(a))
                scale = np.max(np.abs(b), initial=0.0)
                diff = np.max(np.abs(a - b), initial=0.0)
                if scale == 0.0:
                    assert diff == 0.0, f"{kernel}.{out}: expected zeros"
                    continue
                worst = max(worst, diff / scale)
                assert diff <= TOL * scale, (f"{meta.model} state {i}: {kernel}.{out} "
                                             f"rel err {diff / scale:.3g}")
    assert worst <= TOL


def test_generated_module_describes_the_model(kernels):
    built, _ = kernels
    module = built.kernels.module
    meta = built.derivation.kernel_set.meta
    assert module.META["n_x"] == meta.n_x and module.META["n_z"] == meta.n_z
    assert module.META["n_g"] == meta.n_g
    assert [p["name"] for p in module.META["parameters"]] == [p.name for p in
                                                               meta.parameters]
    assert set(REQUIRED) <= set(module.SPARSITY)
    source = (built.directory / f"{meta.model}_kernels.py").read_text()
    assert "do not edit" in source.lower()


def test_kernels_are_cached_on_the_second_build(kernels):
    built, _ = kernels
    again = build(built.derivation.model, "numpy")
    assert again.cached and again.directory == built.directory
