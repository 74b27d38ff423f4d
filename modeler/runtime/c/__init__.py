"""The C runtime's Python side: ctypes binding of a compiled model library.

The C sources live in ``templates/c/runtime/`` (installed as package data; see
``modeler_runtime.h`` for the C API); they are compiled by :mod:`modeler.build`.
"""
from .binding import CModel, simulate_c

__all__ = ["CModel", "simulate_c"]
