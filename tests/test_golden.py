"""Golden generated files: strict C compilation, regeneration check, byte determinism."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from modeler.codegen import render
from modeler.loader import load_model
from modeler.build import compiler
from modeler.resources import runtime_dir
from modeler.symbolic import derive

REPO_ROOT = Path(__file__).resolve().parents[1]
GENERATED = REPO_ROOT / "generated"
GOLDEN_MODELS = sorted(p.name for p in GENERATED.iterdir() if (p / "c").is_dir())
CLI = (sys.executable, "-c", "import sys; from modeler.cli import main; sys.exit(main(sys.argv[1:]))")
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O0", "-fPIC", "-shared"]


def _strict_compile(model: str, out_dir: Path) -> subprocess.CompletedProcess:
    sources = sorted((GENERATED / model / "c").glob("*.c")) + sorted(runtime_dir().glob("*.c"))
    cmd = [compiler(), *STRICT, "-I", str(GENERATED / model / "c"), "-I", str(runtime_dir()),
           *map(str, sources), "-o", str(out_dir / f"lib{model}.so"), "-lm"]
    return subprocess.run(cmd, capture_output=True, text=True, check=False)


def test_shipped_models_have_golden_c_with_runtime_glue():
    assert {"pendulum", "quarter_car", "chain"} <= set(GOLDEN_MODELS)
    for model in GOLDEN_MODELS:
        names = {p.name for p in (GENERATED / model / "c").iterdir()}
        assert {f"{model}_kernels.c", f"{model}_kernels.h", f"{model}_model.c",
                f"{model}_model.h"} <= names, model


def test_all_golden_c_compiles_strictly_with_the_runtime(tmp_path):
    with ThreadPoolExecutor(max_workers=2) as pool:
        results = dict(zip(GOLDEN_MODELS, pool.map(lambda m: _strict_compile(m, tmp_path),
                                                   GOLDEN_MODELS)))
    failed = {m: r.stdout + r.stderr for m, r in results.items() if r.returncode != 0}
    assert not failed, failed
    for model in GOLDEN_MODELS:
        nm = subprocess.run(["nm", "-D", "--defined-only", str(tmp_path / f"lib{model}.so")],
                            capture_output=True, text=True, check=True).stdout
        for symbol in (f"{model}_model", f"{model}_dynamics", "modeler_simulate",
                       "modeler_step", "modeler_work_size"):
            assert f" {symbol}\n" in nm, (model, symbol)


def test_rendering_is_deterministic_in_process_and_across_hash_seeds(tmp_path):
    kernel_set = derive(load_model("quarter_car")).kernel_set
    first, second = render(kernel_set, "c"), render(kernel_set, "c")
    assert first == second
    golden = {p.name: p.read_text() for p in (GENERATED / "quarter_car" / "c").iterdir()}
    assert first == golden
    for seed in ("0", "12345"):
        env = dict(os.environ, PYTHONHASHSEED=seed)
        run = subprocess.run([*CLI, "generate", "quarter_car",
                              "--backend", "c", "--out", str(tmp_path / seed)],
                             capture_output=True, text=True, env=env, check=True)
        assert run.returncode == 0
        fresh = {p.name: p.read_text() for p in (tmp_path / seed).iterdir()}
        assert fresh == golden, seed


@pytest.fixture(scope="module")
def repo_copy(tmp_path_factory) -> Path:
    """A copy of the parts of the repository that generation needs (never the real one)."""
    root = tmp_path_factory.mktemp("repo")
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for name in ("modeler", "generated"):
        shutil.copytree(REPO_ROOT / name, root / name, ignore=ignore)
    # on PYTHONPATH the copy is a plain source tree: its data folders sit where the wheel
    # installs them (modeler.templates, modeler.models)
    for name in ("models", "templates"):
        shutil.copytree(REPO_ROOT / name, root / "modeler" / name, ignore=ignore)
    for name in ("Makefile", "pyproject.toml"):
        shutil.copy2(REPO_ROOT / name, root / name)
    return root


def _in_copy(root: Path, *argv: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(root))
    return subprocess.run(argv, cwd=root, capture_output=True, text=True, env=env, check=False)


def test_check_fails_on_one_byte_template_change_and_passes_after_update(repo_copy):
    check = (*CLI, "generate", "pendulum", "--backend", "c", "--check")
    where = _in_copy(repo_copy, sys.executable, "-c", "import modeler; print(modeler.__file__)")
    assert where.stdout.strip().startswith(str(repo_copy)), where.stdout
    assert _in_copy(repo_copy, *check).returncode == 0
    template = repo_copy / "modeler" / "templates" / "c" / "model.c.jinja"
    text = template.read_bytes()
    template.write_bytes(text.replace(b"factor storage", b"factor storagE", 1))
    assert template.read_bytes() != text
    failed = _in_copy(repo_copy, *check)
    assert failed.returncode == 1
    assert "factor storagE" in failed.stdout and "+++" in failed.stdout  # unified diff
    assert "make update-golden" in failed.stderr
    # the running venv, its install stamp taken as current (-o): make must never reinstall
    # the copy into it (a pyproject.toml newer than the stamp, e.g. after a checkout, would)
    venv = Path(sys.executable).parent.parent
    update = _in_copy(repo_copy, "make", "-s", "-o", str(venv / ".installed"), "update-golden",
                      "MODELS=pendulum", f"VENV={venv}")
    assert update.returncode == 0, update.stdout + update.stderr
    assert "factor storagE" in (repo_copy / "generated" / "pendulum" / "c"
                               / "pendulum_model.c").read_text()
    assert _in_copy(repo_copy, *check).returncode == 0
