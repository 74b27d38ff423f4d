"""C backend: ``<model>_kernels.h`` / ``<model>_kernels.c``, C99 kernels with a CasADi-style ABI."""
from modeler.codegen.backends.c.printer import SUPPORTED_OPS, render

__all__ = ["SUPPORTED_OPS", "render"]
