"""Code generation: NumPy and C kernels against CasADi, sparsity, determinism, golden check."""
from __future__ import annotations

import ctypes
import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from modeler.codegen import CodegenError, check, generate, render
from modeler.runtime.kernels import load_numpy_kernels
from modeler.codegen.backends import c as c_backend
from modeler.codegen.backends import numpy as numpy_backend
from modeler.build import CompileError, compile_shared
from modeler.codegen.ir import OPS, lower
from modeler.kernel_meta import KernelMeta, ParameterMeta
from modeler.symbolic.kernelset import KERNEL_ARGS, KernelSet

MODEL = "demo"
SIZES = {"t": 1, "x": 4, "z": 3, "u": 0, "du": 0, "p": 2}
# the unit's quotes and backslash check the embedded META's string escaping
META = KernelMeta(
    model=MODEL, jacobian="full", bodies=(), quaternions=(), omegas=(),
    x_names=("a", "b", "c", "d"), z_names=("e", "f", "g"), x0=(0.0,) * 4, z0=(0.0,) * 3,
    parameters=(ParameterMeta("m", 1.5, 'quotes " and \\ backslash'),
                ParameterMeta("k", float("inf"))),
    inputs=(), u_names=(), controllers=(), u0_controllers=(), outputs=(), constraints=(),
    forces=())
SAMPLES = 25


def _symbols() -> list[ca.SX]:
    return [ca.SX.sym(name, SIZES[name]) for name in KERNEL_ARGS]


def _function(name: str, args: list[ca.SX], outputs: dict[str, ca.SX]) -> ca.Function:
    return ca.Function(name, args, list(outputs.values()), list(KERNEL_ARGS), list(outputs))


def _ops_kernel() -> ca.Function:
    """Every op CasADi SX emits for ordinary math, on arguments inside each op's domain."""
    args = _symbols()
    t, x, z, _, _, p = args
    a, b, c = x[0], x[1], z[0]
    pos = a * a + 0.5  # > 0
    unit = ca.tanh(b)  # in (-1, 1)
    unary = ca.vertcat(
        -a, a * a, 1 / pos, ca.sqrt(pos), ca.exp(a), ca.log(pos), ca.expm1(b), ca.log1p(pos),
        ca.sin(a), ca.cos(a), ca.tan(0.5 * unit), ca.asin(unit), ca.acos(0.5 * unit), ca.atan(a),
        ca.sinh(a), ca.cosh(a), ca.tanh(a), ca.asinh(a), ca.acosh(1 + pos), ca.atanh(0.9 * unit),
        ca.fabs(a), ca.sign(a), ca.floor(3 * a), ca.ceil(3 * a), ca.erf(a),
    )
    binary = ca.vertcat(
        a + b, a - b, a * b, a / pos, pos ** b, pos ** 1.5, ca.atan2(a, b), ca.hypot(a, c),
        ca.fmin(a, b), ca.fmax(a, b), ca.fmod(a, pos), ca.remainder(3 * a, pos), ca.copysign(pos, b),
        ca.if_else(a < b, ca.sin(c), ca.cos(c)), ca.if_else(a > t, p[0], 2.0), a * p[1] + t,
    )
    logic = ca.vertcat(
        a < b, a <= b, ca.floor(a) == ca.floor(b), a != b, ca.logic_not(a < b), ca.logic_and(a < b, c < 0),
        ca.logic_or(a < b, c < 0),
    )
    return _function("ops", args, {"unary": unary, "binary": binary, "logic": logic})


def _sparse_kernel() -> ca.Function:
    """Sparse matrix outputs, a Jacobian, an all-zero output and duplicated subexpressions."""
    args = _symbols()
    _, x, z, _, _, p = args
    f = ca.vertcat(ca.sin(x[0]) * z[1], x[2] * x[3] + p[0], ca.cos(x[0] + x[1]))
    lower_tri = ca.SX.zeros(ca.Sparsity.lower(3))  # six structural nonzeros
    lower_tri[0, 0] = ca.sin(x[0]) + ca.sin(x[0])  # distinct nodes, merged by CSE
    lower_tri[2, 0] = z[0] ** 2
    lower_tri[1, 1] = 0  # structural nonzero that is zero
    lower_tri[2, 2] = p[1] * x[1]
    return _function(
        "sparse", args, {"f": f, "f_jac_x": ca.jacobian(f, x), "m": lower_tri, "nothing": ca.SX(2, 3)}
    )


def _special_kernel() -> ca.Function:
    """Values where Python's math raises but C returns inf/nan, and non-finite constants."""
    args = _symbols()
    _, x, _, _, _, _ = args
    a = x[0]
    out = ca.vertcat(
        1 / a, ca.log(a), ca.sqrt(a - 1), ca.exp(1000 * x[1]), ca.sin(x[2] / a),
        ca.if_else(a != 0, 1 / a, 0), ca.SX(np.inf), -ca.SX(np.inf), ca.SX(np.nan), ca.fmin(a, ca.SX(np.nan)),
    )
    return _function("special", args, {"out": out})


def _constant_kernel() -> ca.Function:
    """Reads no input at all; one output has no nonzeros."""
    return _function("constant", _symbols(), {"c": ca.SX([[1.0, 0.0], [-2.5, 1e-300]]), "empty": ca.SX(0, 1)})


def kernel_set() -> KernelSet:
    return KernelSet(MODEL, (_ops_kernel(), _sparse_kernel(), _special_kernel(), _constant_kernel()), META)


def _random_inputs(rng: np.random.Generator) -> list[np.ndarray]:
    return [rng.uniform(-2.0, 2.0, SIZES[name]) for name in KERNEL_ARGS]


def _casadi(fn: ca.Function, inputs: list[np.ndarray]) -> list[np.ndarray]:
    return [np.asarray(out.nonzeros(), dtype=float) for out in fn.call(inputs)]


def _assert_close(actual: np.ndarray, expected: np.ndarray, rtol: float) -> None:
    np.testing.assert_allclose(actual, expected, rtol=rtol, atol=rtol * 1e-3, equal_nan=True)


# ---- C loading ---------------------------------------------------------------------------

_EVAL = ctypes.CFUNCTYPE(
    ctypes.c_int,
    ctypes.POINTER(ctypes.POINTER(ctypes.c_double)),
    ctypes.POINTER(ctypes.POINTER(ctypes.c_double)),
    ctypes.POINTER(ctypes.c_double),
)
_INT_FN = ctypes.CFUNCTYPE(ctypes.c_int)
_INT_OF_INT = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_int)
_NAME_OF_INT = ctypes.CFUNCTYPE(ctypes.c_char_p, ctypes.c_int)
_SP_OF_INT = ctypes.CFUNCTYPE(ctypes.POINTER(ctypes.c_int), ctypes.c_int)


class ModelerKernel(ctypes.Structure):
    """Mirror of ``modeler_kernel`` in the generated header."""

    _fields_ = [
        ("name", ctypes.c_char_p),
        ("eval", _EVAL),
        ("n_in", _INT_FN),
        ("n_out", _INT_FN),
        ("name_in", _NAME_OF_INT),
        ("name_out", _NAME_OF_INT),
        ("sparsity_in", _SP_OF_INT),
        ("sparsity_out", _SP_OF_INT),
        ("nnz_out", _INT_OF_INT),
        ("n_w", _INT_FN),
        ("n_ops", _INT_FN),
    ]


def _find(lib: ctypes.CDLL, name: str) -> ModelerKernel:
    find = getattr(lib, f"{MODEL}_find_kernel")
    find.restype = ctypes.POINTER(ModelerKernel)
    find.argtypes = [ctypes.c_char_p]
    found = find(name.encode())
    assert found, f"kernel {name} not found"
    return found.contents


def _c_call(kernel: ModelerKernel, inputs: list[np.ndarray | None]) -> list[np.ndarray]:
    double_p = ctypes.POINTER(ctypes.c_double)
    keep = [None if a is None else np.ascontiguousarray(a, dtype=float) for a in inputs]
    arg = (double_p * len(keep))(*(double_p() if a is None else a.ctypes.data_as(double_p) for a in keep))
    outs = [np.full(kernel.nnz_out(i), -12345.0) for i in range(kernel.n_out())]
    res = (double_p * len(outs))(*(o.ctypes.data_as(double_p) for o in outs))
    work = (ctypes.c_double * max(1, kernel.n_w()))()
    assert kernel.eval(arg, res, work) == 0
    return outs


def _c_sparsity(pointer: ctypes.POINTER(ctypes.c_int)) -> tuple[int, int, list[int], list[int]]:
    nrow, ncol = pointer[0], pointer[1]
    colind = [pointer[2 + j] for j in range(ncol + 1)]
    row = [pointer[3 + ncol + k] for k in range(colind[-1])]
    return nrow, ncol, colind, row


# ---- fixtures ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def kernels() -> KernelSet:
    return kernel_set()


@pytest.fixture(scope="module")
def numpy_module(kernels: KernelSet, tmp_path_factory: pytest.TempPathFactory):
    (path,) = generate(kernels, "numpy", tmp_path_factory.mktemp("numpy"))
    return load_numpy_kernels(path)


@pytest.fixture(scope="module")
def c_library(kernels: KernelSet, tmp_path_factory: pytest.TempPathFactory) -> ctypes.CDLL:
    out = tmp_path_factory.mktemp("c")
    paths = generate(kernels, "c", out)
    sources = [p for p in paths if p.suffix == ".c"]
    return ctypes.CDLL(str(compile_shared(sources, out / f"lib{MODEL}.so")))


# ---- IR ----------------------------------------------------------------------------------


def test_every_emittable_op_is_exercised(kernels: KernelSet) -> None:
    used = set().union(*(k.ops_used() for k in lower(kernels).kernels))
    # CasADi SX simplifies twice(x) to 2*x and never emits assign; both stay printable.
    assert set(OPS) - used == {"twice", "assign"}


@pytest.mark.parametrize("backend", [numpy_backend, c_backend])
def test_backends_print_every_ir_op(backend) -> None:
    assert backend.SUPPORTED_OPS == frozenset(OPS)


def test_cse_merges_duplicates_and_counts_ops() -> None:
    args = _symbols()
    x, z = args[1], args[2]
    fn = _function("dup", args, {"y": ca.sin(x[0]) * z[0] + ca.sin(x[0]) * z[0]})
    raw = [fn.instruction_id(k) for k in range(fn.n_instructions())]
    assert raw.count(ca.OP_SIN) == 2 and raw.count(ca.OP_MUL) == 2
    (ir,) = lower(KernelSet(MODEL, (fn,), META)).kernels
    assert ir.op_counts == {"add": 1, "mul": 1, "sin": 1}
    assert ir.n_ops == 3


def test_unsupported_op_names_kernel_and_op() -> None:
    args = _symbols()
    bad = _function("bad_kernel", args, {"y": ca.erfinv(args[1][0])})
    with pytest.raises(CodegenError, match=r"bad_kernel.*OP_ERFINV"):
        render(KernelSet(MODEL, (bad,), META), "numpy")


def test_wrong_input_names_are_rejected() -> None:
    x = ca.SX.sym("x", 2)
    fn = ca.Function("f", [x], [x], ["x"], ["y"])
    with pytest.raises(CodegenError, match=r"kernel 'f'.*inputs must be named"):
        render(KernelSet(MODEL, (fn,), META), "c")


def test_clashing_c_identifiers_are_rejected() -> None:
    args = _symbols()
    f = _function("f", args, {"y": args[1][0]})
    f_n_in = _function("f_n_in", args, {"y": args[1][1]})
    with pytest.raises(CodegenError, match=r"demo_f_n_in"):
        render(KernelSet(MODEL, (f, f_n_in), META), "c")


def test_unknown_backend() -> None:
    with pytest.raises(CodegenError, match=r"unknown backend 'fortran'"):
        render(kernel_set(), "fortran")


# ---- NumPy backend -----------------------------------------------------------------------


def test_numpy_matches_casadi(kernels: KernelSet, numpy_module) -> None:
    rng = np.random.default_rng(1)
    for _ in range(SAMPLES):
        inputs = _random_inputs(rng)
        for fn in kernels.functions:
            got = getattr(numpy_module, fn.name())(*inputs)
            assert isinstance(got, tuple) and len(got) == fn.n_out()
            for actual, expected in zip(got, _casadi(fn, inputs)):
                assert actual.ndim == 1 and actual.dtype == np.float64
                _assert_close(actual, expected, rtol=1e-13)


def test_numpy_ieee_semantics_match_casadi(kernels: KernelSet, numpy_module) -> None:
    fn = kernels.function("special")
    for x0 in (0.0, -1.0, 0.5, np.inf, np.nan):
        inputs = [np.array([0.0]), np.array([x0, 1.0, np.inf, 2.0]), np.zeros(3), np.zeros(0), np.zeros(0),
                  np.zeros(2)]
        (got,) = numpy_module.special(*inputs)
        np.testing.assert_array_equal(got, _casadi(fn, inputs)[0])


def test_numpy_module_describes_itself(kernels: KernelSet, numpy_module) -> None:
    assert numpy_module.META == META.to_dict()
    assert numpy_module.INPUT_NAMES == KERNEL_ARGS
    assert numpy_module.KERNELS == ("ops", "sparse", "special", "constant")
    for ir in lower(kernels).kernels:
        fn = kernels.function(ir.name)
        assert numpy_module.N_OPS[ir.name] == ir.n_ops
        assert numpy_module.INPUT_SIZES[ir.name] == tuple(SIZES[a] for a in KERNEL_ARGS)
        assert numpy_module.OUTPUT_NAMES[ir.name] == tuple(fn.name_out())
        for i, out in enumerate(fn.name_out()):
            sp = fn.sparsity_out(i)
            assert numpy_module.SPARSITY[ir.name][out] == (
                sp.size1(), sp.size2(), tuple(sp.colind()), tuple(sp.row())
            )


def test_numpy_accepts_scalar_time_and_checks_sizes(numpy_module) -> None:
    inputs = _random_inputs(np.random.default_rng(2))
    as_array = numpy_module.ops(*inputs)
    as_float = numpy_module.ops(float(inputs[0][0]), *inputs[1:])
    for a, b in zip(as_array, as_float):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match=r"argument 'x' has 3 entries, expected 4"):
        numpy_module.ops(inputs[0], np.zeros(3), *inputs[2:])


def test_load_numpy_kernels_gives_fresh_modules(kernels: KernelSet, tmp_path: Path) -> None:
    (path,) = generate(kernels, "numpy", tmp_path)
    first, second = load_numpy_kernels(path), load_numpy_kernels(path)
    assert first is not second and first.__name__ != second.__name__
    assert first.__name__ not in sys.modules


# ---- C backend ---------------------------------------------------------------------------


def test_c_matches_casadi(kernels: KernelSet, c_library: ctypes.CDLL) -> None:
    rng = np.random.default_rng(3)
    for _ in range(SAMPLES):
        inputs = _random_inputs(rng)
        for fn in kernels.functions:
            got = _c_call(_find(c_library, fn.name()), inputs)
            for actual, expected in zip(got, _casadi(fn, inputs)):
                _assert_close(actual, expected, rtol=1e-12)


def test_c_ieee_semantics_and_null_inputs(kernels: KernelSet, c_library: ctypes.CDLL) -> None:
    fn = kernels.function("special")
    inputs = [np.array([0.0]), np.array([0.0, 1.0, np.inf, 2.0]), np.zeros(3), np.zeros(0), np.zeros(0),
              np.zeros(2)]
    (got,) = _c_call(_find(c_library, "special"), inputs)
    np.testing.assert_array_equal(got, _casadi(fn, inputs)[0])
    # NULL arguments read as zeros.
    ops = kernels.function("ops")
    zeros = [np.zeros(SIZES[a]) for a in KERNEL_ARGS]
    for actual, expected in zip(_c_call(_find(c_library, "ops"), [None] * 6), _casadi(ops, zeros)):
        _assert_close(actual, expected, rtol=1e-12)


def test_c_self_description_matches_casadi(kernels: KernelSet, c_library: ctypes.CDLL) -> None:
    n_kernels = getattr(c_library, f"{MODEL}_n_kernels")
    assert n_kernels() == len(kernels.functions)
    table = (ModelerKernel * n_kernels()).in_dll(c_library, f"{MODEL}_kernels")
    assert [k.name.decode() for k in table] == [fn.name() for fn in kernels.functions]
    for ir, entry in zip(lower(kernels).kernels, table):
        fn = kernels.function(ir.name)
        assert (entry.n_in(), entry.n_out(), entry.n_ops()) == (fn.n_in(), fn.n_out(), ir.n_ops)
        assert [entry.name_in(i).decode() for i in range(fn.n_in())] == list(KERNEL_ARGS)
        assert entry.name_in(fn.n_in()) is None and entry.nnz_out(-1) == -1
        for i in range(fn.n_in()):
            assert _c_sparsity(entry.sparsity_in(i)) == (SIZES[KERNEL_ARGS[i]], 1, [0, SIZES[KERNEL_ARGS[i]]],
                                                         list(range(SIZES[KERNEL_ARGS[i]])))
        for i in range(fn.n_out()):
            sp = fn.sparsity_out(i)
            assert entry.name_out(i).decode() == fn.name_out(i)
            assert entry.nnz_out(i) == sp.nnz()
            assert _c_sparsity(entry.sparsity_out(i)) == (sp.size1(), sp.size2(), sp.colind(), sp.row())
    assert not getattr(c_library, f"{MODEL}_find_kernel")(b"no_such_kernel")


def test_c_header_carries_model_sizes(kernels: KernelSet) -> None:
    header = render(kernels, "c")[f"{MODEL}_kernels.h"]
    for line in ("#define DEMO_N_X 4", "#define DEMO_N_Z 3", "#define DEMO_N_U 0", "#define DEMO_N_P 2",
                 "#define DEMO_N_KERNELS 4"):
        assert line in header
    assert "int demo_sparse(const double** arg, double** res, double* w);" in header


def test_compile_error_reports_command_and_output(tmp_path: Path) -> None:
    source = tmp_path / "broken.c"
    source.write_text("int f(void) { return x; }\n")
    with pytest.raises(CompileError, match=r"(?s)cc .*broken\.c.*undeclared"):
        compile_shared([source], tmp_path / "broken.so")


# ---- preamble, determinism, golden check -------------------------------------------------


@pytest.mark.parametrize("backend", ["numpy", "c"])
def test_preamble(kernels: KernelSet, backend: str) -> None:
    for name, text in render(kernels, backend).items():
        head = "\n".join(text.splitlines()[:3])
        assert "Generated by modeler" in head and f"for model {MODEL}" in head
        assert "casadi 3.7.2" in head and "jinja2" in head and "do not edit" in head
        assert f"{backend}/kernels." in head and name.startswith(f"{MODEL}_kernels.")
        assert str(Path.cwd()) not in text and "/tmp" not in text


def _digests() -> dict[str, dict[str, str]]:
    """sha256 of every generated file, per backend (also run in a subprocess)."""
    ks = kernel_set()
    return {
        b: {name: hashlib.sha256(text.encode()).hexdigest() for name, text in render(ks, b).items()}
        for b in ("numpy", "c")
    }


def test_generation_is_byte_deterministic(kernels: KernelSet) -> None:
    assert render(kernels, "c") == render(kernels, "c")
    here = _digests()
    code = "import json, test_codegen; print(json.dumps(test_codegen._digests()))"
    for seed in ("0", "4242"):
        env = {**os.environ, "PYTHONHASHSEED": seed}
        result = subprocess.run(
            [sys.executable, "-c", code], cwd=Path(__file__).parent, env=env, capture_output=True, text=True,
            check=True,
        )
        assert json.loads(result.stdout) == here


@pytest.mark.parametrize("backend", ["numpy", "c"])
def test_check_reports_changed_missing_and_extra(kernels: KernelSet, backend: str, tmp_path: Path) -> None:
    paths = generate(kernels, backend, tmp_path)
    (tmp_path / "__pycache__").mkdir()
    assert check(kernels, backend, tmp_path) is None

    target = paths[0]
    data = bytearray(target.read_bytes())
    data[-2] = ord("#") if data[-2] != ord("#") else ord("!")
    target.write_bytes(bytes(data))
    diff = check(kernels, backend, tmp_path)
    assert diff is not None and target.name in diff and diff.startswith("---")

    target.unlink()
    assert f"{target.name} (regenerated)" in check(kernels, backend, tmp_path)

    generate(kernels, backend, tmp_path)
    (tmp_path / "stale.txt").write_text("old\n")
    diff = check(kernels, backend, tmp_path)
    assert diff is not None and "stale.txt" in diff and "-old" in diff
