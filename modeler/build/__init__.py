"""Build layer: compile generated C with the shared runtime, cache and check the library.

Sits between code generation and the runtime: it may import :mod:`modeler.codegen` (to
know the generated file names) but never the runtime.
"""
from .library import (Library, build_library, cflags, compile_shared, compiler,
                       runtime_cflags)
from .config import BuildConfig
from .errors import CompileError

__all__ = ["BuildConfig", "CompileError", "Library", "build_library", "cflags",
           "compile_shared", "compiler", "runtime_cflags"]
