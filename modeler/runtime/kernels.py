"""Kernel evaluation for the NumPy reference runtime.

A kernel source evaluates a named kernel at (t, x, z, u, du, p) and returns its outputs as
dense NumPy arrays. Two sources exist: generated NumPy modules (what simulations run) and
CasADi functions (the independent check in tests).
"""
from __future__ import annotations

import importlib.util
import itertools
from pathlib import Path
from types import ModuleType
from typing import Protocol

import numpy as np

from ..kernel_meta import KernelMeta

_module_ids = itertools.count()


def load_numpy_kernels(path: Path) -> ModuleType:
    """Import a generated ``<model>_kernels.py`` from its file path as a fresh module.

    Each call gives a new module object with a unique name; ``sys.modules`` is not touched.
    """
    path = Path(path)
    name = f"_modeler_generated_{path.stem}_{next(_module_ids)}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot import generated NumPy kernels from {path}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class KernelSource(Protocol):
    meta: KernelMeta

    def __call__(self, name: str, t: float, x, z, u, du, p) -> list[np.ndarray]:
        ...


def scatter_indices(nrow: int, ncol: int, colind, row):
    """Row and column index arrays of a CSC pattern, for dense scattering."""
    colind = np.asarray(colind, dtype=np.intp)
    cols = np.repeat(np.arange(ncol), np.diff(colind))
    return np.asarray(row, dtype=np.intp), cols


class GeneratedNumpyKernels:
    """Kernels from a generated NumPy module (``<model>_kernels.py``)."""

    def __init__(self, module):
        self.module = module
        self.meta = KernelMeta.from_dict(module.META)
        self.names = tuple(module.SPARSITY)
        self._patterns = {}
        for kernel, outs in module.SPARSITY.items():
            self._patterns[kernel] = [(nrow, ncol, *scatter_indices(nrow, ncol, colind, row))
                                      for nrow, ncol, colind, row in outs.values()]

    def __call__(self, name, t, x, z, u, du, p):
        values = getattr(self.module, name)(t, x, z, u, du, p)
        dense = []
        for (nrow, ncol, rows, cols), nz in zip(self._patterns[name], values):
            out = np.zeros((nrow, ncol))
            out[rows, cols] = nz
            dense.append(out[:, 0] if ncol == 1 else out)
        return dense


class CasadiKernels:
    """Kernels evaluated directly by CasADi from a :class:`KernelSet`."""

    def __init__(self, kernel_set):
        self.kernel_set = kernel_set
        self.meta = kernel_set.meta
        self.names = tuple(fn.name() for fn in kernel_set.functions)

    def __call__(self, name, t, x, z, u, du, p):
        outs = self.kernel_set.function(name)(t, x, z, u, du, p)
        outs = outs if isinstance(outs, (list, tuple)) else [outs]
        dense = []
        for o in outs:
            arr = np.array(o.full() if hasattr(o, "full") else o, dtype=float)
            dense.append(arr[:, 0] if arr.ndim == 2 and arr.shape[1] == 1 else arr)
        return dense
