"""Whole-model checks: every problem is collected, none stops the others."""
from __future__ import annotations

import re
from dataclasses import replace
from types import MappingProxyType

import numpy as np

from . import elements as el
from .errors import Problem
from .geometry import dot, is_rotation, matmul, norm
from .rules import NONNEGATIVE, inertia_problem, rule_problem

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_MIN_LENGTH = 1e-9  # [m] below this a rod or axis counts as zero-length


def collect_problems(model) -> list[Problem]:
    """All problems of ``model`` (which is not changed)."""
    return check(model)[0]


def check(model) -> tuple[list[Problem], list[el.Element]]:
    """All problems of ``model`` and, when there are none, its elements resolved: copies
    with Marker objects and the derived fields set, read-only (the model is not changed)."""
    problems = list(model._early) + list(model._duplicates)
    if not _NAME.match(model.name or ""):
        problems.append(Problem("model", "name", f"expected an identifier, got {model.name!r}"))
    shadowed_bodies = [b for b in model._shadowed if hasattr(b, "markers")]
    for body in list(model.bodies.values()) + shadowed_bodies:
        problems += _body_problems(body)
    copies = {}
    for elem in model.elements:
        found, copies[id(elem)] = _element_problems(model, elem)
        problems += found
    reported = {(pr.element, pr.field) for pr in problems}
    problems += _deferred_length_problems(model, copies, reported)
    problems += _parameter_problems(model, reported)
    problems += _callable_problems(model)
    if not model.rigid_bodies:
        problems.append(Problem("model", "bodies", "expected at least one body"))
    if problems:
        return problems, []
    resolved = [copies[id(elem)] for elem in model.elements]
    for elem in resolved:
        if isinstance(elem, el.DriveTorque | el.JointSpringDamper):
            # linked after all elements: the revolute may come later in the model
            joint = copies[id(next(e for e in model.elements if e.name == elem.joint))]
            elem.joint_element = joint
            elem.markers = joint.markers
    for elem in resolved:
        elem.resolved = True
    return problems, resolved


def _deferred_length_problems(model, copies: dict, reported: set) -> list[Problem]:
    """Default lengths left NaN at declaration (a marker reference did not resolve then).
    An unknown reference is the problem, already reported on its marker field: the NaN
    length is not reported again. A reference that resolves now named a marker declared
    after the element: that order is the problem."""
    out = []
    unresolved = {elem.name for elem in model.elements if copies[id(elem)] is None}
    for owner, field in model._deferred_lengths:
        if (owner, field) in reported:
            continue
        reported.add((owner, field))
        if owner not in unresolved:
            out.append(Problem(owner, field, "its default, the design distance of the "
                               "markers, needs them declared before the element; declare "
                               f"the markers first or give {field} [m]"))
    return out


def _callable_problems(model) -> list[Problem]:
    """Outputs and inputs are functions; a number or string there would only fail deep in
    the derivation."""
    problems = []
    for table, field, want in ((model.outputs, "expr", "a function of the state s, e.g. "
                                "lambda s: s.position('body')[2]"),
                               (model.inputs, "signal", "a function signal(t, p)")):
        for name, item in table.items():
            fn = getattr(item, field, None)
            if not callable(fn):
                problems.append(Problem(name, field, f"expected {want}, got {fn!r}"))
    return problems


def _parameter_problems(model, reported: set) -> list[Problem]:
    """Every parameter default against its own rule and the rule of each field it fills;
    a field already reported (say a zero-length rod) is not reported again. Inertia
    entries are left to the body's tensor check, which covers their joint rule."""
    grouped = {name for *_, members in model._groups for name in members}
    out = []

    def add(where, msg):
        if where not in reported:
            reported.add(where)
            out.append(Problem(*where, msg))

    for name, prm in model.parameters.items():
        if name in grouped:
            continue
        owner, _, fname = name.rpartition(".")
        uses = model._uses.get(name, ())
        msg = prm.check(prm.default)
        if msg and not any(f"{elem}.{field}" == name for elem, field, _ in uses):
            add((owner, fname) if owner else (name, "default"), msg)
            continue
        for elem, field, rule in uses:  # an automatic parameter's own rule is its field's
            if prm.signed and rule == NONNEGATIVE:
                continue
            msg = rule_problem(prm.default, rule, prm.unit)
            if not msg:
                continue
            if name != f"{elem}.{field}":
                msg = f"parameter {name!r}: {msg}"
            if rule == NONNEGATIVE:
                msg += (f"; a negative value on purpose needs a parameter declared with "
                        f"signed=True, e.g. m.parameter({name!r}, {prm.default!r}, signed=True)")
            add((elem, field), msg)
    return out


def _body_problems(body) -> list[Problem]:
    out = []
    if not _NAME.match(body.name):
        out.append(Problem(body.name, "name", "expected an identifier (letters, digits, _)"))
    for name in body._duplicate_markers:
        out.append(Problem(body.name, f"markers.{name}", "duplicate marker name"))
    for mk in body.markers.values():
        if mk.position.dtype == object or not np.all(np.isfinite(mk.position.astype(float))):
            out.append(Problem(mk.path, "position", "expected a finite 3-vector"))
        if not is_rotation(mk.rotation, 1e-6):
            out.append(Problem(mk.path, "rotation", "expected a rotation matrix"))
    if body.is_ground:
        return out
    # the mass here too, not only with the parameters: a second body of the same name has
    # no registered parameters (the first keeps the name)
    mass = getattr(body, "mass", None)
    if hasattr(mass, "check") and mass.check(mass.default):
        out.append(Problem(body.name, "mass", mass.check(mass.default)))
    for marker, node_id in getattr(body, "_bad_nodes", []):
        out.append(Problem(f"{body.name}.{marker}", "node",
                           f"unknown interface node {node_id!r} of the SID; known: "
                           f"{', '.join(str(n.id) for n in body.sid.nodes)}"))
    if getattr(body, "sid", None) is not None:
        return out  # SID data is validated when it is built or loaded
    msg = inertia_problem(body.inertia)
    if msg:
        out.append(Problem(body.name, "inertia", msg + " [kg m^2]"))
    return out


def _element_problems(model, elem: el.Element) -> tuple[list[Problem], el.Element | None]:
    """The problems of ``elem`` and its resolved copy (None when a marker is unknown)."""
    out = []
    if not _NAME.match(elem.name):
        out.append(Problem(elem.name, "name", "expected an identifier (letters, digits, _)"))
    if not isinstance(elem.explicit, bool):
        out.append(Problem(elem.name, "explicit", f"expected True or False, got {elem.explicit!r}"))
    elif elem.explicit and elem.is_constraint:
        out.append(Problem(elem.name, "explicit", "only force elements can be left out of the "
                           "step Jacobian; a constraint is always in it"))
    resolved = []
    for i, ref in enumerate(elem.markers):
        field = (_BAR_FIELDS[i] if isinstance(elem, el.AntiRollBar) else
                 ["P", "Q"][i] if len(elem.markers) <= 2 else f"markers[{i}]")
        try:
            mk = model.resolve(ref)
        except KeyError as exc:
            out.append(Problem(elem.name, field, exc.args[0]))
            continue
        if model.bodies.get(mk.body.name) is not mk.body:
            if any(mk.body is b for b in model._shadowed):
                out.append(Problem(elem.name, field, f"marker {mk.path} is on the second body "
                                   f"named {mk.body.name!r} (duplicate name)"))
            else:
                out.append(Problem(elem.name, field, f"marker {mk.path} belongs to another model"))
            continue
        resolved.append(mk)
    if len(resolved) != len(elem.markers):
        return out, None
    copy = replace(elem, markers=tuple(resolved))
    copy.params = MappingProxyType(dict(elem.params))
    if len(resolved) == 2 and resolved[0].body is resolved[1].body:
        out.append(Problem(elem.name, "Q", f"connects body {resolved[0].body.name!r} to itself"))
        return out, copy
    out += _geometry_problems(model, copy)
    return out, copy


def _geometry_problems(model, elem) -> list[Problem]:
    """Geometry problems of ``elem`` (a resolved copy); sets its derived fields."""
    from .model import joint_frames

    out = []
    if isinstance(elem, el.ConnectionRod):
        length = elem.params["length"].default
        if not np.isfinite(length) or length < -_MIN_LENGTH:
            out.append(Problem(elem.name, "length", "expected a finite length > 0 [m] "
                               f"(rule positive), got {length!r}"))
        elif not length > _MIN_LENGTH:
            out.append(Problem(elem.name, "length", f"zero-length rod (length {length!r} m); "
                               "expected markers at distinct points or a positive length"))
    if isinstance(elem, (el.SpringDamper, el.ForceLaw)):
        P, Q = elem.markers
        if norm(P.world_position() - Q.world_position()) <= _MIN_LENGTH:
            out.append(Problem(elem.name, "Q", "markers coincide in the design pose; the line "
                               "of action of a point-to-point element is undefined"))
    if isinstance(elem, (el.PointOnAxis, el.JointConstraint)):
        axis = elem.axis_W
        if axis is None:
            pass  # not a finite 3-vector: reported when declared
        elif not norm(axis) > _MIN_LENGTH:
            out.append(Problem(elem.name, "axis", f"expected a non-zero 3-vector, got {axis!r}"))
        elif isinstance(elem, el.PointOnAxis):
            Q = elem.markers[1]
            elem.axis_B = matmul(Q.body.rotation.T, axis / norm(axis))
        else:
            elem.frame_P, elem.frame_Q = joint_frames(elem, *elem.markers)
    if isinstance(elem, el.Bushing):
        if not is_rotation(elem.axes_W, 1e-6):
            out.append(Problem(elem.name, "axes", "expected a rotation matrix"))
        else:
            elem.frame_P = matmul(elem.markers[0].body.rotation.T, elem.axes_W)
            elem.frame_Q = matmul(elem.markers[1].body.rotation.T, elem.axes_W)
    if isinstance(elem, el.AntiRollBar):
        out += _bar_problems(elem)
    if isinstance(elem, el.ForceLaw) and not callable(elem.law):
        out.append(Problem(elem.name, "law", "expected a callable law(L, Ld, p)"))
    if isinstance(elem, el.AppliedForce | el.AppliedTorque) and elem.frame not in ("world", "body"):
        out.append(Problem(elem.name, "frame", f"expected 'world' or 'body', got {elem.frame!r}"))
    if isinstance(elem, el.DriveTorque | el.JointSpringDamper):
        joint = next((e for e in model.elements if e.name == elem.joint), None)
        if not isinstance(joint, el.Revolute):
            out.append(Problem(elem.name, "joint", f"expected the name of a revolute joint, "
                               f"got {elem.joint!r}"))
    return out


_BAR_FIELDS = ("left.P", "left.Q", "right.P", "right.Q")


def _bar_problems(elem: el.AntiRollBar) -> list[Problem]:
    """An anti-roll bar's travel axis in its Q bodies and its design offset s_L0 - s_R0."""
    axis = np.asarray(elem.axis_W, dtype=float)
    if axis.shape != (3,) or not np.all(np.isfinite(axis)) or not norm(axis) > _MIN_LENGTH:
        return [Problem(elem.name, "axis", f"expected a non-zero 3-vector, got {elem.axis_W!r}")]
    out = []
    for side, (P, Q) in (("left", elem.markers[0:2]), ("right", elem.markers[2:4])):
        if P.body is Q.body:
            out.append(Problem(elem.name, f"{side}.Q", f"connects body {P.body.name!r} to itself"))
    n = axis / norm(axis)
    P_L, Q_L, P_R, Q_R = elem.markers
    elem.axis_B = tuple(matmul(Q.body.rotation.T, n) for Q in (Q_L, Q_R))
    travel = [dot(n, P.world_position() - Q.world_position()) for P, Q in ((P_L, Q_L), (P_R, Q_R))]
    elem.offset0 = travel[0] - travel[1]
    return out
