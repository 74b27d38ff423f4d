"""The C runtime's ABI check: the binding refuses a library whose structs or version differ
from its ctypes declarations, with a message naming the struct, both sizes and the fix."""
from __future__ import annotations

import ctypes
import ctypes.util
import re
from pathlib import Path

import pytest

from modeler.build.library import compile_shared
from modeler.loader import load_model
from modeler.pipeline import build
from modeler.resources import runtime_dir
from modeler.runtime.c import binding
from modeler.runtime.c.binding import AbiMismatchError, CModel, check_abi


@pytest.fixture(scope="module")
def pendulum():
    return build(load_model("pendulum"), "c")


def _runtime_library(tmp_path: Path, edit=None) -> ctypes.CDLL:
    """The shared runtime alone (no model) as a library, its header changed by ``edit``."""
    sources = {p.name: p.read_text() for p in runtime_dir().iterdir() if p.suffix in (".c", ".h")}
    if edit is not None:
        sources["modeler_runtime.h"] = edit(sources["modeler_runtime.h"])
    for name, text in sources.items():
        (tmp_path / name).write_text(text)
    lib = compile_shared([tmp_path / n for n in sorted(sources) if n.endswith(".c")],
                         tmp_path / "libruntime_variant.so",
                         flags=("-std=c99", "-fPIC", "-O0", "-shared"))
    return ctypes.CDLL(str(lib))


def test_the_library_reports_the_sizes_of_the_ctypes_declarations(pendulum):
    lib = pendulum.kernels.lib
    assert lib.modeler_abi_version() == binding.ABI_VERSION
    lib.modeler_sizeof.restype = ctypes.c_size_t
    for which, (name, struct) in enumerate(binding.abi_structs()):
        assert lib.modeler_sizeof(which) == ctypes.sizeof(struct), name
    assert lib.modeler_sizeof(len(binding.abi_structs())) == 0   # unknown: 0, no crash
    check_abi(lib, pendulum.library)


def test_a_struct_with_one_more_field_in_c_is_refused_by_name(tmp_path):
    def extra_field(header: str) -> str:
        anchor = "    double rho_inf;"
        assert anchor in header
        return header.replace(anchor, anchor + "\n    int extra;", 1)

    lib = _runtime_library(tmp_path, extra_field)
    with pytest.raises(AbiMismatchError) as err:
        check_abi(lib, "libvariant.so")
    text = str(err.value)
    c_size, py_size = ctypes.sizeof(binding.Options) + 8, ctypes.sizeof(binding.Options)
    assert "modeler_options" in text and "Options" in text
    assert f"{c_size} bytes in the library" in text and f"{py_size} bytes" in text
    assert "rebuild" in text and "MODELER_CACHE" in text and "ABI version" in text


def test_a_ctypes_declaration_with_one_more_field_fails_loading(pendulum, monkeypatch):
    class Status(ctypes.Structure):
        _fields_ = binding.Status._fields_ + [("extra", ctypes.c_double)]

    monkeypatch.setattr(binding, "Status", Status)
    c_size = ctypes.sizeof(Status) - 8
    with pytest.raises(AbiMismatchError, match=rf"struct modeler_status: {c_size} bytes in the "
                       rf"library, {ctypes.sizeof(Status)} bytes in the ctypes declaration"):
        CModel(pendulum.library, pendulum.meta)


def test_another_abi_version_fails_loading(pendulum, monkeypatch):
    monkeypatch.setattr(binding, "ABI_VERSION", binding.ABI_VERSION + 1)
    with pytest.raises(AbiMismatchError, match=rf"ABI version {binding.ABI_VERSION - 1}, "
                       rf"the binding expects {binding.ABI_VERSION}.*rebuild"):
        CModel(pendulum.library, pendulum.meta)


def test_a_library_without_the_abi_functions_is_refused():
    libm = ctypes.CDLL(ctypes.util.find_library("m"))
    with pytest.raises(AbiMismatchError, match="no modeler_abi_version.*rebuild"):
        check_abi(libm, "libm")


def _struct_fields(header: str, struct: str) -> list[str]:
    """Field names of ``typedef struct <struct> { ... } <struct>;`` in a C header."""
    body = re.search(rf"typedef struct {struct} \{{(.*?)\}} {struct};", header, re.S).group(1)
    body = re.sub(r"/\*.*?\*/", "", body, flags=re.S)
    names = []
    for decl in body.split(";"):
        decl = decl.strip()
        if decl:   # "const int* a", "double *x, *z", "int n_x, n_z", "void (*f)(...)"
            fn = re.match(r".*?\(\s*\*\s*(\w+)\s*\)", decl)
            names += [fn.group(1)] if fn else [re.findall(r"\w+", d)[-1] for d in decl.split(",")]
    return names


def test_the_glue_names_every_field_of_the_runtime_structs(tmp_path):
    """Designated initialisers leave an unnamed field zero: the glue must name them all."""
    from modeler.cli import main
    header = (runtime_dir() / "modeler_runtime.h").read_text()
    assert main(["generate", "pendulum", "--backend", "c", "--out", str(tmp_path)]) == 0
    glue = (tmp_path / "pendulum_model.c").read_text()
    blocks = {"modeler_plan": re.search(r"modeler_plan pendulum_plan = \{(.*?)\n\};", glue, re.S),
              "modeler_model": re.search(r"modeler_model pendulum_model_data = \{(.*?)\n\};",
                                         glue, re.S)}
    named = {k: re.findall(r"\.(\w+) =", v.group(1)) for k, v in blocks.items()}
    plan = named["modeler_plan"]
    expected = _struct_fields(header, "modeler_plan")
    nested = {"step": "modeler_factor_plan", "proj": "modeler_factor_plan",
              "ksz": "modeler_products", "csz": "modeler_products", "g_rows": "modeler_rows",
              "k_rows": "modeler_rows", "c_rows": "modeler_rows", "z_rows": "modeler_rows"}
    assert [f for f in plan if f in expected] == expected
    inner = [f for f in plan if f not in expected]
    want_inner = [g for f in expected if f in nested for g in _struct_fields(header, nested[f])]
    assert inner == want_inner
    assert named["modeler_model"] == _struct_fields(header, "modeler_model")
