"""Symbolic access to the state for user-declared outputs."""
from __future__ import annotations

import casadi as ca

from ..model import Body, Marker


class OutputContext:
    """What an output callable ``expr(s)`` can use (all symbolic, world axes unless noted).

    s.t, s.u.NAME, s.p.NAME; s.position(ref) [m] and s.velocity(ref) [m/s] of a marker or
    body CoG; s.rotation(body) A_WB; s.omega(body) omega_B [rad/s, body axes];
    s.quantity(element, key) an element's intermediate quantity (e.g. "length", "tension").
    """

    def __init__(self, assembler):
        self._asm = assembler
        self.t = assembler.sym.t
        self.u = assembler.sym.u_ns
        self.p = assembler.sym.p_ns

    def _marker(self, ref):
        model = self._asm.model
        if isinstance(ref, str) and ref in model.bodies:
            ref = model.bodies[ref]
        if isinstance(ref, Body):
            return None, self._asm.bodies[ref.name]
        mk = ref if isinstance(ref, Marker) else model.resolve(ref)
        return self._asm.marker(mk), None

    def position(self, ref) -> ca.SX:
        mk, body = self._marker(ref)
        return body.r if mk is None else mk.r

    def velocity(self, ref) -> ca.SX:
        mk, body = self._marker(ref)
        return body.v if mk is None else mk.V[0:3]

    def rotation(self, body) -> ca.SX:
        return self._asm.bodies[getattr(body, "name", body)].A

    def omega(self, body) -> ca.SX:
        return self._asm.bodies[getattr(body, "name", body)].omega_B

    def has_quantity(self, element: str, key: str) -> bool:
        """Whether force element ``element`` exists and has the quantity ``key``."""
        return key in self._asm.quantities.get(element, {})

    def quantity(self, element: str, key: str) -> ca.SX:
        table = self._asm.quantities
        if element not in table:
            raise KeyError(f"no force element {element!r} with quantities; known: "
                           f"{', '.join(sorted(table))}")
        if key not in table[element]:
            raise KeyError(f"element {element!r} has no quantity {key!r}; known: "
                           f"{', '.join(table[element])}")
        return table[element][key]
