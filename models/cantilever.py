"""A cantilever: a steel beam from the repository's FE beam assembly, reduced by fixed-interface
Craig-Bampton (root node clamped), its reference frame fixed to ground at the root.

Beam along +x from the origin, 1 m, 20 x 20 mm steel, ``--model-arg elements=N`` finite
elements and ``--model-arg modes=N`` fixed-interface normal modes. ``tip_force`` [N] pushes
the tip node in world +z; gravity acts in -z (set ``--set gravity.z=0`` for a pure tip load).
"""
from modeler.flex.cms import sid_from_fe
from modeler.flex.fe_beam import assemble, rectangular_section, straight_beam
from modeler.model import Model

LENGTH = 1.0                                                    # [m]
SECTION = rectangular_section(0.02, 0.02, E=210e9, nu=0.3, rho=7850.0)   # steel


def build_sid(elements: int = 40, modes: int = 12, damping: float = 0.01):
    nodes, beam_elements = straight_beam(LENGTH, elements, SECTION)
    fe = assemble(nodes, beam_elements)
    return sid_from_fe(fe.M, fe.K, fe.nodes, mode="clamped", boundary_nodes=[1],
                       n_inner=modes, interface_nodes=[elements + 1], damping=damping,
                       name="cantilever")


def model(elements: int = 40, modes: int = 12, damping: float = 0.01) -> Model:
    m = Model("cantilever")
    sid = build_sid(elements, modes, damping)
    beam = m.flexible_body("beam", sid)
    m.fixed("root", m.ground.marker("root"), beam.marker("root"))
    tip = beam.node_marker("tip", elements + 1)
    m.parameter("tip_force", 0.0, "N", description="tip load in world +z")
    m.applied_force("tip_load", tip, lambda t, u, p: [0.0, 0.0, p.tip_force])
    m.output("tip_z", lambda s: s.position(tip)[2], unit="m", description="tip height")
    return m
