"""Two rigid links on revolute joints about the world y axis, released horizontally."""
import casadi as ca

from modeler.model import Model, box_inertia


def model(length: float = 0.5, mass: float = 1.0) -> Model:
    m = Model("double_pendulum")
    half = 0.5 * length
    inertia = box_inertia(mass, (length, 0.04, 0.04))
    upper = m.rigid_body("upper", mass, inertia, position=(half, 0.0, 0.0))
    lower = m.rigid_body("lower", mass, inertia, position=(length + half, 0.0, 0.0))
    m.revolute("shoulder", m.ground.marker("pivot"), upper.marker("a", (-half, 0, 0)),
               axis=(0, 1, 0))
    m.revolute("elbow", upper.marker("b", (half, 0, 0)), lower.marker("a", (-half, 0, 0)),
               axis=(0, 1, 0))
    tip = lower.marker("tip", (half, 0, 0))
    m.output("tip_z", lambda s: s.position(tip)[2], unit="m")
    m.output("upper_angle", lambda s: ca.atan2(s.position("upper")[0], -s.position("upper")[2]),
             unit="rad")
    return m
