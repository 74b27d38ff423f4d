"""Registry of code generation backends.

A backend is a function ``render(model: ModelIR, options) -> dict[file name, content]`` plus the
set ``SUPPORTED_OPS`` of IR op names it can print (see ``modeler/codegen/README.md``).
"""
from __future__ import annotations

from typing import Callable

from modeler.codegen.backends import c, numpy
from modeler.codegen.errors import CodegenError

Renderer = Callable[..., dict[str, str]]   # (model IR, CodegenOptions) -> files

BACKENDS: dict[str, Renderer] = {"numpy": numpy.render, "c": c.render}


def get_backend(name: str) -> Renderer:
    """The renderer of backend ``name``; raises CodegenError for an unknown name."""
    try:
        return BACKENDS[name]
    except KeyError:
        raise CodegenError(f"unknown backend {name!r}; known: {', '.join(sorted(BACKENDS))}") from None
