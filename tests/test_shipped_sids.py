"""The SID files shipped with the beam models (models/cantilever.sid.npz, free_flex.sid.npz)
are their reductions, reproduced by a fresh reduction on this machine to the eigensolver's
round-off."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

from modeler.flex.cms import eigen_clusters
from modeler.flex.fe_beam import assemble, straight_beam
from modeler.flex.sid import ARRAY_FIELDS, validate
from modeler.flex.sid_io import load_sid

MODELS = Path(__file__).resolve().parent.parent / "models"


def _module(name: str):
    spec = importlib.util.spec_from_file_location(f"shipped_{name}", MODELS / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _difference(a, b) -> dict[str, float]:
    """Largest difference of every field relative to its scale (the mean-axis zeros of a free
    body against the scale they would have otherwise)."""
    j = float(np.max(np.abs(a.J0)))
    natural = {"mc0": np.sqrt(a.m * j), "mc1": np.sqrt(a.m), "Ct0": np.sqrt(a.m), "Cr0": np.sqrt(j)}
    out = {"m": abs(a.m - b.m) / a.m}
    for name in ARRAY_FIELDS:
        va, vb = np.asarray(getattr(a, name), float), np.asarray(getattr(b, name), float)
        scale = max(float(np.max(np.abs(va), initial=0.0)), natural.get(name, 0.0), 1e-300)
        out[name] = float(np.max(np.abs(va - vb), initial=0.0)) / scale
    for key in ("origin0", "phi", "psi"):
        va = np.array([getattr(n, key) for n in a.nodes])
        vb = np.array([getattr(n, key) for n in b.nodes])
        out[f"nodes.{key}"] = float(np.max(np.abs(va - vb)) / np.max(np.abs(va)))
    return out


def _roundoff_bound(mod, elements: int, kept: slice) -> float:
    """Eigenvector round-off of the kept FE modes: a backward-stable solver returns the exact
    eigenvectors of a problem perturbed by eps |K~| = eps lam_max, which turns an eigenspace
    by about eps lam_max / gap (gap: to the nearest eigenvalue outside its cluster); SID terms
    are products of two modes (x2) and the static attachment solves add the same again (x2),
    so the bound is 4 eps lam_max / gap, doubled for margin."""
    nodes, beam = straight_beam(mod.LENGTH, elements, mod.SECTION)
    fe = assemble(nodes, beam)
    K, M = fe.K.toarray(), fe.M.toarray()
    if kept.start == 0:                                      # clamped root: node 1 fixed
        K, M = K[6:, 6:], M[6:, 6:]
    lam = sla.eigh(K, M, eigvals_only=True)
    ends = {c.start for c in eigen_clusters(lam[:kept.stop + 1])}
    gaps = [lam[i] - lam[i - 1] for i in ends if max(kept.start, 1) <= i <= kept.stop]
    return 8 * np.finfo(float).eps * lam[-1] / min(gaps)


@pytest.mark.parametrize("name, kept", [("cantilever", slice(0, 12)), ("free_flex", slice(6, 10))])
def test_shipped_sid_is_the_fresh_reduction(name: str, kept: slice) -> None:
    mod = _module(name)
    shipped, fresh = load_sid(mod.SID_FILE), mod.build_sid(**mod.SID_DEFAULTS)
    assert validate(shipped) == []
    assert shipped.name == fresh.name and shipped.metadata == fresh.metadata
    assert [n.id for n in shipped.nodes] == [n.id for n in fresh.nodes]
    bound = _roundoff_bound(mod, mod.SID_DEFAULTS["elements"], kept)
    assert 1e-12 < bound < 1e-7                              # round-off, not a modelling error
    diff = _difference(shipped, fresh)
    assert max(diff.values()) <= bound, {k: f"{v:.2g}" for k, v in diff.items() if v > bound}


@pytest.mark.parametrize("name", ["cantilever", "free_flex"])
def test_model_uses_the_shipped_sid_for_its_defaults_only(name: str) -> None:
    mod = _module(name)
    sid = mod.model().bodies["beam"].sid
    shipped = load_sid(mod.SID_FILE)
    assert all(np.array_equal(getattr(sid, f), getattr(shipped, f)) for f in ARRAY_FIELDS)
    small = {k: (4 if k == "elements" else v) for k, v in mod.SID_DEFAULTS.items()}
    if name == "cantilever":
        small["modes"] = 3
    else:
        small["inner_modes"] = 2
    other = mod.model(**small).bodies["beam"].sid
    assert other.nq != shipped.nq
