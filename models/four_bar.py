"""Four-bar linkage (closed loop) in the x-z plane under gravity.

Crank and rocker hinge on ground about y; the coupler hinges on the crank and its far end
stays on the rocker's pin axis (a point-on-axis constraint), which closes the loop without
the redundant equations of an all-revolute planar loop in 3-D.
"""
from modeler.model import Model, box_inertia
from modeler.model.geometry import norm


def model() -> Model:
    m = Model("four_bar")
    a, b, c, d = 0.2, 0.5, 0.4, 0.45   # crank, coupler, rocker, ground link [m]
    rho = 2.0                          # mass per length [kg/m]
    # design pose: crank vertical up from (0,0,0); rocker from (d,0,0) to the coupler end
    import numpy as np
    A = np.array([0.0, 0.0, a])
    D = np.array([d, 0.0, 0.0])
    # coupler end B: |B - A| = b, |B - D| = c, upper solution
    dx = D - A
    L = norm(dx)                       # plain float arithmetic: the same bits on any CPU
    along = (b * b - c * c + L * L) / (2 * L)
    perp = np.sqrt(b * b - along * along)
    n = np.array([dx[2], 0.0, -dx[0]]) / L
    B = A + along * dx / L - perp * n
    bodies = {}
    for name, p0, p1 in (("crank", np.zeros(3), A), ("coupler", A, B), ("rocker", D, B)):
        length = norm(p1 - p0)
        axis = (p1 - p0) / length
        yaxis = np.array([0.0, 1.0, 0.0])
        rot = np.column_stack([axis, yaxis, np.cross(axis, yaxis)])
        mass = rho * length
        body = m.rigid_body(name, mass, box_inertia(mass, (length, 0.02, 0.02)),
                            position=0.5 * (p0 + p1), orientation=rot)
        body.marker_at("start", p0)
        body.marker_at("end", p1)
        bodies[name] = body
    m.revolute("ground_crank", m.ground.marker("o"), bodies["crank"].markers["start"],
               axis=(0, 1, 0))
    m.revolute("crank_coupler", bodies["crank"].markers["end"],
               bodies["coupler"].markers["start"], axis=(0, 1, 0))
    m.point_on_axis("coupler_rocker", bodies["coupler"].markers["end"],
                    bodies["rocker"].markers["end"], axis=(0, 1, 0))
    m.revolute("ground_rocker", m.ground.marker("d", tuple(D)), bodies["rocker"].markers["start"],
               axis=(0, 1, 0))
    m.output("crank_tip_x", lambda s: s.position(bodies["crank"].markers["end"])[0], unit="m")
    return m
