"""The minimal-coordinate chain reference (tests/chain_reference.py) is right, and modeler's
chain converges to it.

- Energy of the undamped tilted chain is conserved to 1e-9 J by the reference.
- Its equations are Lagrange's: M qdd = -Mdot qd + dT/dq - dV/dq with the derivatives of
  M(q) and V(q) taken by central differences.
- One link: the compound pendulum's elliptic-integral period, with the tilted hinge
  the same under the gravity component g cos(tilt) normal to the axis.
- DOP853 is converged: the tip moves by < 1e-9 m from rtol 1e-10 to 1e-12.
- The model argument: modeler's hinge axes are the reference's; |tilt| >= 90 deg is refused.
- modeler's C runtime (order 1, linearly implicit Euler) on the 3-D chain n = 3,
  tilt = 10 deg, undamped: the tip error at 0.5 s falls at first order over three halvings.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.special import ellipk

import chain_reference as cr


def test_energy_of_the_undamped_tilted_chain_is_conserved():
    chain = cr.Chain(3, 10.0)
    sol, _ = cr.solve(chain, np.linspace(0.0, 1.0, 101))
    drift = np.max(np.abs(sol.energy - sol.energy[0]))
    kinetic = max(0.5 * v @ cr.mass_matrix(chain, q) @ v for q, v in zip(sol.q, sol.qd))
    print(f"chain n=3 tilt=10: max |E - E0| = {drift:.2e} J over 1 s, "
          f"energy exchanged {kinetic:.3f} J, {sol.nfev} evaluations")
    assert abs(sol.energy[0]) < 1e-15            # released at z = 0, at rest
    assert kinetic > 0.05                        # the chain really falls (m g L = 0.1 J)
    assert abs(sol.tip[-1, 1]) > 1e-3            # and leaves the x-z plane: tilted axes
    assert drift < 1e-9


def test_equations_are_lagranges_from_m_and_v():
    chain = cr.Chain(4, 10.0)
    rng = np.random.default_rng(21)
    q, qd = rng.uniform(-1.0, 1.0, 4), rng.uniform(-3.0, 3.0, 4)
    d = 1e-5

    def potential(qq):
        return chain.mass * chain.gravity * np.sum(cr.kinematics(chain, qq)[2][:, 2])
    dM = [(cr.mass_matrix(chain, q + d * e) - cr.mass_matrix(chain, q - d * e)) / (2 * d)
          for e in np.eye(4)]
    dV = np.array([(potential(q + d * e) - potential(q - d * e)) / (2 * d) for e in np.eye(4)])
    Mdot = sum(dMk * qk for dMk, qk in zip(dM, qd))
    dT = np.array([0.5 * qd @ dMk @ qd for dMk in dM])
    lagrange = np.linalg.solve(cr.mass_matrix(chain, q), -Mdot @ qd + dT - dV)
    ours = cr.accelerations(chain, q, qd)
    print(f"Newton-Euler qdd {ours}, Lagrange (differences) {lagrange}")
    np.testing.assert_allclose(ours, lagrange, rtol=1e-7, atol=1e-7 * np.abs(ours).max())


def pendulum_period(tilt: float) -> tuple[float, float]:
    """(period of the one-link reference [s]: release to the second zero of qd after it,
    the closed form T = 4 sqrt(I_O / (m g cos(tilt) l)) K(sin^2(45 deg)))."""
    chain = cr.Chain(1, tilt)
    l = 0.5 * chain.length
    I_O = chain.inertia[1, 1] + chain.mass * l * l     # about the hinge (Iyy = Izz)
    g = chain.gravity * np.cos(np.radians(tilt))      # gravity normal to the hinge axis
    exact = 4.0 * np.sqrt(I_O / (chain.mass * g * l)) * ellipk(0.5)

    def at_rest(_t, y):
        return y[1]
    _, sol = cr.solve(chain, [1.1 * exact], events=at_rest)
    stops = sol.t_events[0][sol.t_events[0] > 1e-3 * exact]   # not the release itself
    return float(stops[1]), float(exact)


@pytest.mark.parametrize("tilt", [0.0, 10.0])
def test_one_link_has_the_compound_pendulum_period(tilt):
    period, exact = pendulum_period(tilt)
    print(f"tilt {tilt}: period {period:.12f} s, elliptic integral {exact:.12f} s")
    # hand values: 4 sqrt(3.3417e-4 / (0.04905 cos(tilt))) 1.854075
    assert exact == pytest.approx(0.61214 if tilt == 0 else 0.61683, abs=2e-5)
    assert period == pytest.approx(exact, rel=1e-9)


def test_reference_is_converged_in_its_tolerance():
    """The tip at 0.5 s moves by less than 1e-9 m from rtol 1e-10 to 1e-12."""
    chain = cr.Chain(3, 10.0)
    fine = cr.reference(3, 10.0, [0.5]).tip[0]
    coarse = cr.solve(chain, [0.5], rtol=1e-10, atol=1e-10)[0].tip[0]
    print(f"tip {fine}, rtol 1e-10 vs 1e-12: {np.linalg.norm(coarse - fine):.2e} m")
    assert np.linalg.norm(coarse - fine) < 1e-9


def test_modeler_order_1_converges_at_first_order_to_the_reference():
    hs = [1e-3 / 2 ** k for k in range(4)]
    errors = [cr.tip_error(3, 10.0, h, order=1, t_end=0.5) for h in hs]
    orders = cr.observed_order(errors)
    print("chain n=3 tilt=10, order 1, tip error at 0.5 s: "
          + ", ".join(f"h={h:.3g}: {e:.3e} m" for h, e in zip(hs, errors))
          + f"; observed orders {np.round(orders, 3)}")
    assert all(a > b for a, b in zip(errors, errors[1:])), errors
    assert np.all((orders > 0.8) & (orders < 1.2)), orders
    assert errors[-1] < 2e-3            # the same chain, not merely a converging one


def test_chain_tilt_outside_the_open_quarter_turn_is_refused():
    from modeler.loader import load_model

    with pytest.raises(ValueError, match=r"chain: tilt: expected .*\|tilt\| < 90, got 95\.0"):
        load_model("chain", {"tilt": "95"})
    axes = [e.axis_W for e in load_model("chain", {"n": "3", "tilt": "10"}).elements
            if e.name.startswith("hinge")]
    np.testing.assert_allclose(axes, cr.Chain(3, 10.0).axes, atol=1e-15)
