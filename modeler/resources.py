"""Where the package's own data lives, found through :mod:`importlib.resources`.

The wheel installs the top-level ``templates/`` folder of the source tree as the package
``modeler.templates`` and ``models/`` as ``modeler.models`` (``pyproject.toml``,
``[tool.setuptools.package-dir]``); an editable install maps the same names onto the
source folders. Nothing here builds a path from this file's location.
"""
from __future__ import annotations

import functools
from importlib.resources import as_file, files
from pathlib import Path


def _folder(package: str) -> Path:
    # wheels and editable installs both give real folders; as_file keeps zip imports honest
    with as_file(files(package)) as path:
        return Path(path)


@functools.lru_cache(maxsize=1)
def template_dir() -> Path:
    """The jinja2 templates (``<backend>/...``) and the shared C runtime (``c/runtime``)."""
    return _folder("modeler.templates")


def runtime_dir() -> Path:
    """The shared C runtime's sources and headers."""
    return template_dir() / "c" / "runtime"


@functools.lru_cache(maxsize=1)
def models_dir() -> Path:
    """The shipped model files (``NAME.py`` or ``NAME/model.py``) and their data."""
    return _folder("modeler.models")


def runtime_sources() -> dict[str, str]:
    """The shared C runtime's sources and headers (file name -> text), sorted by name."""
    return {p.name: p.read_text() for p in sorted(runtime_dir().iterdir())
            if p.suffix in (".c", ".h")}
