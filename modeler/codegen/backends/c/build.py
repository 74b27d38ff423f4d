"""Minimal compiler driver for generated C kernels (tests and quick experiments).

The cached, hash-keyed build of the runtime lives elsewhere; this only runs one compiler
command and reports its output when it fails.
"""
from __future__ import annotations

import subprocess
from collections.abc import Sequence
from pathlib import Path

from modeler.codegen.errors import CodegenError

#: Strict flags the generated C must pass, plus what a loadable shared library needs.
STRICT_SHARED_FLAGS: tuple[str, ...] = (
    "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2", "-shared", "-fPIC",
)


class CompileError(CodegenError):
    """The compiler failed; the message holds the command and the compiler's output."""


def compile_shared(
    sources: Sequence[Path],
    out_path: Path,
    flags: Sequence[str] = STRICT_SHARED_FLAGS,
    compiler: str = "gcc",
) -> Path:
    """Compile ``sources`` into the shared library ``out_path`` (linked with libm)."""
    command = [compiler, *flags, *(str(s) for s in sources), "-o", str(out_path), "-lm"]
    try:
        result = subprocess.run(command, capture_output=True, text=True, check=False)
    except OSError as exc:
        raise CompileError(f"cannot run compiler: {' '.join(command)}\n{exc}") from exc
    if result.returncode != 0:
        raise CompileError(
            f"compilation failed (exit {result.returncode}): {' '.join(command)}\n"
            f"{result.stdout}{result.stderr}"
        )
    return Path(out_path)
