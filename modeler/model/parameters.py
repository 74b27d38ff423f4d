"""Named model parameters and time signals (inputs).

Parameters are symbolic inputs of the generated kernels: a new value needs no regeneration.
Every numeric field of a force element, constraint or body that accepts a ``Value`` becomes a
parameter; a plain number is turned into a parameter named ``<element>.<field>``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Union


@dataclass(frozen=True)
class Parameter:
    """A named scalar parameter.

    name:    unique name in the model, used with ``--set NAME=VALUE``.
    default: value used when none is given.
    unit:    SI unit, for documentation and reports.
    lower:   smallest admissible value (inclusive) or None; checked when values are set.
    positive: if True the value must be > 0.
    """

    name: str
    default: float
    unit: str = ""
    lower: float | None = None
    positive: bool = False
    description: str = ""

    def check(self, value: float) -> str | None:
        """Return a message if ``value`` is not admissible, else None."""
        return check_value(value, self.unit, self.positive, self.lower)


def check_value(value: float, unit: str = "", positive: bool = False,
                lower: float | None = None) -> str | None:
    """A message if ``value`` is not admissible for a parameter with these bounds, else None."""
    if value != value or value in (float("inf"), float("-inf")):
        return f"expected a finite number, got {value!r}"
    if positive and not value > 0:
        return f"expected a positive value [{unit}], got {value!r}"
    if lower is not None and value < lower:
        return f"expected a value >= {lower} [{unit}], got {value!r}"
    return None


def parameter_vector(meta, overrides: dict[str, float] | None = None):
    """Parameter values in kernel order (a NumPy array): the defaults of ``meta`` (a kernel
    set's :class:`~modeler.kernel_meta.KernelMeta`) with ``overrides`` by name applied and
    checked against each parameter's bounds. Unknown names raise KeyError (with the closest
    known names), values out of bounds ValueError; both name the parameter."""
    return parameter_values(meta.model, meta.parameters, overrides)


def parameter_values(model: str, parameters, overrides: dict[str, float] | None = None):
    """:func:`parameter_vector` of model ``model`` with ``parameters`` (in kernel order, each
    with ``name``, ``default``, ``unit``, ``positive`` and ``lower``)."""
    import difflib

    import numpy as np

    overrides = dict(overrides or {})
    specs = {p.name: p for p in parameters}
    unknown = sorted(set(overrides) - set(specs))
    if unknown:
        hints = []
        for name in unknown:
            close = difflib.get_close_matches(name, specs, n=3)
            hints.append(name + (f" (did you mean {', '.join(close)}?)" if close else ""))
        raise KeyError(f"unknown parameter(s) {'; '.join(hints)} of model {model!r}; "
                       "modeler info MODEL lists them")
    problems = []
    for name, value in overrides.items():
        spec = specs[name]
        msg = check_value(float(value), spec.unit, spec.positive, spec.lower)
        if msg:
            problems.append(f"{name}={value}: {msg}")
    if problems:
        raise ValueError(f"parameter(s) of model {model!r}: " + "; ".join(problems))
    return np.array([float(overrides.get(n, spec.default)) for n, spec in specs.items()])


Value = Union[float, int, Parameter]
"""A number (becomes an automatic parameter) or an explicit :class:`Parameter`."""


@dataclass(frozen=True)
class Input:
    """A named input signal u(t).

    signal: callable ``signal(t, p)`` returning a scalar expression in time ``t`` [s] and the
            parameter namespace ``p`` (``p.name``). It is evaluated with CasADi symbols at
            derivation time, so use the functions of :mod:`modeler.signals` (which also accept
            floats). Its time derivative is derived symbolically and fed to the kernels as ``du``.
    """

    name: str
    signal: Callable[[Any, Any], Any]
    unit: str = ""
    description: str = ""


@dataclass(frozen=True)
class Output:
    """A named signal logged during simulation.

    expr: callable ``expr(s)`` with an :class:`modeler.symbolic.outputs.OutputContext` ``s``
          that gives marker positions and velocities, body rotations, element quantities,
          inputs and parameters as symbolic expressions. Returns a scalar.
    """

    name: str
    expr: Callable[[Any], Any]
    unit: str = ""
    description: str = ""


@dataclass(frozen=True)
class Controller:
    """A discrete controller, evaluated once per step at the start of the step.

    states:  name -> initial value of the controller's internal states.
    outputs: name -> initial value of the signals it drives; they are inputs of the model
             (``u.NAME`` in element callables) that reach their new value at the end of the
             step, changing linearly over it.
    law:     callable ``law(s, c, p, h) -> (new_states, new_outputs)`` (two dicts by name)
             with ``s`` an :class:`modeler.symbolic.outputs.OutputContext` at the start of the
             step, ``c`` the controller's current states and outputs (``c.NAME``), ``p``
             parameters and ``h`` the step size [s]. Written with :mod:`modeler.signals`
             functions, it is generated into both backends like every other kernel.
    """

    name: str
    states: dict
    outputs: dict
    law: Callable[..., Any]
    description: str = ""
