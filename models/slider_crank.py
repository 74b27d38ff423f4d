"""Slider-crank in the x-z plane: a crank on a revolute joint to ground, a connecting rod
on ball joints at both ends and a slider on a prismatic joint along x.

The crank starts vertical (away from the dead centres). A drive torque turns it against a
gas spring-damper on the slider. The rod's spin about its own axis is an idle degree of
freedom (ball joints at both ends); with zero initial spin it stays at rest.
"""
import casadi as ca
import numpy as np

from modeler.model import Model, box_inertia
from modeler.signals import ramp


def model(crank: float = 0.1, rod: float = 0.3) -> Model:
    m = Model("slider_crank")
    mc, mr, ms = 0.5, 0.8, 1.0
    pin = np.array([0.0, 0.0, crank])
    wrist = np.array([np.sqrt(rod ** 2 - crank ** 2), 0.0, 0.0])
    up = np.array([[0.0, 0, -1], [0, 1, 0], [1, 0, 0]])      # body x along world z
    crank_body = m.rigid_body("crank", mc, box_inertia(mc, (crank, 0.02, 0.02)),
                              position=0.5 * pin, orientation=up)
    axis = (wrist - pin) / rod
    rod_rot = np.column_stack([axis, [0, 1, 0], np.cross(axis, [0, 1, 0])])
    rod_body = m.rigid_body("rod", mr, box_inertia(mr, (rod, 0.015, 0.015)),
                            position=0.5 * (pin + wrist), orientation=rod_rot)
    slider = m.rigid_body("slider", ms, box_inertia(ms, (0.05, 0.04, 0.03)), position=wrist)
    m.revolute("crank_bearing", m.ground.marker("o"), crank_body.marker_at("o", (0, 0, 0)),
               axis=(0, 1, 0))
    m.spherical("crank_pin", crank_body.marker_at("pin", pin), rod_body.marker_at("a", pin))
    m.spherical("wrist_pin", rod_body.marker_at("b", wrist), slider.marker("pin"))
    m.prismatic("guide", slider.marker("guide"), m.ground.marker_at("guide", wrist),
                axis=(1, 0, 0))
    m.parameter("drive_torque", 1.0, "N m")
    m.drive_torque("drive", "crank_bearing", lambda t, u, p: p.drive_torque * ramp(t, 0.0, 0.2))
    m.spring_damper("gas_spring", slider.marker("rod_end"),
                    m.ground.marker_at("cylinder", wrist + [0.5, 0, 0]),
                    stiffness=200.0, damping=20.0)
    m.output("slider_x", lambda s: s.position("slider")[0], unit="m")
    m.output("crank_angle", lambda s: ca.atan2(s.position(crank_body.markers["pin"])[0],
                                               s.position(crank_body.markers["pin"])[2]),
             unit="rad", description="crank angle from vertical, positive towards +x")
    return m
