"""NumPy backend printer: one self-contained ``<model>_kernels.py`` module per model.

Kernels are straight-line scalar Python on ``math`` with local variables as work slots;
inputs are converted once to lists of Python floats and outputs are filled into NumPy arrays.
Python's ``math`` raises where C returns inf/nan (``sqrt(-1)``, ``1/0``, ``sin(inf)``, overflow);
such ops go through small helpers that fall back to NumPy's IEEE-754 result, so the module
computes what the C kernels compute.
"""
from __future__ import annotations

import builtins
import json
import keyword
import math
from dataclasses import dataclass
from typing import Any

from modeler.codegen.errors import CodegenError
from modeler.codegen.ir import Apply, KernelIR, ModelIR, ReadInput, SetConst, WriteOutput
from modeler.codegen.templating import render_template
from modeler.codegen.text import pack

TEMPLATE = "numpy/kernels.py.jinja"


@dataclass(frozen=True)
class SafeHelper:
    """A module-level function ``name(params)`` returning ``fast``, or ``fallback`` if it raises."""

    name: str
    params: str
    fast: str
    fallback: str


def _unary(name: str, numpy_name: str | None = None) -> SafeHelper:
    return SafeHelper(f"_{name}", "a", f"_math.{name}(a)", f"_ieee(_np.{numpy_name or name}, a)")


_POW = SafeHelper("_pow", "a, b", "_math.pow(a, b)", "_ieee(_np.power, a, b)")

# Ops whose ``math`` / operator form can raise: printed as calls of a helper.
_SAFE: dict[str, SafeHelper] = {
    "div": SafeHelper("_div", "a, b", "a / b", "_ieee(_np.divide, a, b)"),
    "inv": SafeHelper("_inv", "a", "1.0 / a", "_ieee(_np.divide, 1.0, a)"),
    "pow": _POW,
    "constpow": _POW,
    "fmod": SafeHelper("_fmod", "a, b", "_math.fmod(a, b)", "_ieee(_np.fmod, a, b)"),
    # IEEE remainder raises only for an infinite dividend or zero divisor: both give nan.
    "remainder": SafeHelper("_remainder", "a, b", "_math.remainder(a, b)", "_math.nan"),
    "floor": SafeHelper("_floor", "a", "float(_math.floor(a))", "_ieee(_np.floor, a)"),
    "ceil": SafeHelper("_ceil", "a", "float(_math.ceil(a))", "_ieee(_np.ceil, a)"),
    **{op: _unary(op) for op in ("sqrt", "exp", "log", "expm1", "log1p", "sin", "cos", "tan", "sinh", "cosh")},
    "asin": _unary("asin", "arcsin"),
    "acos": _unary("acos", "arccos"),
    "acosh": _unary("acosh", "arccosh"),
    "atanh": _unary("atanh", "arctanh"),
}

# Ops that never raise, printed inline; {0}, {1} are the operand slots.
_INLINE: dict[str, str] = {
    "assign": "{0}",
    "add": "{0} + {1}",
    "sub": "{0} - {1}",
    "mul": "{0} * {1}",
    "neg": "-{0}",
    "sq": "{0} * {0}",
    "twice": "2.0 * {0}",
    "atan": "_math.atan({0})",
    "tanh": "_math.tanh({0})",
    "asinh": "_math.asinh({0})",
    "erf": "_math.erf({0})",
    "fabs": "_math.fabs({0})",
    "atan2": "_math.atan2({0}, {1})",
    "hypot": "_math.hypot({0}, {1})",
    "copysign": "_math.copysign({0}, {1})",
    "sign": "-1.0 if {0} < 0.0 else (1.0 if {0} > 0.0 else {0})",
    # C99 fmin/fmax: a nan operand yields the other operand.
    "fmin": "{1} if {0} != {0} or {1} < {0} else {0}",
    "fmax": "{1} if {0} != {0} or {1} > {0} else {0}",
    "if_else_zero": "{1} if {0} != 0.0 else 0.0",
    "lt": "1.0 if {0} < {1} else 0.0",
    "le": "1.0 if {0} <= {1} else 0.0",
    "eq": "1.0 if {0} == {1} else 0.0",
    "ne": "1.0 if {0} != {1} else 0.0",
    "not": "1.0 if {0} == 0.0 else 0.0",
    "and": "1.0 if {0} != 0.0 and {1} != 0.0 else 0.0",
    "or": "1.0 if {0} != 0.0 or {1} != 0.0 else 0.0",
}

SUPPORTED_OPS: frozenset[str] = frozenset(_SAFE) | frozenset(_INLINE)


def render(model: ModelIR, options=None) -> dict[str, str]:
    """The NumPy module of ``model``: ``{"<model>_kernels.py": source}``."""
    _check_kernel_names(model)
    helpers = {_SAFE[op] for k in model.kernels for op in k.ops_used() if op in _SAFE}
    source = render_template(
        TEMPLATE,
        model.model_name,
        meta=py_literal(model.meta.to_dict()),
        input_names=py_literal(tuple(p.name for p in model.kernels[0].inputs)),
        kernel_names=py_literal(tuple(k.name for k in model.kernels)),
        input_sizes=py_literal({k.name: tuple(p.sparsity.nrow for p in k.inputs) for k in model.kernels}),
        output_names=py_literal({k.name: tuple(p.name for p in k.outputs) for k in model.kernels}),
        sparsity=py_literal({k.name: _sparsity(k) for k in model.kernels}),
        n_ops=py_literal({k.name: k.evaluation_ops for k in model.kernels}),
        helpers=sorted(helpers, key=lambda h: h.name),
        kernels=[_kernel(k) for k in model.kernels],
    )
    return {f"{model.model_name}_kernels.py": source}


def py_literal(value: Any, indent: str = "", width: int = 88) -> str:
    """``value`` (JSON-like: dict, list, tuple, str, int, float, bool, None) as a Python literal.

    Short values stay on one line; long ones are split one item per line (scalar sequences are
    packed), continuation lines indented under ``indent``. Dict order is kept; floats print
    round-trip exact, non-finite ones as ``_math.inf`` / ``_math.nan``.
    """
    flat = _flat(value)
    if len(indent) + len(flat) <= width or not isinstance(value, (dict, list, tuple)) or not value:
        return flat
    inner = indent + "    "
    if isinstance(value, dict):
        lines = [f"{inner}{_flat(k)}: {py_literal(v, inner, width)}," for k, v in value.items()]
        return "{\n" + "\n".join(lines) + "\n" + indent + "}"
    opening, closing = ("[", "]") if isinstance(value, list) else ("(", ")")
    if all(not isinstance(v, (dict, list, tuple)) for v in value):
        lines = pack([_flat(v) for v in value], inner, width)
        lines[-1] += ","
    else:
        lines = [f"{inner}{py_literal(v, inner, width)}," for v in value]
    return opening + "\n" + "\n".join(lines) + "\n" + indent + closing


def _flat(value: Any) -> str:
    if value is None or isinstance(value, (bool, int)):
        return repr(value)
    if isinstance(value, float):
        return py_float(value)
    if isinstance(value, str):
        return json.dumps(value)  # a valid, double-quoted Python string literal
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_flat(k)}: {_flat(v)}" for k, v in value.items()) + "}"
    if isinstance(value, list):
        return "[" + ", ".join(_flat(v) for v in value) + "]"
    if isinstance(value, tuple):
        items = [_flat(v) for v in value]
        return "(" + ", ".join(items) + ("," if len(items) == 1 else "") + ")"
    raise CodegenError(f"value {value!r} of type {type(value).__name__} cannot be printed as a literal")


def py_float(value: float) -> str:
    """Round-trip exact Python expression for ``value``."""
    if math.isnan(value):
        return "_math.nan"
    if math.isinf(value):
        return "_math.inf" if value > 0 else "-_math.inf"
    return repr(value)


def _check_kernel_names(model: ModelIR) -> None:
    for k in model.kernels:
        if keyword.iskeyword(k.name) or hasattr(builtins, k.name):
            raise CodegenError(
                f"kernel {k.name!r} of model {model.model_name!r}: name is a Python keyword or builtin"
            )


def _sparsity(kernel: KernelIR) -> dict[str, tuple[Any, ...]]:
    return {
        p.name: (p.sparsity.nrow, p.sparsity.ncol, p.sparsity.colind, p.sparsity.row) for p in kernel.outputs
    }


def _kernel(kernel: KernelIR) -> dict[str, Any]:
    """Template context of one kernel function: docstring and body lines."""
    outputs = [f"{p.name} ({p.sparsity.nrow}x{p.sparsity.ncol}, {p.sparsity.nnz} nnz)" for p in kernel.outputs]
    body = []
    for arg in sorted(kernel.args_read()):
        port = kernel.inputs[arg]
        body.append(f'{port.name} = _vec({port.name}, {port.sparsity.nrow}, "{port.name}")')
    for o, port in enumerate(kernel.outputs):
        body.append(f"r{o} = _np.zeros({port.sparsity.nnz})")
    constants: list[tuple[str, str]] = []
    code = kernel
    if kernel.nodal is not None:
        code, pre, post, constants = _nodal(kernel)
        body += pre
    body += [_statement(code, i) for i in kernel.instructions]
    if kernel.nodal is not None:
        body += post
    results = [f"r{o}" for o in range(len(kernel.outputs))]
    body.append("return (" + ", ".join(results) + ("," if len(results) == 1 else "") + ")")
    return {"name": kernel.name, "n_ops": kernel.evaluation_ops, "outputs": outputs, "body": body,
            "constants": constants}


def _nodal(kernel: KernelIR):
    """A kernel in nodal form (ir.NodalIR): the core's reads of eta / eta_rate, the
    products with E before and after it (NumPy matrix products), module constants."""
    ir = kernel.nodal
    n_out = len(kernel.outputs)
    code = kernel.core()
    prefix = f"_NODAL_{kernel.name.upper()}"
    constants = [(f"{prefix}_E{b}", f"_np.array({py_literal([list(r) for r in blk.E])})")
                 for b, blk in enumerate(ir.blocks)]
    pre = [f"r{n_out + i} = _np.zeros({p.sparsity.nnz})" for i, p in enumerate(ir.outputs)]
    for used, src, name, start in ((ir.eta_used, "x", "eta", "q_x"), (ir.rate_used, "z", "eta_rate", "q_z")):
        if not used:
            continue
        pre.append(f"{name} = _np.zeros({ir.n_eta})")
        for b, blk in enumerate(ir.blocks):
            lo, nq = getattr(blk, start), len(blk.E[0])
            pre.append(f"{name}[{blk.offset}:{blk.offset + len(blk.E)}] = "
                       f"{prefix}_E{b} @ _np.asarray({src}[{lo}:{lo + nq}])")
        pre.append(f"{name} = {name}.tolist()")
    post = []
    for i, p in enumerate(ir.posts):
        groups = tuple((dest, terms) for dest, terms in p.groups)
        constants.append((f"{prefix}_POST{i}", py_literal(groups)))
        post += [f"for _dest, _terms in {prefix}_POST{i}:",
                 f"    r{p.out}[list(_dest)] += sum(r{p.nodal_out}[t] * {prefix}_E{p.block}[k] "
                 "for t, k in _terms)"]
    return code, pre, post, constants


def _statement(kernel: KernelIR, instruction: ReadInput | SetConst | Apply | WriteOutput) -> str:
    if isinstance(instruction, ReadInput):
        return f"w{instruction.slot} = {kernel.inputs[instruction.arg].name}[{instruction.nz}]"
    if isinstance(instruction, SetConst):
        return f"w{instruction.slot} = {py_float(instruction.value)}"
    if isinstance(instruction, WriteOutput):
        return f"r{instruction.out}[{instruction.nz}] = w{instruction.slot}"
    operands = [f"w{a}" for a in instruction.args]
    helper = _SAFE.get(instruction.op)
    if helper is not None:
        return f"w{instruction.slot} = {helper.name}({', '.join(operands)})"
    if instruction.op not in _INLINE:
        raise CodegenError(f"kernel {kernel.name!r}: NumPy backend cannot print op {instruction.op!r}")
    return f"w{instruction.slot} = {_INLINE[instruction.op].format(*operands)}"
