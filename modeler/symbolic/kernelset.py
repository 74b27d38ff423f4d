"""The hand-off between symbolic derivation and code generation.

A :class:`KernelSet` is everything a backend needs to emit code for one model: a list of
CasADi SX functions that all share one argument list, and a JSON-serialisable description
of the model (sizes, names, parameters, element row ranges) that backends embed verbatim.

Kernel argument convention (every kernel, in this order, all dense column vectors)::

    t   (1 x 1)     time [s]
    x   (n_x x 1)   position coordinates: per body r_W_B (3) and unit quaternion p_WB (4),
                    then elastic coordinates of flexible bodies
    z   (n_z x 1)   velocity coordinates: per body v_W_B (3, world) and omega_B (3, body)
    u   (n_u x 1)   input values (signals and controller outputs)
    du  (n_u x 1)   their time derivatives
    p   (n_p x 1)   parameter values

Outputs are SX matrices with a fixed sparsity pattern; backends emit their structural
nonzeros in CasADi's column-compressed order together with the pattern.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca

KERNEL_ARGS: tuple[str, ...] = ("t", "x", "z", "u", "du", "p")


@dataclass(frozen=True)
class KernelSet:
    """Kernels of one model, ready for a backend.

    model_name: identifier used in file and symbol names (``[a-z][a-z0-9_]*``).
    functions:  CasADi SX functions with inputs named exactly ``KERNEL_ARGS``.
    meta:       JSON-serialisable model description (sizes ``n_x``, ``n_z``, ``n_g``,
                ``n_u``, ``n_p``, ``n_y``; names of coordinates, parameters with defaults,
                inputs, outputs; constraint rows per element; body table).
    """

    model_name: str
    functions: tuple[ca.Function, ...]
    meta: dict[str, Any] = field(default_factory=dict)

    def function(self, name: str) -> ca.Function:
        for fn in self.functions:
            if fn.name() == name:
                return fn
        raise KeyError(f"kernel set of model {self.model_name!r} has no kernel {name!r}")
