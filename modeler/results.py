"""Results files and their channels, for a built model (docs/results.md).

- :func:`load` reads a results file written by ``modeler simulate --out`` or
  :meth:`Result.write <modeler.runtime.results.Result.write>` (CSV with its units JSON, or
  Parquet) back as a :class:`~modeler.runtime.formats.ResultTable`: the same values,
  units, frames and metadata from either format.
- :func:`channel_set` gives the :class:`~modeler.runtime.channels.ChannelSet` of channel
  groups for a built model: the runtime's own channels (bodies, accelerations, reactions,
  elastic coordinates), and the ones this layer adds from the model itself: the force
  elements' and tires' quantities (:mod:`modeler.symbolic.channels`, evaluated with CasADi
  at the logged states) and the displacements of the FE nodes the model's markers sit on.
- :func:`run_metadata` is what a results file's metadata holds.
"""
from __future__ import annotations

import platform
from importlib import metadata as _dist

import numpy as np

from .runtime.channels import GROUPS, Channel, ChannelSet, parse_groups
from .runtime.formats import FORMATS, ResultTable, format_of, read_table, sidecar

__all__ = ["FORMATS", "GROUPS", "ChannelSet", "ResultTable", "channel_set", "format_of",
           "load", "parse_groups", "run_metadata", "sidecar"]


def load(path) -> ResultTable:
    """A results file (.csv with its ``<stem>.units.json``, or .parquet) as a table:
    ``columns()``, ``column(name)``, ``units``, ``frames``, ``metadata``, ``to_pandas()``."""
    return read_table(path)


class ElementChannels:
    """The force elements' quantities and loads (:func:`modeler.symbolic.channels.
    element_channels`) of the groups ``elements`` (every force element but tires) and
    ``tires``, evaluated with CasADi at the logged rows."""

    def __init__(self, model, groups, params):
        from .symbolic.channels import element_channels

        kinds = {e.kind for e in model.forces}
        wanted = {k for k in kinds if ("tires" if k == "tire" else "elements") in groups}
        self.fn, found = element_channels(model, wanted)
        self.params = np.asarray(params, dtype=float)
        self.channels = [Channel(c.name, c.unit, c.frame,
                                 "tires" if c.kind == "tire" else "elements", c.description)
                         for c in found]

    def evaluate(self, a: dict, n: int) -> np.ndarray:
        if not n or not self.channels:
            return np.zeros((n, len(self.channels)))
        cols = lambda v: np.asarray(v, dtype=float).reshape(n, -1).T   # noqa: E731
        p = np.repeat(self.params[:, None], n, axis=1)
        out = self.fn(cols(a["t"]), cols(a["x"]), cols(a["z"]), cols(a["u"]), cols(a["du"]), p)
        return np.asarray(out, dtype=float).reshape(len(self.channels), n).T


class NodeChannels:
    """Displacements Phi q [m] (the body's axes K) of the FE interface nodes that the
    model's markers sit on, per flexible body (group ``elastic``)."""

    def __init__(self, model, meta):
        self.blocks, self.channels = [], []
        slots = {b.name: b for b in meta.bodies}
        for body in model.rigid_bodies:
            sid = getattr(body, "sid", None)
            if sid is None or body.name not in slots:
                continue
            ids = sorted({mk.node.id for mk in body.markers.values()
                          if getattr(mk, "node", None) is not None})
            x0 = slots[body.name].x[0] + 7
            for node_id in ids:
                self.blocks.append((x0, sid.nq, np.asarray(sid.node(node_id).phi, dtype=float)))
                self.channels += [Channel(f"{body.name}.node{node_id}.u{a}", "m", body.name,
                                          "elastic", f"displacement of FE node {node_id} "
                                          "(Phi q)") for a in "xyz"]

    def evaluate(self, a: dict, n: int) -> np.ndarray:
        x = np.asarray(a["x"]).reshape(n, -1)
        cols = [x[:, x0:x0 + nq] @ phi.T for x0, nq, phi in self.blocks]
        return np.column_stack(cols) if cols else np.zeros((n, 0))


def _elastic_units(model) -> dict[str, str]:
    """kg^0.5 m for mass-normalised modes (Phi^T M Phi = I, so Phi q is in m), else "1"
    (the SID's own scaling)."""
    out = {}
    for body in model.rigid_bodies:
        sid = getattr(body, "sid", None)
        if sid is not None:
            Me = np.asarray(sid.Me, dtype=float)
            normalised = np.allclose(Me, np.eye(len(Me)), atol=1e-9)
            out[body.name] = "kg^0.5 m" if normalised else "1"
    return out


def kernel_source(built):
    """The built model's kernels as ``kernels(name, t, x, z, u, du, p)`` (a fresh one: a C
    library's evaluator is per thread)."""
    if built.backend == "c":
        from .runtime.c.kernels import CKernels

        return CKernels(built.kernels, built.signatures)
    return built.kernels


def channel_set(built, params=None, groups=()) -> ChannelSet:
    """The channels of ``groups`` (names of GROUPS, "a,b", or "all") for ``built``
    (:func:`modeler.pipeline.build`) with parameter values ``params`` (default: the
    defaults). The element, tire and FE-node channels build the model (a cache hit has
    none yet) and derive its element quantities (no kernels: about 0.3 s for the Camry)."""
    groups = parse_groups(groups)
    params = built.parameters() if params is None else np.asarray(params, dtype=float)
    extra, units = [], {}
    if {"elements", "tires", "elastic"} & set(groups):
        model = built.model
        if {"elements", "tires"} & set(groups):
            extra.append(ElementChannels(model, groups, params))
        if "elastic" in groups:
            extra.append(NodeChannels(model, built.meta))
            units = _elastic_units(model)
    kernels = kernel_source(built) if {"accelerations", "reactions"} & set(groups) else None
    return ChannelSet(built.meta, groups, kernels, params, extra, units)


def toolchain_versions() -> dict[str, str]:
    """Versions of Python and of the packages a run depends on."""
    out = {"python": platform.python_version()}
    for name in ("modeler", "numpy", "scipy", "casadi", "pyarrow"):
        try:
            out[name] = _dist.version(name)
        except _dist.PackageNotFoundError:
            out[name] = "not installed"
    return out


def run_metadata(built, params, options, groups=(), summary=None, extra=None) -> dict:
    """A results file's metadata: the model, backend, Jacobian, every parameter by name,
    the runtime options, the channel groups, the toolchain versions and the summary."""
    from dataclasses import asdict

    params = np.asarray(params, dtype=float)
    out = {"model": built.meta.model, "backend": built.backend, "jacobian": built.jacobian,
           "parameters": {p.name: float(v) for p, v in zip(built.meta.parameters, params)},
           "options": asdict(options), "log": list(parse_groups(groups)),
           "versions": toolchain_versions()}
    out.update(extra or {})
    if summary is not None:
        out["summary"] = summary
    return out
