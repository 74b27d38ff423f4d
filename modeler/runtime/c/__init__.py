"""The shared C runtime: generation-time plan, per-model glue, build cache, ctypes binding.

The C sources live in ``templates/c/runtime/`` (shared by all models) and the per-model glue
templates in ``templates/c/model.{c,h}.jinja``; see ``modeler_runtime.h`` for the C API.
"""
from .binding import CModel, simulate_c
from .build import Library, build_library, cflags, compiler

__all__ = ["CModel", "Library", "build_library", "cflags", "compiler", "simulate_c"]
