"""An N-link pendulum chain (``--model-arg n=N``): free rigid bodies on revolute joints
about the world y axis, released horizontally."""
from modeler.model import Model, box_inertia


def model(n: int = 5, link_length: float = 0.1, link_mass: float = 0.1) -> Model:
    if int(n) < 1:
        raise ValueError(f"chain: n: expected a positive number of links, got {n!r}")
    m = Model("chain")
    half = 0.5 * link_length
    inertia = box_inertia(link_mass, (link_length, 0.01, 0.01))
    prev = m.ground.marker("origin", (0.0, 0.0, 0.0))
    for i in range(int(n)):
        link = m.rigid_body(f"link{i}", link_mass, inertia,
                            position=(half + link_length * i, 0.0, 0.0))
        m.revolute(f"hinge{i}", prev, link.marker("a", (-half, 0.0, 0.0)), axis=(0, 1, 0))
        prev = link.marker("b", (half, 0.0, 0.0))
    m.output("tip_z", lambda s: s.position(prev)[2], unit="m")
    return m
