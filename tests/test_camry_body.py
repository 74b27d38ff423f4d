"""The Camry car body FE model and its committed SID (models/camry2012/body_fe.py)."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

CAMRY_DIR = Path(__file__).resolve().parent.parent / "models" / "camry2012"
sys.path.insert(0, str(CAMRY_DIR))

import body_fe  # noqa: E402
import reduce_body  # noqa: E402
from modeler.flex import cli as flex_cli  # noqa: E402
from modeler.flex.cms import lowest_modes  # noqa: E402
from modeler.flex.fe_io import read_fe_model  # noqa: E402
from modeler.flex.report import buckens_residual, elastic_frequencies_hz  # noqa: E402
from modeler.flex.sid import validate  # noqa: E402
from modeler.flex.sid_io import load_sid  # noqa: E402

# The vehicle's hard points (left side; right side mirrors y; models/camry2012/README.md),
# written out independently here.
CAMRY_POINTS = {
    "dome_fl": (1.412, 0.594, 0.766), "lower_rod1_fl": (1.684, 0.400, 0.237),
    "lower_rod2_fl": (1.370, 0.428, 0.171), "tie_rod_fl": (1.213, 0.255, 0.247),
    "dome_rl": (-1.397, 0.600, 0.839), "lateral_link1_rl": (-1.307, 0.175, 0.219),
    "lateral_link2_rl": (-1.487, 0.200, 0.229), "strut_rod_rl": (-0.897, 0.640, 0.289),
}
CAMRY_POINTS.update({k[:-1] + "r": (x, -y, z) for k, (x, y, z) in list(CAMRY_POINTS.items())})
CAMRY_POINTS.update({"engine_mount_right": (1.60, -0.42, 0.62),
                     "engine_mount_left": (1.55, 0.45, 0.58),
                     "engine_mount_rear": (1.30, 0.00, 0.30), "torque_rod": (1.15, -0.05, 0.28)})


@pytest.fixture(scope="module")
def body() -> body_fe.BodyFE:
    return body_fe.build_body_fe()


@pytest.fixture(scope="module")
def fresh_sid(body):
    return body_fe.reduce_body(body)


@pytest.fixture(scope="module")
def committed_sid():
    return load_sid(body_fe.SID_FILE)


@pytest.fixture(scope="module")
def sid_roundoff(body) -> float:
    """Bound on an SID reproduction's difference (relative to each field's scale) from round-off
    alone: the eigensolver and the FE assembly are backward stable, so the computed modes are
    exact for (K, M) perturbed by about eps |K| and eps |M|, which turns a mode by about
    eps (|K| / |M|) / gap (gap: to the nearest other eigenvalue); SID fields are products of
    two modes (x2), the static attachment solves and the FE assembly add as much again (x2 x2),
    and a margin (x2): 16 eps (|K| / |M|) / min gap, 4.6e-9 here (BLAS kernels measured up to
    1.5e-9; any modelling change is orders of magnitude above)."""
    fe = body.fe
    lam, _ = lowest_modes(fe.K, fe.M, 6 + body_fe.N_INNER + 1)
    gap = float(np.min(np.diff(lam[5:])))               # elastic modes and the next one
    bound = 16 * np.finfo(float).eps * abs(fe.K).max() / abs(fe.M).max() / gap
    assert 1e-12 < bound < 1e-8
    return bound


def test_mass_and_cog_exact(body) -> None:
    m, cog, inertia = body_fe.mass_properties()
    assert m == pytest.approx(1006.5, rel=1e-9, abs=0)
    assert np.max(np.abs(cog - np.array([0.0, 0.0, 0.602]))) <= 1e-9
    assert body.structural_mass + sum(body.nsm.values()) == pytest.approx(1006.5, rel=1e-12)
    assert min(body.nsm.values()) >= 0


def test_inertia_about_cog(body, fresh_sid) -> None:
    J = body_fe.car_body_inertia()
    assert np.array_equal(J, J.T) and np.all(np.linalg.eigvalsh(J) > 0)
    assert np.allclose(J, fresh_sid.J0, rtol=0, atol=1e-9 * np.max(J))   # SID origin = CoG
    ixx, iyy, izz = np.diag(J)
    assert ixx < iyy < izz and iyy + ixx > izz                           # a long, low body


def test_interface_nodes_at_camry_points(body) -> None:
    ids = body_fe.interface_node_ids()
    assert set(ids) == set(CAMRY_POINTS) and len(set(ids.values())) == 20
    nodes = body.fe.nodes
    for name, p in CAMRY_POINTS.items():
        assert np.array_equal(nodes.xyz[nodes.rows([ids[name]])[0]], p), name
    domes = ("dome_fl", "dome_fr", "dome_rl", "dome_rr")
    assert body_fe.boundary_node_ids() == [ids[n] for n in domes]


def test_interface_nodes_are_connected_stiffly(body) -> None:
    """A unit force at any interface node deflects it by less than 1 mm/kN relative to the
    body (inertia-relief static response); the domes far less than the strut springs."""
    sid = body_fe.reduce_body(body)
    for node in sid.nodes:
        flex = node.phi @ np.linalg.solve(sid.Ke, node.phi.T)    # [m/N], elastic part
        assert np.max(np.linalg.eigvalsh((flex + flex.T) / 2)) < 1e-6, node.id


def test_first_torsion_and_bending_in_range(body) -> None:
    modes = body_fe.classify_modes(10, body)
    torsion = body_fe.first_mode("torsion", modes)
    bending = body_fe.first_mode("vertical bending", modes)
    assert 22.0 <= torsion.freq_hz <= 30.0 and torsion.symmetric < 0.05 and torsion.nodes == 1
    assert 25.0 <= bending.freq_hz <= 35.0 and bending.symmetric > 0.95 and bending.nodes == 2
    assert modes[0].kind == "torsion"                       # no local mode below it


def test_committed_sid_equals_fresh_reduction(fresh_sid, committed_sid, sid_roundoff) -> None:
    assert validate(committed_sid) == []
    diff = reduce_body.sid_difference(committed_sid, fresh_sid)
    assert max(diff.values()) <= sid_roundoff, {k: v for k, v in diff.items() if v > sid_roundoff}
    assert committed_sid.name == "car_body" and committed_sid.metadata == fresh_sid.metadata


def test_sid_basis_and_frame(committed_sid, body) -> None:
    sid = committed_sid
    assert sid.nq == 40 and sid.metadata["boundary_dofs"] == "translations"
    assert sid.metadata["n_inner"] == 28 and sid.metadata["mode"] == "free"
    assert buckens_residual(sid) <= 1e-10
    assert np.allclose(sid.frame_origin, [0.0, 0.0, 0.602], rtol=0, atol=1e-12)
    assert np.max(np.abs(sid.mc0)) <= 1e-9 * sid.m
    # interface positions are relative to the frame origin (the CoG), axes = vehicle axes
    ids = body_fe.interface_node_ids()
    assert [n.id for n in sid.nodes] == list(ids.values())
    for name, p in CAMRY_POINTS.items():
        assert np.allclose(sid.node(ids[name]).origin0, np.subtract(p, sid.frame_origin),
                           rtol=0, atol=1e-12)
    # modal damping 2.5 %, and the elastic frequencies include the FE modes exactly
    omega = np.sqrt(np.diag(sid.Ke))
    assert np.allclose(np.diag(sid.De), 2 * 0.025 * omega, rtol=1e-12)
    fe_modes = [m.freq_hz for m in body_fe.classify_modes(10, body)]
    assert np.allclose(elastic_frequencies_hz(sid)[:10], fe_modes, rtol=1e-8)


def test_fe_files_match_model_and_cli_reproduces_sid(body, committed_sid, sid_roundoff,
                                                     tmp_path) -> None:
    fe = read_fe_model(*(body_fe.FE_DIR / f for f in reduce_body.FE_FILES))
    assert np.array_equal(fe.nodes.ids, body.fe.nodes.ids)
    assert np.array_equal(fe.nodes.xyz, body.fe.nodes.xyz)
    for a, b in ((fe.M, body.fe.M), (fe.K, body.fe.K)):
        assert abs(a - b).max() <= 1e-15 * abs(b).max()
    out = tmp_path / "cli.sid.npz"
    argv = reduce_body.cli_command(str(out)).split()[1:]             # drop .venv/bin/modeler
    argv = [str(CAMRY_DIR.parent.parent / a) if a.startswith("models/") else a for a in argv]
    assert flex_cli.main(argv) == 0
    diff = reduce_body.sid_difference(committed_sid, load_sid(out))
    assert max(diff.values()) <= sid_roundoff
