"""The force elements' own quantities as one CasADi function, for the results' channels.

:func:`element_channels` writes every force element's intermediate quantities (a spring's
length, rate and tension, a tire's forces, slips and load, ...) and the load it applies at
its first marker (force and torque, world axes, at the marker point) as functions of the
kernel arguments (t, x, z, u, du, p). The function is evaluated numerically at logged
states (:mod:`modeler.results`); it is not part of the generated kernels, and it takes no
derivatives, so it derives in a fraction of the kernels' time.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .assemble import Assembler
from .element_laws import force_stencil
from .kernelset import KERNEL_ARGS
from .laws import user_law
from .layout import Layout

#: (element kind, quantity) -> (unit, frame); frame "" for a scalar. Kinds not listed
#: reuse "*": spring-like elements (length, rate, tension).
QUANTITY_UNITS: dict[tuple[str, str], tuple[str, str]] = {
    ("*", "length"): ("m", ""), ("*", "rate"): ("m/s", ""), ("*", "tension"): ("N", ""),
    **{("bushing", f"d{a}"): ("m", "bushing frame (second marker)") for a in "xyz"},
    **{("bushing", f"F{a}"): ("N", "bushing frame (second marker)") for a in "xyz"},
    ("anti_roll_bar", "travel_left"): ("m", ""), ("anti_roll_bar", "travel_right"): ("m", ""),
    ("anti_roll_bar", "difference"): ("m", ""), ("anti_roll_bar", "force"): ("N", ""),
    ("tire", "Fx"): ("N", "tire contact frame"), ("tire", "Fy"): ("N", "tire contact frame"),
    ("tire", "Fz"): ("N", "tire contact frame"), ("tire", "sx"): ("1", ""),
    ("tire", "sy"): ("1", ""), ("tire", "penetration"): ("m", ""), ("tire", "r_S"): ("m", ""),
    ("tire", "Omega"): ("rad/s", ""),
    ("joint_spring_damper", "angle"): ("rad", ""),
    ("joint_spring_damper", "rate"): ("rad/s", ""),
    ("joint_spring_damper", "torque"): ("N m", ""),
    ("drive_torque", "torque"): ("N m", ""),
}

#: what each quantity is, for the channel reference (docs/results.md)
QUANTITY_TEXT = {
    "length": "distance between the markers", "rate": "its rate",
    "tension": "force along the line (positive pulling the markers together)",
    "Fx": "longitudinal force", "Fy": "lateral force", "Fz": "vertical load",
    "sx": "longitudinal slip", "sy": "lateral slip", "penetration": "tire deflection",
    "r_S": "static loaded radius", "Omega": "wheel spin rate", "angle": "joint angle",
    "torque": "torque about the joint axis", "force": "bar force k delta",
    "difference": "left minus right travel",
}


@dataclass(frozen=True)
class ElementChannel:
    """One channel of :func:`element_channels`: ``element``, its ``kind``, the column
    ``name`` ("<element>.<quantity>"), ``unit``, ``frame`` and ``description``."""

    element: str
    kind: str
    name: str
    unit: str
    frame: str
    description: str


def _unit(kind: str, key: str) -> tuple[str, str]:
    if (kind, key) in QUANTITY_UNITS:
        return QUANTITY_UNITS[kind, key]
    if ("*", key) in QUANTITY_UNITS:
        return QUANTITY_UNITS["*", key]
    raise KeyError(f"no unit for quantity {key!r} of element kind {kind!r}; add it to "
                   "modeler.symbolic.channels.QUANTITY_UNITS")


def element_channels(model, kinds=None) -> tuple[ca.Function, list[ElementChannel]]:
    """A function of the kernel arguments giving one column per channel of the force
    elements (of element ``kinds`` only, if given), and those channels in its order."""
    model = model.validate()
    layout = Layout.of(model)
    from .derive import make_symbols

    sym = make_symbols(model, layout)
    asm = Assembler(model, layout, sym, "full", nodal=False)
    exprs, channels = [], []
    for elem in model.forces:
        if kinds is not None and elem.kind not in kinds:
            continue
        markers = [asm.marker(mk) for mk in elem.markers]
        Qh = [ca.SX.sym(f"Q{j}", 12) for j in range(len(markers))]
        Vh = [ca.SX.sym(f"V{j}", 6) for j in range(len(markers))]
        holder = {}

        def dh_of(d, holder=holder):
            holder["dh"] = ca.SX.sym("d", d.numel())
            return holder["dh"]

        st = force_stencil(elem, Qh, Vh, dh_of, sym.t, sym.u_ns, sym.p_ns, user_law)
        values = [ca.SX(v) for v in st.quantities.values()] + [ca.SX(st.loads[0])]
        if "dh" in holder:
            values = ca.substitute(values, [holder["dh"]], [st.d])
        values = ca.substitute(values, Qh + Vh, [m.Q for m in markers] + [m.V for m in markers])
        for key in st.quantities:
            unit, frame = _unit(elem.kind, key)
            channels.append(ElementChannel(elem.name, elem.kind, f"{elem.name}.{key}", unit,
                                           frame, QUANTITY_TEXT.get(key, key)))
        marker = elem.markers[0].path
        for what, unit in (("F", "N"), ("T", "N m")):
            channels += [ElementChannel(elem.name, elem.kind, f"{elem.name}.{what}{a}_W", unit,
                                        "world", f"{'force' if what == 'F' else 'torque'} "
                                        f"on marker {marker}, at the marker")
                         for a in "xyz"]
        exprs += list(values[:-1]) + [values[-1][k] for k in range(6)]
    out = ca.vertcat(*exprs) if exprs else ca.SX(0, 1)
    fn = ca.Function("element_channels", sym.args(), [out], list(KERNEL_ARGS), ["values"])
    return fn, channels
