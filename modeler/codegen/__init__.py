"""Code generation: a :class:`~modeler.symbolic.kernelset.KernelSet` to NumPy or C kernels.

Pipeline: :func:`modeler.codegen.ir.lower` (validate, CSE, walk the SX algorithm into IR),
then a backend's ``render`` (IR -> file name -> text via the jinja templates in
``templates/<backend>/``). Output is byte-deterministic: the same kernel set and toolchain
versions give the same bytes.
"""
from __future__ import annotations

import difflib
from pathlib import Path
from typing import TYPE_CHECKING

from modeler.codegen.errors import CodegenError
from modeler.codegen.options import CodegenOptions

if TYPE_CHECKING:
    from modeler.symbolic.kernelset import KernelSet

__all__ = ["BACKENDS", "CodegenError", "CodegenOptions", "check", "generate", "lower", "render"]


def __getattr__(name: str):
    # the backends import CasADi and jinja2: loaded on first use, so that importing
    # CodegenOptions (every build's configuration) costs nothing on a cache hit
    if name == "BACKENDS":
        from modeler.codegen.backends import BACKENDS
        return BACKENDS
    if name == "lower":
        from modeler.codegen.ir import lower
        return lower
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def render(kernel_set: KernelSet, backend: str,
           options: CodegenOptions | None = None) -> dict[str, str]:
    """The generated files of ``kernel_set`` for ``backend`` ("numpy" or "c"): name -> text,
    laid out by ``options`` (default :class:`CodegenOptions`)."""
    from modeler.codegen.backends import get_backend
    from modeler.codegen.ir import lower

    renderer = get_backend(backend)
    return renderer(lower(kernel_set), options or CodegenOptions())


def generate(kernel_set: KernelSet, backend: str, out_dir: Path) -> list[Path]:
    """Write the generated files into ``out_dir`` (created if needed); returns their paths, sorted."""
    files = render(kernel_set, backend)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in sorted(files.items()):
        path = out_dir / name
        path.write_bytes(text.encode("utf-8"))  # bytes: no platform newline translation
        paths.append(path)
    return paths


def check(kernel_set: KernelSet, backend: str, golden_dir: Path) -> str | None:
    """Compare freshly rendered files with those in ``golden_dir``.

    ``golden_dir`` is expected to hold exactly what :func:`generate` writes for this kernel
    set and backend; any other top-level file there counts as extra (subdirectories such as
    ``__pycache__`` are ignored). Returns a unified diff of every differing, missing or extra
    file, or None when all bytes are identical.
    """
    golden_dir = Path(golden_dir)
    fresh = {name: text.encode("utf-8") for name, text in render(kernel_set, backend).items()}
    golden = {}
    if golden_dir.is_dir():
        golden = {p.name: p.read_bytes() for p in sorted(golden_dir.iterdir()) if p.is_file()}
    chunks = []
    for name in sorted(fresh.keys() | golden.keys()):
        old, new = golden.get(name), fresh.get(name)
        if old == new:
            continue
        old_name = str(golden_dir / name) if old is not None else "/dev/null"
        new_name = f"{name} (regenerated)" if new is not None else "/dev/null"
        chunks.append("".join(difflib.unified_diff(_lines(old), _lines(new), old_name, new_name)))
    return "".join(chunks) or None


def _lines(data: bytes | None) -> list[str]:
    """Lines of ``data`` for difflib, each newline-terminated (a missing final one is marked)."""
    lines = (data or b"").decode("utf-8", errors="replace").splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines[-1] += "\n"
        lines.append("\\ No newline at end of file\n")
    return lines
