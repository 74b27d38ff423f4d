"""Single kernels of a compiled model library, as a kernel source for the NumPy reference
algorithms (e.g. static equilibrium before a C simulation, or C-vs-NumPy checks)."""
from __future__ import annotations

import ctypes

import numpy as np

from ..kernels import scatter_indices

_dp = ctypes.POINTER(ctypes.c_double)


class CKernels:
    """``kernels(name, t, x, z, u, du, p)`` -> dense arrays, evaluated by the C library.

    ``signatures``: each kernel's argument sizes and output patterns (a kernel set's
    ``signatures()``, as the artifact cache keeps them), or the kernel set itself."""

    def __init__(self, cmodel, signatures):
        if hasattr(signatures, "signatures"):        # a KernelSet
            signatures = signatures.signatures()
        self.meta = cmodel.meta
        self._lib = cmodel.lib
        self._fns = {}
        model = self.meta.model
        for name, sig in signatures.items():
            c_fn = getattr(self._lib, f"{model}_{name}")
            c_fn.restype = ctypes.c_int
            c_fn.argtypes = [ctypes.POINTER(_dp), ctypes.POINTER(_dp), _dp]
            outs = []
            for nrow, ncol, colind, row in sig["outputs"]:
                rows, cols = scatter_indices(nrow, ncol, colind, row)
                outs.append((nrow, ncol, rows, cols, np.zeros(len(row))))
            # argument buffers and pointer arrays bound once: a call copies values in
            args = [np.zeros(max(int(n), 1)) for n in sig["inputs"]]
            arg = (_dp * len(args))(*[a.ctypes.data_as(_dp) for a in args])
            res = (_dp * len(outs))(*[o[4].ctypes.data_as(_dp) for o in outs])
            self._fns[name] = (c_fn, outs, list(sig["inputs"]), args, arg, res)
        self.names = tuple(self._fns)

    def _evaluate(self, name, t, x, z, u, du, p):
        """Not thread-safe: one instance per thread (the buffers are the instance's)."""
        c_fn, outs, sizes, args, arg, res = self._fns[name]
        for buf, value, n in zip(args, (t, x, z, u, du, p), sizes):
            if n:
                buf[:n] = np.resize(np.atleast_1d(np.asarray(value, dtype=float)), n) \
                    if np.size(value) != n else np.ravel(value)
        if c_fn(arg, res, None) != 0:
            raise RuntimeError(f"C kernel {name} failed")
        return outs

    @staticmethod
    def _dense(nrow, ncol, rows, cols, nz):
        out = np.zeros((nrow, ncol))
        out[rows, cols] = nz
        return out[:, 0] if ncol == 1 else out

    def __call__(self, name, t, x, z, u, du, p):
        return [self._dense(*o) for o in self._evaluate(name, t, x, z, u, du, p)]

    def output(self, name, index, t, x, z, u, du, p):
        """Output ``index`` of kernel ``name`` alone (the others are computed, not scattered):
        what a finite difference of one output needs."""
        return self._dense(*self._evaluate(name, t, x, z, u, du, p)[index])
