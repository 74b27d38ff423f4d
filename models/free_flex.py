"""A free flexible beam in space: an aluminium beam reduced free-floating (inertia-relief
attachment modes at both ends + the lowest elastic modes) in a Buckens (mean-axis) frame.

It translates, spins about its principal z axis and vibrates in its first bending mode, with
no gravity: linear and angular momentum are conserved. ``--model-arg tumble=W`` adds an
initial angular velocity W [rad/s] about the beam axis, a general tumbling motion.

With the default ``elements`` and ``inner_modes`` the SID is read from ``free_flex.sid.npz``
next to this file, the reduction below written once (``python models/free_flex.py`` rewrites
it): an eigensolver's round-off depends on the CPU and the BLAS kernel, and every SID number
is a constant of the generated code, so only fixed data give the same code on every machine.
Other arguments reduce afresh.
"""
from pathlib import Path

import numpy as np

from modeler.flex.cms import sid_from_fe
from modeler.flex.fe_beam import assemble, rectangular_section, straight_beam
from modeler.flex.sid_io import load_sid, save_sid
from modeler.model import Model

LENGTH = 2.0                                                     # [m]
SECTION = rectangular_section(0.02, 0.01, E=70e9, nu=0.3, rho=2700.0)  # aluminium
SID_FILE = Path(__file__).resolve().parent / "free_flex.sid.npz"
SID_DEFAULTS = {"elements": 20, "inner_modes": 4}                # the arguments SID_FILE holds


def build_sid(elements: int = 20, inner_modes: int = 4):
    nodes, beam_elements = straight_beam(LENGTH, elements, SECTION)
    fe = assemble(nodes, beam_elements)
    return sid_from_fe(fe.M, fe.K, fe.nodes, mode="free", boundary_nodes=[1, elements + 1],
                       n_inner=inner_modes, interface_nodes=[1, elements // 2 + 1, elements + 1],
                       name="free_beam")


def body_sid(elements: int = 20, inner_modes: int = 4):
    """The shipped SID for the default arguments, else a fresh :func:`build_sid`."""
    args = {"elements": elements, "inner_modes": inner_modes}
    return load_sid(SID_FILE) if args == SID_DEFAULTS else build_sid(**args)


def model(elements: int = 20, inner_modes: int = 4, spin: float = 2.0, tumble: float = 0.0,
          amplitude: float = 1e-3) -> Model:
    m = Model("free_flex", gravity=(0.0, 0.0, 0.0))
    sid = body_sid(elements, inner_modes)
    frequencies = np.sqrt(np.abs(np.diag(sid.Ke)))
    q0 = np.zeros(sid.nq)
    q0[int(np.argmin(frequencies))] = amplitude        # first bending mode [kg^0.5 m]
    beam = m.flexible_body("beam", sid, position=(0.0, 0.0, 1.0), velocity=(0.1, 0.2, 0.0),
                           angular_velocity=(tumble, 0.0, spin), q0=q0)
    tip = beam.node_marker("tip", elements + 1)
    beam.node_marker("middle", elements // 2 + 1)
    m.output("tip_x", lambda s: s.position(tip)[0], unit="m")
    m.output("tip_z", lambda s: s.position(tip)[2], unit="m")
    return m


if __name__ == "__main__":
    save_sid(build_sid(**SID_DEFAULTS), SID_FILE)
    print(SID_FILE)
