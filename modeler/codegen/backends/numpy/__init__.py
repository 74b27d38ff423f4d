"""NumPy backend: ``<model>_kernels.py``, a self-contained module of scalar kernels."""
from modeler.codegen.backends.numpy.printer import SUPPORTED_OPS, render

__all__ = ["SUPPORTED_OPS", "render"]
