"""``modeler generate --check`` outside the golden toolchain: the message names the versions
the golden files were made with and what a difference means; inside a checkout and outside
one, generate writes where it should."""
from __future__ import annotations

import shutil
from pathlib import Path

import casadi

from modeler.cli import main

REPO = Path(__file__).resolve().parents[1]


def test_check_names_the_golden_toolchain_when_it_differs(tmp_path, capsys):
    golden = tmp_path / "golden"
    shutil.copytree(REPO / "generated" / "pendulum" / "c", golden)
    for path in golden.iterdir():      # as if made with another CasADi
        path.write_text(path.read_text().replace(f"casadi {casadi.__version__}",
                                                 "casadi 3.5.5"))
    assert main(["generate", "pendulum", "--backend", "c", "--check", "--out",
                 str(golden)]) == 1
    err = capsys.readouterr().err
    assert f"casadi 3.5.5 (now {casadi.__version__})" in err
    assert "constraints.txt" in err and "make update-golden" not in err


def test_check_with_the_golden_toolchain_says_what_changed(tmp_path, capsys):
    golden = tmp_path / "golden"
    shutil.copytree(REPO / "generated" / "pendulum" / "c", golden)
    (golden / "pendulum_model.c").write_text("/* edited */\n")
    assert main(["generate", "pendulum", "--backend", "c", "--check", "--out",
                 str(golden)]) == 1
    err = capsys.readouterr().err
    assert "the model, the templates or modeler changed" in err


def test_generate_outside_a_checkout_writes_into_the_current_directory(tmp_path,
                                                                        monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["generate", "pendulum", "--backend", "numpy"]) == 0
    written = tmp_path / "generated" / "pendulum" / "numpy" / "pendulum_kernels.py"
    assert written.read_bytes() == (REPO / "generated" / "pendulum" / "numpy"
                                    / "pendulum_kernels.py").read_bytes()
