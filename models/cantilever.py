"""A cantilever: a steel beam from the repository's FE beam assembly, reduced by fixed-interface
Craig-Bampton (root node clamped), its reference frame fixed to ground at the root.

Beam along +x from the origin, 1 m, 20 x 20 mm steel, ``--model-arg elements=N`` finite
elements and ``--model-arg modes=N`` fixed-interface normal modes. ``tip_force`` [N] pushes
the tip node in world +z; gravity acts in -z (set ``--set gravity.z=0`` for a pure tip load).

With the default arguments the SID is read from ``cantilever.sid.npz`` next to this file, the
reduction below written once (``python models/cantilever.py`` rewrites it): an eigensolver's
round-off depends on the CPU and the BLAS kernel, and every SID number is a constant of the
generated code, so only fixed data give the same code on every machine.  Other arguments
reduce afresh.
"""
from pathlib import Path

from modeler.flex.cms import sid_from_fe
from modeler.flex.fe_beam import assemble, rectangular_section, straight_beam
from modeler.flex.sid_io import load_sid, save_sid
from modeler.model import Model

LENGTH = 1.0                                                    # [m]
SECTION = rectangular_section(0.02, 0.02, E=210e9, nu=0.3, rho=7850.0)   # steel
SID_FILE = Path(__file__).resolve().parent / "cantilever.sid.npz"
SID_DEFAULTS = {"elements": 40, "modes": 12, "damping": 0.01}     # the arguments SID_FILE holds


def build_sid(elements: int = 40, modes: int = 12, damping: float = 0.01):
    nodes, beam_elements = straight_beam(LENGTH, elements, SECTION)
    fe = assemble(nodes, beam_elements)
    return sid_from_fe(fe.M, fe.K, fe.nodes, mode="clamped", boundary_nodes=[1],
                       n_inner=modes, interface_nodes=[elements + 1], damping=damping,
                       name="cantilever")


def body_sid(elements: int = 40, modes: int = 12, damping: float = 0.01):
    """The shipped SID for the default arguments, else a fresh :func:`build_sid`."""
    args = {"elements": elements, "modes": modes, "damping": damping}
    return load_sid(SID_FILE) if args == SID_DEFAULTS else build_sid(**args)


def model(elements: int = 40, modes: int = 12, damping: float = 0.01) -> Model:
    m = Model("cantilever")
    sid = body_sid(elements, modes, damping)
    beam = m.flexible_body("beam", sid)
    m.fixed("root", m.ground.marker("root"), beam.marker("root"))
    tip = beam.node_marker("tip", elements + 1)
    m.parameter("tip_force", 0.0, "N", description="tip load in world +z")
    m.applied_force("tip_load", tip, lambda t, u, p: [0.0, 0.0, p.tip_force])
    m.output("tip_z", lambda s: s.position(tip)[2], unit="m", description="tip height")
    return m


if __name__ == "__main__":
    save_sid(build_sid(**SID_DEFAULTS), SID_FILE)
    print(SID_FILE)
