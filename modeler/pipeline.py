"""From a model to loaded kernels: derive, render, cache, load.

Generated sources are cached by a hash of their content under ``MODELER_CACHE``
(default ``~/.cache/modeler``), so an unchanged model reuses its kernels; parameters are
kernel inputs, so ``--set`` never invalidates the cache. The C backend also compiles the
sources with the shared C runtime into a library cached beside them
(:mod:`modeler.build`): a second build of an unchanged model does not recompile.
"""
from __future__ import annotations

import hashlib
import logging
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from . import codegen
from .runtime import GeneratedNumpyKernels, RuntimeOptions, Result, simulate_reference
from .runtime.results import log_arrays
from .symbolic import Derivation, derive

log = logging.getLogger(__name__)


def cache_root() -> Path:
    return Path(os.environ.get("MODELER_CACHE", Path.home() / ".cache" / "modeler"))


@dataclass
class BuiltKernels:
    """Kernels of one model for one backend, ready to run."""

    derivation: Derivation
    backend: str
    directory: Path
    cached: bool
    kernels: object = None
    compiled: bool = False       # C: this build ran the compiler
    compile_s: float = 0.0       # C: compiler wall time [s]
    library: Path | None = None  # C: the shared library
    generate_s: float = 0.0      # derivation + rendering wall time [s]

    @property
    def meta(self) -> dict:
        return self.derivation.kernel_set.meta


def source_digest(files: dict[str, str]) -> str:
    h = hashlib.sha256()
    for name in sorted(files):
        h.update(name.encode() + b"\0" + files[name].encode() + b"\0")
    return h.hexdigest()


def write_sources(files: dict[str, str], directory: Path) -> bool:
    """Write ``files`` into ``directory`` unless it already holds them; True if it did."""
    if directory.is_dir() and all((directory / n).is_file() for n in files):
        return False
    directory.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=directory.parent, prefix=".tmp-"))
    for name, text in files.items():
        (tmp / name).write_bytes(text.encode("utf-8"))
    try:
        tmp.rename(directory)
    except OSError:  # another process won the race; its files are identical
        for p in tmp.iterdir():
            p.unlink()
        tmp.rmdir()
    return True


def build(model, backend: str = "numpy", jacobian: str = "full",
          cache: Path | None = None) -> BuiltKernels:
    """Derive ``model``, render ``backend`` sources into the cache (``cache``, default
    :func:`cache_root`) and load the kernels (for "c": compile them with the shared
    runtime, or reuse the cached library)."""
    if backend not in ("numpy", "c"):
        raise ValueError(f"backend: expected 'numpy' or 'c', got {backend!r}")
    start = time.perf_counter()
    derivation = derive(model, jacobian)
    files = codegen.render(derivation.kernel_set, backend)
    generate_s = time.perf_counter() - start
    directory = (cache or cache_root()) / f"{model.name}-{backend}-{source_digest(files)[:16]}"
    wrote = write_sources(files, directory)
    log.info("kernels of %s (%s): %s %s", model.name, backend,
             "generated in" if wrote else "cached in", directory)
    built = BuiltKernels(derivation, backend, directory, cached=not wrote, generate_s=generate_s)
    if backend == "numpy":
        module = codegen.load_numpy_kernels(directory / f"{model.name}_kernels.py")
        built.kernels = GeneratedNumpyKernels(module)
    else:
        from .build import build_library
        from .runtime.c import CModel

        lib = build_library(directory, model.name, files)
        built.compiled, built.compile_s, built.library = lib.compiled, lib.seconds, lib.path
        built.kernels = CModel(lib.path, derivation.kernel_set.meta)
    return built


def simulate(built: BuiltKernels, params, options: RuntimeOptions, x0=None, z0=None) -> Result:
    """Run ``built`` with its backend's runtime (NumPy reference or C).

    With ``options.static_start`` the C path finds the static equilibrium with the reference
    algorithm evaluating the compiled kernels, then starts the C runtime from it.
    """
    if built.backend == "c":
        from .runtime.c import simulate_c
        from .runtime.c.kernels import CKernels

        if options.static_start and x0 is None:
            from .runtime.errors import SimulationError
            from .runtime.reference import ReferenceRuntime
            rt = ReferenceRuntime(CKernels(built.kernels, built.derivation.kernel_set),
                                  params, options)
            try:
                x0, z0 = rt.initial_state(0.0, None, z0)
            except SimulationError as exc:   # nothing simulated yet: an empty result
                exc.result = Result.from_log(built.meta, log_arrays(built.meta, 0), 0, 0.0, 0,
                                             "c", str(exc))
                raise
        return simulate_c(built.kernels, params, options, x0, z0)
    return simulate_reference(built.kernels, params, options, x0, z0)
