"""An N-link pendulum chain (``--model-arg n=N``): free rigid bodies on revolute joints,
released at rest horizontally along the world x axis.

Links are boxes of ``link_length`` x 0.01 x 0.01 m [m] and ``link_mass`` [kg]; hinge i sits
at the joint between link i-1 (ground for i = 0) and link i, gravity is -9.81 m/s^2 along
world z. The hinge axes are the world y axis (``tilt=0``, the default: a planar chain), or
with ``--model-arg tilt=DEG`` the world y axis turned about the world x axis by +DEG degrees
for even i and -DEG for odd i, so the chain moves in 3-D.

Each hinge carries a rotational damper about its axis (a joint spring-damper,
``--set damper0.damping=...`` [N m s/rad]); without it (``--model-arg damping=0``) the free end of a long
chain whips to hundreds of rad/s, which a 1 ms step cannot follow.
"""
import math

from modeler.model import Model, box_inertia


def hinge_axis(i: int, tilt: float) -> tuple[float, float, float]:
    """World axis of hinge i: e_y turned about e_x by (-1)^i tilt [deg]."""
    angle = math.radians(tilt if i % 2 == 0 else -tilt)
    return (0.0, math.cos(angle), math.sin(angle))


def model(n: int = 5, link_length: float = 0.1, link_mass: float = 0.1,
          damping: float = 0.01, tilt: float = 0.0) -> Model:
    if int(n) < 1:
        raise ValueError(f"chain: n: expected a positive number of links, got {n!r}")
    if not math.isfinite(tilt) or abs(tilt) >= 90:
        raise ValueError(f"chain: tilt: expected an angle in degrees with |tilt| < 90, "
                         f"got {tilt!r}")
    m = Model("chain")
    half = 0.5 * link_length
    inertia = box_inertia(link_mass, (link_length, 0.01, 0.01))
    prev = m.ground.marker("origin", (0.0, 0.0, 0.0))
    for i in range(int(n)):
        link = m.rigid_body(f"link{i}", link_mass, inertia,
                            position=(half + link_length * i, 0.0, 0.0))
        joint = link.marker("a", (-half, 0.0, 0.0))
        m.revolute(f"hinge{i}", prev, joint, axis=hinge_axis(i, tilt))
        if damping > 0:  # N m s/rad
            m.joint_spring_damper(f"damper{i}", f"hinge{i}", damping=damping)
        prev = link.marker("b", (half, 0.0, 0.0))
    m.output("tip_z", lambda s: s.position(prev)[2], unit="m")
    return m
