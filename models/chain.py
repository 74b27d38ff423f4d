"""An N-link pendulum chain (``--model-arg n=N``): free rigid bodies on revolute joints
about the world y axis, released horizontally.

Each hinge carries a rotational damper about its axis (a joint spring-damper,
``--set damper0.damping=...`` [N m s/rad]); without it (``--model-arg damping=0``) the free end of a long
chain whips to hundreds of rad/s, which a 1 ms step cannot follow.
"""
from modeler.model import Model, box_inertia


def model(n: int = 5, link_length: float = 0.1, link_mass: float = 0.1,
          damping: float = 0.01) -> Model:
    if int(n) < 1:
        raise ValueError(f"chain: n: expected a positive number of links, got {n!r}")
    m = Model("chain")
    half = 0.5 * link_length
    inertia = box_inertia(link_mass, (link_length, 0.01, 0.01))
    prev = m.ground.marker("origin", (0.0, 0.0, 0.0))
    for i in range(int(n)):
        link = m.rigid_body(f"link{i}", link_mass, inertia,
                            position=(half + link_length * i, 0.0, 0.0))
        joint = link.marker("a", (-half, 0.0, 0.0))
        m.revolute(f"hinge{i}", prev, joint, axis=(0, 1, 0))
        if damping > 0:  # N m s/rad
            m.joint_spring_damper(f"damper{i}", f"hinge{i}", damping=damping)
        prev = link.marker("b", (half, 0.0, 0.0))
    m.output("tip_z", lambda s: s.position(prev)[2], unit="m")
    return m
