"""Quarter car with a McPherson front suspension (Camry front-left geometry,
models/camry2012/README.md).

Bodies: the sprung quarter of the car body on a vertical prismatic guide, and the wheel
carrier (carrier + wheel lumped). The carrier is located by three connection rods (the two
lower A-arm rods to the lower ball joint and the tie rod) and the McPherson constraint (the
strut dome stays on the strut axis fixed in the carrier): 6 - 3 - 2 = 1 suspension DOF.
The strut spring-damper acts between the same points. The tire is a vertical linear
spring-damper (a bushing with only vertical rates) to a road point whose height is the
input ``road`` (a 3 cm bump at 0.5 s).
"""
import numpy as np

from modeler.model import Model, box_inertia
from modeler.model.geometry import norm
from modeler.signals import smooth_step

# the Camry's front-left hard points [m] (x forward, y left, z up; models/camry2012/README.md)
WHEEL_CENTRE = (1.413, 0.805, 0.297)
LOWER_ROD1_INNER = (1.684, 0.400, 0.237)
LOWER_ROD2_INNER = (1.370, 0.428, 0.171)
LOWER_BALL_JOINT = (1.441, 0.718, 0.193)
STRUT_TOP = (1.412, 0.594, 0.766)
STRUT_LOWER = (1.423, 0.675, 0.296)
TIE_ROD_INNER = (1.213, 0.255, 0.247)
TIE_ROD_OUTER = (1.213, 0.630, 0.296)

G = 9.81


def model(sprung_mass: float = 350.0, bump: float = 0.03) -> Model:
    m = Model("quarter_car", gravity=(0.0, 0.0, -G))
    unsprung = 17.32 + 39.04                 # carrier + wheel (the Camry's, given)
    body = m.rigid_body("body", sprung_mass, box_inertia(sprung_mass, (1.0, 0.6, 0.5)),
                        position=(1.413, 0.5, 0.60))
    carrier = m.rigid_body("carrier", unsprung, np.diag([1.2, 1.0, 1.2]),
                           position=WHEEL_CENTRE)
    m.prismatic("guide", body.marker("guide"), m.ground.marker_at("guide", body.position),
                axis=(0, 0, 1))
    ball = carrier.marker_at("ball_joint", LOWER_BALL_JOINT)
    m.connection_rod("lower_rod1", body.marker_at("rod1_inner", LOWER_ROD1_INNER), ball)
    m.connection_rod("lower_rod2", body.marker_at("rod2_inner", LOWER_ROD2_INNER), ball)
    m.connection_rod("tie_rod", body.marker_at("tie_rod_inner", TIE_ROD_INNER),
                     carrier.marker_at("steering_arm", TIE_ROD_OUTER))
    dome = body.marker_at("dome", STRUT_TOP)
    strut_lower = carrier.marker_at("strut_lower", STRUT_LOWER)
    axis = np.subtract(STRUT_TOP, STRUT_LOWER)
    m.mcpherson("strut_guide", dome, strut_lower, axis=axis)
    # strut spring: preload carries the sprung weight in the design pose (strut ~ vertical)
    cos_strut = axis[2] / norm(axis)
    m.spring_damper("strut", dome, strut_lower, stiffness=25e3, damping=2.2e3,
                    preload=-sprung_mass * G / cos_strut)
    # tire: vertical spring 230 kN/m (the Camry's); the road point sits above the wheel centre
    # by the static deflection so the design pose is close to equilibrium.
    k_tire = 230e3
    deflection = (sprung_mass + unsprung) * G / k_tire
    m.input("road", lambda t, p: smooth_step(t, 0.5, 0.55, bump), unit="m")
    road = m.ground.marker("road", (WHEEL_CENTRE[0], WHEEL_CENTRE[1], WHEEL_CENTRE[2] + deflection),
                           displacement=lambda u, p: [0.0, 0.0, u.road])
    m.bushing("tire", carrier.marker_at("wheel_centre", WHEEL_CENTRE), road,
              stiffness=(0.0, 0.0, k_tire), damping=(0.0, 0.0, 100.0))
    m.output("strut_force", lambda s: -s.quantity("strut", "tension"), unit="N",
             description="strut compression force")
    m.output("tire_force", lambda s: s.quantity("tire", "Fz"), unit="N",
             description="vertical tire load")
    m.output("body_z", lambda s: s.position("body")[2], unit="m")
    m.output("wheel_z", lambda s: s.position("carrier")[2], unit="m")
    m.output("road_z", lambda s: s.u.road, unit="m")
    return m
