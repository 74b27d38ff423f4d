"""A 3-D rigid body on a revolute joint to ground: the compound pendulum.

Released from rest with its CoG level with the hinge (90 degrees from the hanging
position); the hinge axis is the world y axis. The period has the closed form
T = 4 sqrt(I_O / (m g l)) K(sin(theta0 / 2)) with I_O = J_yy + m l^2.
"""
from modeler.model import Model, box_inertia
import casadi as ca


def model(length: float = 1.0, mass: float = 1.0) -> Model:
    m = Model("pendulum", gravity=(0.0, 0.0, -9.81))
    half = 0.5 * length
    link = m.rigid_body("link", mass=mass, inertia=box_inertia(mass, (length, 0.05, 0.05)),
                        position=(half, 0.0, 0.0))
    m.revolute("hinge", m.ground.marker("pivot", (0.0, 0.0, 0.0)),
               link.marker("pivot", (-half, 0.0, 0.0)), axis=(0.0, 1.0, 0.0))
    m.output("angle", lambda s: ca.atan2(s.position("link")[0], -s.position("link")[2]),
             unit="rad", description="angle of the CoG from the hanging position")
    return m
