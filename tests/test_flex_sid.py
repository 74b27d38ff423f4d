"""SID validation and the NPZ file format: round trip, and corrupt files rejected clearly."""
from __future__ import annotations

import dataclasses
import json
import pickle

import numpy as np
import pytest

from modeler.flex.cms import sid_from_fe
from modeler.flex.fe_beam import assemble, rectangular_section, straight_beam
from modeler.flex.sid import SID, SIDError
from modeler.flex.sid_io import FORMAT_VERSION, load_sid, save_sid


@pytest.fixture(scope="module")
def sid() -> SID:
    sec = rectangular_section(0.03, 0.02, E=70e9, nu=0.33, rho=2700.0)
    nodes, elements = straight_beam(0.8, 10, sec, start=(0.0, 0.1, 0.2))
    fe = assemble(nodes, elements)
    return sid_from_fe(fe.M, fe.K, nodes, mode="free", boundary_nodes=[1, 11], n_inner=4,
                       interface_nodes=[1, 6, 11], damping=0.03, name="bar")


def arrays_of(path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as npz:
        return {k: npz[k] for k in npz.files}


def rewrite(path, **changes) -> None:
    data = arrays_of(path)
    data.update(changes)
    for key in [k for k, v in changes.items() if v is None]:
        del data[key]
    with open(path, "wb") as fh:
        np.savez(fh, **data)


def test_round_trip_is_exact(sid: SID, tmp_path) -> None:
    path = tmp_path / "bar.npz"
    save_sid(sid, path)
    back = load_sid(path)
    for f in dataclasses.fields(SID):
        a, b = getattr(sid, f.name), getattr(back, f.name)
        if isinstance(a, np.ndarray):
            assert a.dtype == b.dtype and np.array_equal(a, b), f.name
    assert (back.name, back.m, back.metadata) == (sid.name, sid.m, sid.metadata)
    assert [n.id for n in back.nodes] == [1, 6, 11]
    for n0, n1 in zip(sid.nodes, back.nodes):
        for attr in ("origin0", "phi", "psi", "AP0"):
            assert np.array_equal(getattr(n0, attr), getattr(n1, attr))
    assert int(arrays_of(path)["format_version"]) == FORMAT_VERSION


def test_sid_is_immutable(sid: SID) -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        sid.m = 1.0
    with pytest.raises(ValueError):
        sid.Ke[0, 0] = 1.0


def test_construction_lists_every_problem(sid: SID) -> None:
    bad_ke = np.array(sid.Ke)
    bad_ke[0, 1] += 1e-3 * abs(bad_ke).max()
    bad_j0 = np.array(sid.J0)
    bad_j0[1, 1] = np.nan
    with pytest.raises(SIDError) as info:
        dataclasses.replace(sid, Ke=bad_ke, J0=bad_j0, Oe0=np.zeros((sid.nq, 5)), m=-1.0)
    fields = [p[0] for p in info.value.problems]
    assert fields == ["m", "J0", "Oe0", "Ke"]
    msg = str(info.value)
    assert "4 problem(s)" in msg and "shape (" in msg and "symmetric" in msg and "NaN" in msg


def test_indefinite_matrices_rejected(sid: SID) -> None:
    with pytest.raises(SIDError, match="Me: expected symmetric positive definite"):
        dataclasses.replace(sid, Me=-np.eye(sid.nq))
    with pytest.raises(SIDError, match="Ke: expected symmetric positive semidefinite"):
        dataclasses.replace(sid, Ke=-np.array(sid.Ke))
    with pytest.raises(SIDError, match="Ct0 == mc1"):
        dataclasses.replace(sid, Ct0=np.array(sid.Ct0) + 1.0)


@pytest.mark.parametrize("change, field, text", [
    (dict(Ke=np.eye(3)), "Ke", "shape"),
    (dict(De=np.zeros((4, 4, 1))), "De", "shape"),
    (dict(mc0=np.array([0.0, np.nan, 0.0])), "mc0", "NaN"),
    (dict(format_version=np.array(7)), "format_version", "unsupported SID format version"),
    (dict(format_version=None), "format_version", "not an SID file"),
    (dict(Gr=None), "Gr", "missing"),
    (dict(extra=np.zeros(2)), "extra", "unknown field"),
    (dict(metadata=np.array("{not json")), "metadata", "valid JSON"),
    (dict(node_phi=np.zeros((2, 3, 4))), "node_phi", "one entry per node"),
])
def test_corrupt_files_rejected(sid: SID, tmp_path, change, field, text) -> None:
    path = tmp_path / "bad.npz"
    save_sid(sid, path)
    rewrite(path, **change)
    with pytest.raises(SIDError) as info:
        load_sid(path)
    assert field in [p[0] for p in info.value.problems]
    assert text in str(info.value) and str(path) in str(info.value)


def test_non_symmetric_stiffness_file(sid: SID, tmp_path) -> None:
    path = tmp_path / "bad.npz"
    save_sid(sid, path)
    ke = arrays_of(path)["Ke"]
    ke[0, 2] += 1e-3 * abs(ke).max()
    rewrite(path, Ke=ke)
    with pytest.raises(SIDError, match=r"Ke: expected a symmetric matrix, got relative asymmetry"):
        load_sid(path)


def test_pickles_refused(sid: SID, tmp_path) -> None:
    path = tmp_path / "obj.npz"
    save_sid(sid, path)
    data = arrays_of(path)
    data["Ke"] = np.array([{"evil": 1}], dtype=object)
    with open(path, "wb") as fh:
        np.savez(fh, **data)
    with pytest.raises(SIDError, match="pickled object arrays"):
        load_sid(path)
    raw = tmp_path / "raw.npz"
    raw.write_bytes(pickle.dumps({"Ke": np.eye(2)}))
    with pytest.raises(SIDError, match=r"pickled data \(refused\)"):
        load_sid(raw)


def test_not_an_sid(tmp_path) -> None:
    npy = tmp_path / "one.npy"
    np.save(npy, np.eye(2))
    with pytest.raises(SIDError, match="single .npy"):
        load_sid(npy)
    with pytest.raises(SIDError, match="readable file"):
        load_sid(tmp_path / "missing.npz")
    text = tmp_path / "text.npz"
    text.write_text("hello")
    with pytest.raises(SIDError, match="neither a zip archive"):
        load_sid(text)
    other = tmp_path / "other.npz"
    np.savez(other, format_version=np.array(FORMAT_VERSION),
             metadata=np.array(json.dumps({"format": "something-else"})))
    with pytest.raises(SIDError, match="metadata.format"):
        load_sid(other)
