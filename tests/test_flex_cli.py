"""``sid build`` / ``sid info`` through a plain argparse parser (as the main CLI does)."""
from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from modeler.flex import cli
from modeler.flex.fe_beam import assemble, rectangular_section, straight_beam
from modeler.flex.fe_io import write_fe_model
from modeler.flex.sid_io import load_sid


def run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="modeler")
    cli.add_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


@pytest.fixture()
def fe_files(tmp_path):
    sec = rectangular_section(0.02, 0.02, E=210e9, nu=0.3, rho=7850.0)
    nodes, elements = straight_beam(1.0, 12, sec)
    paths = [tmp_path / n for n in ("M.mtx", "K.mtx", "nodes.csv")]
    write_fe_model(assemble(nodes, elements), *paths)
    return paths


def test_build_and_info(fe_files, tmp_path, capsys) -> None:
    m, k, n = map(str, fe_files)
    out = tmp_path / "beam.npz"
    code = run(["sid", "build", "--mass", m, "--stiffness", k, "--nodes", n, "--free",
                "--boundary", "1,13", "--boundary-dofs", "translations", "--inner-modes", "4",
                "--interface", "1,7,13", "--damping", "0.02", "--out", str(out)])
    assert code == 0 and "wrote" in capsys.readouterr().out
    sid = load_sid(out)
    assert sid.nq == 6 + 4 and [nd.id for nd in sid.nodes] == [1, 7, 13]
    assert cli.main(["sid", "info", str(out), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert {"mass", "cog", "n_modes", "frequencies_hz", "interface_nodes",
            "buckens_residual"} <= rep.keys()
    assert rep["mass"] == pytest.approx(7850.0 * 4e-4) and rep["buckens_residual"] < 1e-10
    assert rep["frequencies_hz"] == sorted(rep["frequencies_hz"])
    assert run(["sid", "info", str(out)]) == 0
    assert "Buckens residual" in capsys.readouterr().out


def test_clamped_build(fe_files, tmp_path) -> None:
    m, k, n = map(str, fe_files)
    out = tmp_path / "cb.npz"
    assert run(["sid", "build", "--mass", m, "--stiffness", k, "--nodes", n, "--clamped",
                "--boundary", "1", "--inner-modes", "6", "--interface", "13",
                "--out", str(out)]) == 0
    assert np.allclose(load_sid(out).frame_origin, 0.0)


def test_bad_inputs_exit_2_without_traceback(fe_files, tmp_path, capsys) -> None:
    m, k, n = map(str, fe_files)
    garbage = tmp_path / "garbage.npz"
    garbage.write_text("not a zip")
    cases = [
        ["sid", "info", str(garbage)],
        ["sid", "info", str(tmp_path / "missing.npz")],
        ["sid", "build", "--mass", str(tmp_path / "nope.mtx"), "--stiffness", k, "--nodes", n,
         "--free", "--boundary", "1", "--inner-modes", "2", "--out", str(tmp_path / "x.npz")],
        ["sid", "build", "--mass", m, "--stiffness", k, "--nodes", n, "--free",
         "--boundary", "99", "--inner-modes", "2", "--out", str(tmp_path / "x.npz")],
        ["sid", "build", "--mass", m, "--stiffness", k, "--nodes", n, "--dofs-per-node", "3",
         "--free", "--boundary", "1", "--inner-modes", "2", "--out", str(tmp_path / "x.npz")],
    ]
    for argv in cases:
        assert run(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith("error: ") and "Traceback" not in err, err


def test_bad_node_list_is_an_argparse_error(fe_files, capsys) -> None:
    m, k, n = map(str, fe_files)
    with pytest.raises(SystemExit) as info:
        run(["sid", "build", "--mass", m, "--stiffness", k, "--nodes", n, "--free",
             "--boundary", "1,x", "--inner-modes", "2", "--out", "x.npz"])
    assert info.value.code == 2 and "comma-separated" in capsys.readouterr().err
